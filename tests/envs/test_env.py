"""Tests for the EMMA gym env and its LeRobot ``EnvConfig``: keys, frames, unicycle base, seeding, registration.

Independent references: LeRobot's own ``preprocess_observation`` / ``env_to_policy_features`` for the key
mapping, the schema's feature table for shapes, MuJoCo's site and camera poses for the observations, and the
closed-form unicycle arc for the base.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env
from lerobot.envs.utils import env_to_policy_features, preprocess_observation

import lerobot_emma  # noqa: F401  (registers env, robots, teleoperators)
from lerobot_emma import schema
from lerobot_emma.embodiment import viperx as vx
from lerobot_emma.embodiment.base import MAX_ANGULAR_VELOCITY, MAX_LINEAR_VELOCITY
from lerobot_emma.envs.configs import EmmaEnvConfig, gym_id
from lerobot_emma.envs.env import OUTCOME_LOG, REJECTED_COMMAND, EmmaEnv

_MUJOCO_FROM_OPENCV = np.diag([1.0, -1.0, -1.0])


@pytest.fixture(scope="module")
def env() -> EmmaEnv:
    e = EmmaEnv("handover_wine", image_size=224)
    yield e
    e.close()


def _schema_observation_features() -> dict[str, dict]:
    return {k: v for k, v in schema.emma_features().items() if k.startswith("observation.")}


def test_policy_sees_exactly_the_schema_keys(env: EmmaEnv) -> None:
    obs, info = env.reset(seed=0)
    assert set(obs["pixels"]) == {"ego", "wrist_left", "wrist_right"}
    for img in obs["pixels"].values():
        assert img.dtype == np.uint8 and img.shape == (224, 224, 3)
    assert obs["agent_pos"].shape == (14,)
    mapped = preprocess_observation({k: v for k, v in obs.items()})
    expected = _schema_observation_features()
    assert set(mapped) == set(expected)
    for key, spec in expected.items():
        shape = tuple(mapped[key].shape[1:])
        want = (spec["shape"][2], spec["shape"][0], spec["shape"][1]) if spec["dtype"] == "video" else spec["shape"]
        assert shape == tuple(want), key
    assert info["stage"] == "pick_glass" and info["is_success"] is False and info["stage_names"][0] == "pick_glass"


def test_env_config_declares_the_same_features() -> None:
    cfg = EnvConfig.get_choice_class("emma")(task="table_service")
    assert isinstance(cfg, EmmaEnvConfig)
    feats = env_to_policy_features(cfg)
    expected = _schema_observation_features()
    assert set(feats) == set(expected) | {"action"}
    assert feats["action"].shape == (len(schema.ROBOT_COMMAND_NAMES),)
    for key, spec in expected.items():
        shape = spec["shape"]
        want = (shape[2], shape[0], shape[1]) if spec["dtype"] == "video" else shape
        assert tuple(feats[key].shape) == tuple(want), key
    with pytest.raises(ValueError, match="not an EMMA task"):
        EmmaEnvConfig(task="grocery")


def test_gym_registration_and_lerobot_make_env(hold_command: np.ndarray) -> None:
    for task in ("handover_wine", "handover_wine_scene_gen", "table_service", "push_chair", "grocery_shopping"):
        assert gym.spec(gym_id(task)).max_episode_steps == 120 * schema.FPS
    cfg = EmmaEnvConfig(task="handover_wine", episode_length=50, image_size=64)
    vec = make_env(cfg, n_envs=1)["emma"][0]
    try:
        assert vec.call("_max_episode_steps")[0] == 50
        obs, _ = vec.reset(seed=[3])
        assert obs["pixels"]["ego"].shape == (1, 64, 64, 3)
        _, _, _, _, info = vec.step(hold_command[None].astype(np.float32))
        assert "is_success" in info and "stage" in info
    finally:
        vec.close()


def test_observations_match_mujoco_kinematics(physics_env: EmmaEnv, hold_command: np.ndarray) -> None:
    env = physics_env
    env.reset(seed=1)
    command = hold_command
    command[[0, 7]] = (0.3, -0.2)
    command[14:] = (0.4, 0.3)
    for _ in range(20):
        obs, *_ = env.step(command)
    m, d = env.sim.model, env.sim.data
    cam = d.camera("ego")
    world_T_cam = np.eye(4)
    world_T_cam[:3, :3] = cam.xmat.reshape(3, 3) @ _MUJOCO_FROM_OPENCV
    world_T_cam[:3, 3] = cam.xpos
    cam_T_world = np.linalg.inv(world_T_cam)
    sites = np.stack([d.site("left_ee").xpos, d.site("right_ee").xpos])
    expected = (cam_T_world[:3, :3] @ sites.T).T + cam_T_world[:3, 3]
    np.testing.assert_allclose(obs["ee_pos"].reshape(2, 3), expected, atol=1e-4)
    np.testing.assert_allclose(
        obs["base_pose"], [d.qpos[m.joint(n).qposadr[0]] for n in ("base_x", "base_y", "base_yaw")], atol=1e-5
    )
    arm = [d.qpos[m.joint(f"left_{n}").qposadr[0]] for n in vx.ARM_JOINT_NAMES]
    np.testing.assert_allclose(obs["agent_pos"][:6], arm, atol=1e-5)
    assert 0.0 <= obs["agent_pos"][6] <= 1.0 and obs["embodiment"][0] == float(schema.Embodiment.ROBOT)
    np.testing.assert_allclose(obs["camera_pose"][:3], cam.xpos, atol=1e-5)


def test_unicycle_base_is_clamped_and_cannot_slip(physics_env: EmmaEnv, hold_command: np.ndarray) -> None:
    env = physics_env
    env.reset(seed=2)
    env.sim.data.qpos[[env.sim.model.joint(n).qposadr[0] for n in ("base_x", "base_y", "base_yaw")]] = (-1.5, 1.5, 0.0)
    command = hold_command
    command[14:] = (1.05 * MAX_LINEAR_VELOCITY, 1.05 * MAX_ANGULAR_VELOCITY)  # beyond the limits, within the margin
    for _ in range(schema.FPS):  # 1 s
        obs, *_ = env.step(command)
    r = MAX_LINEAR_VELOCITY / MAX_ANGULAR_VELOCITY  # closed-form arc of the clamped command
    th = MAX_ANGULAR_VELOCITY * 1.0
    np.testing.assert_allclose(obs["base_pose"], [-1.5 + r * math.sin(th), 1.5 + r * (1 - math.cos(th)), th], atol=1e-3)
    start = obs["base_pose"].copy()
    command[14:] = (1.0, 0.0)
    for _ in range(10):
        obs, *_ = env.step(command)
    delta = obs["base_pose"][:2] - start[:2]
    lateral = -math.sin(start[2]) * delta[0] + math.cos(start[2]) * delta[1]
    assert abs(lateral) < 1e-6 and delta @ [math.cos(start[2]), math.sin(start[2])] == pytest.approx(
        1.0 / 3.0, abs=1e-3
    )


def test_seeds_randomize_layout(physics_env: EmmaEnv) -> None:
    env = physics_env

    def layout(seed: int) -> np.ndarray:
        env.reset(seed=seed)
        return np.concatenate([env.sim.data.body("wine_glass").xpos, env.sim.data.body("person").xpos])

    a, b, c = layout(5), layout(5), layout(6)
    np.testing.assert_allclose(a, b)
    assert np.linalg.norm(a - c) > 0.05


def test_bad_action_raises(physics_env: EmmaEnv) -> None:
    physics_env.reset(seed=0)
    with pytest.raises(ValueError, match="16 values"):
        physics_env.step(np.zeros(15))


@pytest.mark.parametrize(("index", "value"), [(2, math.nan), (14, 50.0), (15, -math.inf), (6, 100.0)])
def test_a_rejected_command_ends_the_episode_as_its_own_failure(
    physics_env: EmmaEnv, hold_command: np.ndarray, caplog: pytest.LogCaptureFixture, index: int, value: float
) -> None:
    """NaN, a runaway base or a gripper on a 0-100 scale: not executed, the episode fails as ``rejected_command``."""
    env = physics_env
    env.reset(seed=0)
    before = env.sim.base_pose()
    command = hold_command.copy()
    command[index] = value
    with caplog.at_level("INFO", logger="lerobot_emma.envs.env"):
        _, _, terminated, truncated, info = env.step(command)
    assert terminated and not truncated and info["failure"] == REJECTED_COMMAND and not info["is_success"]
    np.testing.assert_array_equal(env.sim.base_pose(), before)
    assert schema.ROBOT_COMMAND_NAMES[index] in caplog.text
    assert OUTCOME_LOG % (0, REJECTED_COMMAND, info["stage"]) in caplog.text  # counted by the evaluation report


def test_cameras_render_distinct_views(env: EmmaEnv) -> None:
    obs, _ = env.reset(seed=0)
    imgs = obs["pixels"]
    for name, img in imgs.items():
        assert img.reshape(-1, 3).std(axis=0).max() > 5.0, f"{name} is uniform"
    assert np.abs(imgs["ego"].astype(int) - imgs["wrist_left"].astype(int)).mean() > 5.0
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
