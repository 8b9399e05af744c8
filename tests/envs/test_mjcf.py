"""Tests for the generated EMMA MJCF: it compiles, and the sim's gripper pose equals the table's FK.

The FK check is what makes the sim trustworthy for the converters' inputs: ``viperx.forward_kinematics``
(product of exponentials from the published screw axes) and the MuJoCo body chain (built from the URDF
joint origins) are two independent routes to the same ``ee_gripper_link`` pose.
"""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
import pytest

from lerobot_emma.embodiment import rig
from lerobot_emma.embodiment import viperx as vx
from lerobot_emma.envs import mjcf

N_RANDOM = 50


@pytest.fixture(scope="module")
def robot() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(mjcf.emma_robot_mjcf())


@pytest.fixture(scope="module")
def arm() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(mjcf.viperx_arm_mjcf("a_"))


def _random_q(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(vx.ARM_JOINT_LOWER, vx.ARM_JOINT_UPPER, size=(n, 6))


def _set_arm(model: mujoco.MjModel, data: mujoco.MjData, prefix: str, q: np.ndarray) -> None:
    for name, val in zip(vx.ARM_JOINT_NAMES, q, strict=True):
        data.qpos[model.joint(prefix + name).qposadr[0]] = val


def _site_pose(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = data.site(name).xmat.reshape(3, 3)
    t[:3, 3] = data.site(name).xpos
    return t


def _planar(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _assert_pose(actual: np.ndarray, expected: np.ndarray) -> None:
    np.testing.assert_allclose(actual[:3, 3], expected[:3, 3], atol=1e-6)
    np.testing.assert_allclose(actual[:3, :3], expected[:3, :3], atol=1e-6)


def test_models_compile(robot: mujoco.MjModel, arm: mujoco.MjModel) -> None:
    assert arm.nq == 8 and arm.nu == 7  # 6 hinges + 2 finger slides
    assert robot.nq == 3 + 2 * 8 and robot.nu == 14
    spec = mjcf.emma_robot_spec()
    assert spec.compile().nu == 14


def test_home_pose_is_table_home(arm: mujoco.MjModel) -> None:
    data = mujoco.MjData(arm)
    mujoco.mj_kinematics(arm, data)
    _assert_pose(_site_pose(arm, data, "a_ee"), vx.HOME_POSE)


def test_standalone_arm_matches_fk(arm: mujoco.MjModel) -> None:
    data = mujoco.MjData(arm)
    for q in _random_q(np.random.default_rng(0), N_RANDOM):
        _set_arm(arm, data, "a_", q)
        mujoco.mj_kinematics(arm, data)
        _assert_pose(_site_pose(arm, data, "a_ee"), vx.forward_kinematics(q))


@pytest.mark.parametrize("side", ["left", "right"])
def test_robot_arms_match_fk_with_mount_and_base(robot: mujoco.MjModel, side: str) -> None:
    cfg = mjcf.SimRobotGeometry()
    mount = rig.mount_transform(cfg.rig.left_mount if side == "left" else cfg.rig.right_mount)
    rng = np.random.default_rng(1 if side == "left" else 2)
    data = mujoco.MjData(robot)
    base_adr = [robot.joint(n).qposadr[0] for n in mjcf.BASE_JOINT_NAMES]
    for q in _random_q(rng, N_RANDOM):
        x, y, yaw = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi)
        data.qpos[base_adr] = (x, y, yaw)
        _set_arm(robot, data, f"{side}_", q)
        _set_arm(robot, data, "right_" if side == "left" else "left_", _random_q(rng, 1)[0])  # other arm moves too
        mujoco.mj_kinematics(robot, data)
        _assert_pose(_site_pose(robot, data, f"{side}_ee"), _planar(x, y, yaw) @ mount @ vx.forward_kinematics(q))


def test_default_mounts_are_identical_and_inverted() -> None:
    cfg = mjcf.SimRobotGeometry()
    left, right = rig.mount_transform(cfg.rig.left_mount), rig.mount_transform(cfg.rig.right_mount)
    np.testing.assert_allclose(left[:3, :3], right[:3, :3])
    np.testing.assert_allclose(left[:3, :3] @ [0, 0, 1], [0, 0, -1], atol=1e-12)  # arm z points down
    np.testing.assert_allclose(left[:3, :3] @ [1, 0, 0], [1, 0, 0], atol=1e-12)  # arm x points forward
    assert left[1, 3] > 0 > right[1, 3]


def test_joint_limits_and_actuators_match_table(robot: mujoco.MjModel) -> None:
    assert tuple(robot.actuator(i).name for i in range(robot.nu)) == mjcf.robot_actuator_names()
    assert mjcf.robot_actuator_names()[:7] == tuple(f"left_{n}" for n in (*vx.ARM_JOINT_NAMES, "gripper"))
    for prefix in ("left_", "right_"):
        for spec in vx.ARM_JOINTS:
            j = robot.joint(prefix + spec.name)
            assert j.type[0] == mujoco.mjtJoint.mjJNT_HINGE and j.limited[0]
            np.testing.assert_allclose(j.range, [spec.lower, spec.upper], atol=1e-12)
            np.testing.assert_allclose(robot.actuator(prefix + spec.name).ctrlrange, [spec.lower, spec.upper])
        lo, hi = vx.GRIPPER_FINGER_POSITION_CLOSE, vx.GRIPPER_FINGER_POSITION_OPEN
        np.testing.assert_allclose(robot.joint(prefix + "left_finger").range, [lo, hi])
        np.testing.assert_allclose(robot.joint(prefix + "right_finger").range, [-hi, -lo])
        np.testing.assert_allclose(robot.actuator(prefix + "gripper").ctrlrange, [lo, hi])
    for name, jtype in zip(mjcf.BASE_JOINT_NAMES, ("mjJNT_SLIDE", "mjJNT_SLIDE", "mjJNT_HINGE"), strict=True):
        assert robot.joint(name).type[0] == getattr(mujoco.mjtJoint, jtype)


def test_arms_hold_pose_and_gripper_follows_command(robot: mujoco.MjModel) -> None:
    """Position servos hold a target under gravity; the coupled right finger mirrors the left."""
    data = mujoco.MjData(robot)
    target = np.array([0.3, 0.2, -0.3, 0.1, 0.5, -0.2])
    opening = 0.5 * (vx.GRIPPER_FINGER_POSITION_OPEN + vx.GRIPPER_FINGER_POSITION_CLOSE)
    for prefix in ("left_", "right_"):
        _set_arm(robot, data, prefix, target)
        for k, name in enumerate(vx.ARM_JOINT_NAMES):
            data.ctrl[robot.actuator(prefix + name).id] = target[k]
        data.ctrl[robot.actuator(prefix + "gripper").id] = opening
    for _ in range(1000):  # 2 s
        mujoco.mj_step(robot, data)
    for prefix in ("left_", "right_"):
        q = [data.qpos[robot.joint(prefix + n).qposadr[0]] for n in vx.ARM_JOINT_NAMES]
        np.testing.assert_allclose(q, target, atol=0.05)
        left = data.qpos[robot.joint(prefix + "left_finger").qposadr[0]]
        right = data.qpos[robot.joint(prefix + "right_finger").qposadr[0]]
        assert left == pytest.approx(opening, abs=2e-3) and right == pytest.approx(-left, abs=1e-3)


def test_visual_settings_for_headless_rendering(robot: mujoco.MjModel) -> None:
    assert robot.vis.quality.shadowsize == 0 and robot.vis.quality.offsamples == 0
    for cam in ("ego", "wrist_left", "wrist_right"):
        assert robot.camera(cam).id >= 0
    data = mujoco.MjData(robot)
    mujoco.mj_forward(robot, data)
    assert data.cam("ego").xpos[2] == pytest.approx(1.6)


def test_render_ego_camera(robot: mujoco.MjModel) -> None:
    try:
        renderer = mujoco.Renderer(robot, 224, 224)
    except Exception as exc:  # no EGL / GL context on this machine
        pytest.skip(f"offscreen rendering unavailable (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {exc}")
    try:
        data = mujoco.MjData(robot)
        mujoco.mj_forward(robot, data)
        for cam in ("ego", "wrist_left", "wrist_right"):
            renderer.update_scene(data, camera=cam)
            img = renderer.render()
            assert img.shape == (224, 224, 3) and img.dtype == np.uint8
            assert img.reshape(-1, 3).std(axis=0).max() > 5.0, f"{cam} image is uniform"
    finally:
        renderer.close()


def test_wrist_cameras_look_down_at_the_fingers_of_the_inverted_arms(robot: mujoco.MjModel) -> None:
    """At home (gripper level, arms hanging inverted) each wrist camera sits above its gripper, looks forward
    and down by its 45 deg tilt and renders upright (image up = world up)."""
    data = mujoco.MjData(robot)
    mujoco.mj_forward(robot, data)
    for side in ("left", "right"):
        cam = data.cam(f"wrist_{side}")
        axes = cam.xmat.reshape(3, 3)  # columns: image right, image up, backward
        look, up = -axes[:, 2], axes[:, 1]
        assert math.degrees(math.asin(-look[2])) == pytest.approx(45.0, abs=1e-6)
        assert look[0] > 0.0 and up[2] > 0.0
        assert axes[1, 0] < 0.0  # image right is the robot's right (-y)
        assert cam.xpos[2] > data.site(f"{side}_ee").xpos[2] + 0.05
