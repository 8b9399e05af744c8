"""The ``emma_sim`` robot and the ``emma_expert`` teleoperator through LeRobot's factories and ``lerobot-record``.

The recording test runs the real ``lerobot-record`` CLI in a subprocess and loads the result back with
LeRobot's own ``LeRobotDataset``.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.robots.utils import make_robot_from_config
from lerobot.teleoperators.utils import make_teleoperator_from_config

import lerobot_emma  # noqa: F401
from lerobot_emma import robot_observation, schema
from lerobot_emma.embodiment import rig
from lerobot_emma.envs.sim import READY_JOINTS
from lerobot_emma.robot_command import CommandRejected
from lerobot_emma.robots.emma_sim import EmmaSim, EmmaSimConfig
from lerobot_emma.teleoperators.emma_expert import EmmaExpert, EmmaExpertConfig


@pytest.fixture
def robot(tmp_path: Path):
    r = make_robot_from_config(
        EmmaSimConfig(task="handover_wine", static=True, image_size=64, calibration_dir=tmp_path / "cal", sim_id="t")
    )
    yield r
    if r.is_connected:
        r.disconnect()


def test_features_are_the_shared_robot_features(robot: EmmaSim) -> None:
    assert isinstance(robot, EmmaSim)
    assert robot.observation_features == robot_observation.robot_observation_features((64, 64, 3))
    assert robot.action_features == robot_observation.robot_action_features()
    assert tuple(robot.action_features) == schema.ROBOT_COMMAND_NAMES


def test_features_equal_the_hardware_robot_features(robot: EmmaSim) -> None:
    """The hardware ``emma`` robot's own property code, evaluated on its default config (no cameras opened)."""
    from types import SimpleNamespace

    from lerobot_emma.robots.emma import EmmaRobotConfig
    from lerobot_emma.robots.emma.emma import EmmaRobot

    hw = SimpleNamespace(config=EmmaRobotConfig(image_size=64))
    assert EmmaRobot.observation_features.func(hw) == robot.observation_features
    assert list(EmmaRobot.observation_features.func(hw)) == list(robot.observation_features)
    assert EmmaRobot.action_features.func(hw) == robot.action_features
    assert EmmaRobotConfig().image_size == EmmaSimConfig().image_size


def test_expert_teleop_drives_the_sim_robot(robot: EmmaSim, tmp_path: Path) -> None:
    teleop = make_teleoperator_from_config(EmmaExpertConfig(mode="static", sim_id="t", calibration_dir=tmp_path / "t"))
    assert isinstance(teleop, EmmaExpert)
    teleop.connect()
    with pytest.raises(RuntimeError, match="no connected emma_sim"):
        teleop.get_action()
    robot.connect()
    obs = robot.get_observation()
    assert set(obs) == set(robot.observation_features)
    assert obs["ego"].shape == (64, 64, 3) and obs["ego"].dtype == np.uint8
    state = robot_observation.split_robot_state(np.array([obs[n] for n in robot_observation.ROBOT_STATE_NAMES]))
    np.testing.assert_allclose(state[schema.OBS_BASE_POSE], robot.env.sim.base_pose(), atol=1e-6)
    for _ in range(150):
        action = teleop.get_action()
        assert set(action) == set(schema.ROBOT_COMMAND_NAMES)
        sent = robot.send_action(action)
        obs = robot.get_observation()
    assert robot.info["stages_reached"] >= 1  # the glass was picked through the Robot API
    sent = robot.send_action({**action, "base_linear.vel": 1.7, "base_angular.vel": -1.6})  # within the margin
    assert sent["base_linear.vel"] == 1.6 and sent["base_angular.vel"] == -1.5
    before = robot.env.sim.base_pose()
    for bad in ({"base_linear.vel": 9.0}, {"left_elbow.pos": float("nan")}):  # the hardware robot's rule
        with pytest.raises(CommandRejected, match=next(iter(bad))):
            robot.send_action({**action, **bad})
    np.testing.assert_array_equal(robot.env.sim.base_pose(), before)  # nothing was executed
    with pytest.raises(KeyError, match="lacks"):
        robot.send_action({"left_waist.pos": 0.0})
    teleop.disconnect()


def test_dart_noise_moves_the_arm_joints_only_and_keeps_the_rejection_rule(tmp_path: Path) -> None:
    """``joint_noise_rad``: correlated noise of that size on the executed arm joints; grippers and base exact."""
    config = EmmaSimConfig(image_size=32, joint_noise_rad=0.03, joint_noise_time_s=0.2, calibration_dir=tmp_path)
    robot = EmmaSim(config)
    robot.connect()
    try:
        ready = np.concatenate([READY_JOINTS, [0.1, 0.05]])
        action = dict(zip(schema.ROBOT_COMMAND_NAMES, ready.tolist(), strict=True))
        sent = [robot.send_action(action) for _ in range(300)]
        noise = np.array([[s[k] for k in schema.ROBOT_COMMAND_NAMES] for s in sent]) - ready
        arm = [i for i, name in enumerate(schema.ROBOT_COMMAND_NAMES[:14]) if "gripper" not in name]
        assert 0.02 < noise[:, arm].std() < 0.04
        lag = np.corrcoef(noise[:-1, arm].ravel(), noise[1:, arm].ravel())[0, 1]
        assert lag == pytest.approx(np.exp(-1 / (30 * 0.2)), abs=0.05)  # one step of the 0.2-s correlation time
        np.testing.assert_array_equal(noise[:, [6, 13, 14, 15]], 0.0)
        with pytest.raises(CommandRejected, match="base_linear"):
            robot.send_action({**action, "base_linear.vel": 9.0})
    finally:
        robot.disconnect()
    with pytest.raises(ValueError, match="joint_noise_rad must be >= 0"):
        EmmaSimConfig(joint_noise_rad=-0.1, calibration_dir=tmp_path)


def test_base_start_noise_parks_the_base_off_the_start_pose_the_same_way_per_seed(tmp_path: Path) -> None:
    """``base_start_noise``: each episode's base starts within the half ranges of the scene's start pose (in its frame),
    the same start for the same seed, the rest of the scene (the person) as the seed draws it without the noise."""
    half = np.array([0.05, 0.04, 0.15])

    def starts(noise: tuple[float, float, float]) -> list[tuple[np.ndarray, np.ndarray]]:
        robot = EmmaSim(EmmaSimConfig(image_size=32, static=True, base_start_noise=noise, calibration_dir=tmp_path))
        robot.connect()
        try:
            out = []
            for _ in range(4):
                out.append((robot.env.sim.base_pose(), np.asarray(robot.env._layout.person)))
                robot.new_episode()
            return out
        finally:
            robot.disconnect()

    plain, noisy, again = starts((0.0, 0.0, 0.0)), starts(tuple(half)), starts(tuple(half))
    offsets = []
    for (base0, person0), (base, person), (base2, _) in zip(plain, noisy, again, strict=True):
        c, s = np.cos(base0[2]), np.sin(base0[2])
        d = base[:2] - base0[:2]
        offsets.append([c * d[0] + s * d[1], -s * d[0] + c * d[1], base[2] - base0[2]])
        np.testing.assert_allclose(base2, base, atol=1e-9)
        np.testing.assert_array_equal(person, person0)
    offsets = np.abs(np.array(offsets))
    assert np.all(offsets <= half + 1e-6) and np.all(offsets.max(axis=0) > 0.2 * half)
    with pytest.raises(ValueError, match="base_start_noise"):
        EmmaSimConfig(base_start_noise=(0.0, 0.5, 0.0), calibration_dir=tmp_path)


def test_robot_starts_a_new_seeded_episode_after_its_episode_time(tmp_path: Path) -> None:
    """The episode time counts from the episode's first observation: lerobot-record starts its episode timer after
    connect() (creating the dataset, warming up), and a clock from connect() put the next scene into the first
    episode's last frames (its odometry, read back as a velocity, turned at 44 rad/s between two frames)."""
    robot = EmmaSim(EmmaSimConfig(image_size=32, episode_time_s=0.05, reset_time_s=0.0, calibration_dir=tmp_path))
    robot.connect()
    try:
        first = robot.env.sim.data.body("wine_glass").xpos.copy()
        time.sleep(0.1)  # longer than an episode between connect() and the first observation
        robot.get_observation()
        assert robot.episode_index == 0
        time.sleep(0.1)
        robot.get_observation()
        assert robot.episode_index == 1
        assert np.linalg.norm(robot.env.sim.data.body("wine_glass").xpos - first) > 1e-3
    finally:
        robot.disconnect()


@pytest.mark.slow
def test_lerobot_record_cli_records_a_dataset_lerobot_loads(
    tmp_path: Path, console_script: Callable[[str], str], run_command: Callable[..., subprocess.CompletedProcess[str]]
) -> None:
    root = tmp_path / "ds"
    cmd = [
        console_script("lerobot-record"),
        "--robot.type=emma_sim",
        "--robot.image_size=64",
        "--robot.episode_time_s=2",
        "--robot.reset_time_s=0.5",
        "--teleop.type=emma_expert",
        "--dataset.repo_id=local/emma_sim_test",
        f"--dataset.root={root}",
        "--dataset.num_episodes=2",
        "--dataset.single_task=Hand over the wine glass",
        "--dataset.push_to_hub=false",
        "--dataset.episode_time_s=2",
        "--dataset.reset_time_s=0.5",
        "--play_sounds=false",
    ]
    run_command(cmd, timeout=240)

    ds = LeRobotDataset("local/emma_sim_test", root=root)
    assert ds.num_episodes == 2 and ds.meta.robot_type == "emma_sim"
    assert tuple(ds.features["observation.state"]["names"]) == robot_observation.ROBOT_STATE_NAMES
    assert tuple(ds.features["action"]["names"]) == schema.ROBOT_COMMAND_NAMES
    assert set(ds.meta.camera_keys) == {f"observation.images.{c}" for c in rig.CAMERA_NAMES}
    frame = ds[ds.num_frames - 1]
    assert frame["observation.images.ego"].shape == (3, 64, 64)
    state = robot_observation.split_robot_state(frame["observation.state"].numpy())
    assert state[schema.OBS_EMBODIMENT][0] == float(schema.Embodiment.ROBOT)
