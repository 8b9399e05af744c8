"""Tests for the shared robot-frame observations against MuJoCo's own kinematics of the generated model.

``rig`` computes gripper positions (table FK, mounts) and the ego camera pose analytically; the MuJoCo model
built by ``mjcf`` from the same parameters gives them independently through its body chain and camera.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lerobot_emma import robot_observation, schema
from lerobot_emma.embodiment import rig
from lerobot_emma.embodiment import viperx as vx
from lerobot_emma.envs import mjcf
from lerobot_emma.geometry import pose_matrix

# MuJoCo cameras look along -z with y up; OpenCV looks along +z with y down.
_MUJOCO_FROM_OPENCV = np.diag([1.0, -1.0, -1.0])


@pytest.fixture(scope="module")
def sim() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(mjcf.emma_robot_mjcf())
    return model, mujoco.MjData(model)


def _set_state(model: mujoco.MjModel, data: mujoco.MjData, joints: np.ndarray, base: np.ndarray) -> None:
    for name, value in zip(mjcf.BASE_JOINT_NAMES, base, strict=True):
        data.qpos[model.joint(name).qposadr[0]] = value
    for side, q in (("left_", joints[:7]), ("right_", joints[7:])):
        for name, value in zip(vx.ARM_JOINT_NAMES, q[:6], strict=True):
            data.qpos[model.joint(side + name).qposadr[0]] = value
    mujoco.mj_forward(model, data)


def test_observations_match_mujoco(sim: tuple[mujoco.MjModel, mujoco.MjData]) -> None:
    model, data = sim
    rng = np.random.default_rng(0)
    builder = robot_observation.RobotObservationBuilder()
    for _ in range(20):
        arm = rng.uniform(vx.ARM_JOINT_LOWER, vx.ARM_JOINT_UPPER, size=(2, 6))
        joints = np.concatenate([arm[0], [0.5], arm[1], [0.2]])
        base = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-4, 4)])
        _set_state(model, data, joints, base)
        obs = builder(joints, base)

        cam = data.camera("ego")
        world_T_camera = np.eye(4)
        world_T_camera[:3, :3] = cam.xmat.reshape(3, 3) @ _MUJOCO_FROM_OPENCV
        world_T_camera[:3, 3] = cam.xpos
        pose = obs[schema.OBS_CAMERA_POSE].astype(np.float64)
        np.testing.assert_allclose(pose_matrix(pose[:3], pose[3:]), world_T_camera, atol=1e-5)

        sites = np.stack([data.site("left_ee").xpos, data.site("right_ee").xpos])
        expected = (np.linalg.inv(world_T_camera)[:3, :3] @ sites.T).T + np.linalg.inv(world_T_camera)[:3, 3]
        np.testing.assert_allclose(obs[schema.OBS_EE_POS].reshape(2, 3), expected, atol=1e-5)
        np.testing.assert_allclose(obs[schema.OBS_BASE_POSE], base, atol=1e-6)


def test_waypoints_are_ego_frame_history() -> None:
    builder = robot_observation.RobotObservationBuilder()
    joints = np.zeros(14)
    first = builder(joints, np.array([0.0, 0.0, 0.0]))[schema.OBS_WAYPOINTS].reshape(-1, 3)
    # Standing still: every slot is the start, i.e. the camera's own ground pose (0 in the ego frame).
    np.testing.assert_allclose(first, 0.0, atol=1e-6)
    builder(joints, np.array([0.6, 0.0, 0.0]))
    wp = builder(joints, np.array([0.6, 0.0, 0.0]))[schema.OBS_WAYPOINTS].reshape(-1, 3)
    np.testing.assert_allclose(wp[0], 0.0, atol=1e-6)  # newest waypoint: here
    np.testing.assert_allclose(wp[1], [-0.6, 0.0, 0.0], atol=1e-6)  # the start, 0.6 m behind
    builder.reset()
    np.testing.assert_allclose(builder(joints, np.array([5.0, 1.0, 2.0]))[schema.OBS_WAYPOINTS], 0.0, atol=1e-6)


def test_flat_layout_round_trip() -> None:
    obs = robot_observation.RobotObservationBuilder()(np.linspace(-1, 1, 14), np.array([1.0, 2.0, 0.3]))
    flat = robot_observation.flatten_observation(obs)
    assert tuple(flat) == robot_observation.ROBOT_STATE_NAMES
    features = robot_observation.robot_observation_features()
    assert tuple(k for k, v in features.items() if v is float) == robot_observation.ROBOT_STATE_NAMES
    assert {k: v for k, v in features.items() if v is not float} == {c: schema.IMAGE_SHAPE for c in rig.CAMERA_NAMES}
    assert tuple(robot_observation.robot_action_features()) == schema.ROBOT_COMMAND_NAMES
    split = robot_observation.split_robot_state(np.array(list(flat.values()), dtype=np.float32))
    for key, value in obs.items():
        np.testing.assert_array_equal(split[key], value)
    with pytest.raises(ValueError, match="ROBOT_STATE_NAMES"):
        robot_observation.split_robot_state(np.zeros(14))


def test_bad_inputs_raise() -> None:
    builder = robot_observation.RobotObservationBuilder()
    with pytest.raises(ValueError, match="joints"):
        builder(np.zeros(13), np.zeros(3))
    with pytest.raises(ValueError, match="base pose"):
        builder(np.zeros(14), np.array([0.0, np.nan, 0.0]))
