"""The ``emma`` robot end to end on simulated hardware: two Dynamixel chains on pseudo-terminals, a TRACER on
python-can's virtual bus, and frame-serving cameras registered with LeRobot's camera layer.

Nothing of ours is mocked: the robot's own arm buses (LeRobot ``DynamixelMotorsBus``), TRACER driver and
LeRobot's camera factory run against device simulators, and assertions are made on what the devices saw
(servo registers and joint angles, CAN frames) and on LeRobot's own loaders.
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import draccus
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # imported up front: a slow import holds the GIL
from lerobot.motors import MotorCalibration
from lerobot.robots import RobotConfig
from lerobot.robots.utils import make_robot_from_config
from lerobot.utils.feature_utils import build_dataset_frame, hw_to_dataset_features

import lerobot_emma  # noqa: F401  (registers the plugin classes)
from lerobot_emma import robot_observation, schema
from lerobot_emma.embodiment import rig, viperx
from lerobot_emma.robot_command import LIMIT_MARGIN, CommandRejected
from lerobot_emma.robots.emma import EmmaRobotConfig
from lerobot_emma.robots.emma import sim_devices as sd
from lerobot_emma.robots.emma.emma import EmmaRobot
from lerobot_emma.robots.emma.viperx_bus import ArmBusError
from lerobot_emma.robots.tracer import TracerConfig, TracerConnectionError, TracerFeedbackError
from tests.robots.patterncamera import pattern_cameras
from tests.robots.polling import wait_for

pytestmark = pytest.mark.usefixtures("slow_dynamixel_host")

TICK = 2 * math.pi / 4096


# --- fixtures -----------------------------------------------------------------------------------------------
@dataclass
class Hardware:
    left: sd.DynamixelChainSim
    right: sd.DynamixelChainSim
    base: sd.TracerSim | None
    channel: str


@pytest.fixture
def hw() -> Iterator[Hardware]:
    left = sd.DynamixelChainSim(sd.viperx_servos(shadow_offsets={"shoulder": 30}), speed=20.0)
    right = sd.DynamixelChainSim(sd.viperx_servos(shadow_offsets={"elbow": -17}), speed=20.0)
    for chain in (left, right):
        sd.interbotix_eeprom(chain)
    channel = f"emma-test-{uuid.uuid4().hex}"
    base = sd.TracerSim(channel)
    yield Hardware(left, right, base, channel)
    for chain in (left, right):
        chain.close()
    base.close()


def make_config(hw: Hardware, tmp_path: Path, **overrides: Any) -> EmmaRobotConfig:
    kwargs: dict[str, Any] = dict(
        id="test_emma",
        calibration_dir=tmp_path / "calibration",
        left_arm_port=hw.left.port,
        right_arm_port=hw.right.port,
        base=TracerConfig(channel=hw.channel, interface="virtual", feedback_timeout=0.3, connect_timeout=0.5),
        cameras=pattern_cameras(),
        max_relative_target=0.3,
        rest_max_step=0.3,
        rest_period=0.005,
        rest_tolerance=0.02,
        rest_timeout=5.0,
    )
    kwargs.update(overrides)
    return EmmaRobotConfig(**kwargs)


@pytest.fixture
def robot(hw: Hardware, tmp_path: Path) -> Iterator[EmmaRobot]:
    r = EmmaRobot(make_config(hw, tmp_path))
    r.connect()
    yield r
    if r.base.is_connected or any(a.is_connected for a in r.arms.values()):
        try:
            r.disconnect()
        except Exception:  # noqa: BLE001 - a test may leave a failed device behind
            pass


def hold_action(robot: EmmaRobot) -> dict[str, float]:
    q = robot.read_joints()
    action = {f"{j}.pos": float(v) for j, v in zip(schema.JOINT_NAMES, q, strict=True)}
    action.update({"base_linear.vel": 0.0, "base_angular.vel": 0.0})
    return action


def sim_joints(hw: Hardware) -> np.ndarray:
    """The simulated arms' true joint vector (angles, gripper opening) in schema order."""
    out = []
    for chain in (hw.left, hw.right):
        out += [chain.angle(j) for j in viperx.ARM_JOINT_NAMES]
        out.append(float(viperx.gripper_opening_from_joint(chain.angle("gripper"))))
    return np.array(out)


@dataclass
class RobotCli:
    robot: RobotConfig


# --- registration and features ------------------------------------------------------------------------------
def test_registered_with_lerobot_and_built_by_its_factory(hw: Hardware, tmp_path: Path) -> None:
    assert RobotConfig.get_choice_class("emma") is EmmaRobotConfig
    robot = make_robot_from_config(make_config(hw, tmp_path))
    assert isinstance(robot, EmmaRobot) and robot.name == "emma"
    args = ["--robot.type=emma", "--robot.base.v_max=0.8", "--robot.rig.ego_tilt_deg=40"]
    cfg = draccus.parse(RobotCli, args=args).robot  # how lerobot-record parses --robot.*
    assert isinstance(cfg, EmmaRobotConfig) and cfg.base.v_max == 0.8 and cfg.rig.ego_tilt_deg == 40
    assert set(cfg.cameras) == set(rig.CAMERA_NAMES) and cfg.cameras["wrist_left"].type == "intelrealsense"
    assert cfg.cameras["ego"].type == "aria"


def test_features_identical_to_emma_sim(hw: Hardware, tmp_path: Path) -> None:
    from lerobot_emma.robots.emma_sim import EmmaSim, EmmaSimConfig

    emma = EmmaRobot(make_config(hw, tmp_path))
    sim = EmmaSim(EmmaSimConfig(calibration_dir=tmp_path / "sim"))
    assert list(emma.observation_features.items()) == list(sim.observation_features.items())  # order matters
    assert list(emma.action_features.items()) == list(sim.action_features.items())
    assert emma.observation_features == robot_observation.robot_observation_features()
    assert list(emma.action_features) == list(schema.ROBOT_COMMAND_NAMES) and len(emma.action_features) == 16


def test_config_rejects_bad_values(hw: Hardware, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="cameras must be exactly"):
        make_config(hw, tmp_path, cameras={"ego": pattern_cameras()["ego"]})
    with pytest.raises(ValueError, match="rest_pose_left"):
        make_config(hw, tmp_path, rest_pose_left=(0.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="v_max"):
        TracerConfig(v_max=2.0)


# --- connect, calibration file, observations ----------------------------------------------------------------
def test_connect_calibrates_and_saves_a_lerobot_calibration_file(
    robot: EmmaRobot, hw: Hardware, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "calibration" / "test_emma.json"
    assert robot.calibration_fpath == path and path.is_file()
    with open(path) as f, draccus.config_type("json"):
        loaded = draccus.load(dict[str, MotorCalibration], f)  # LeRobot's own loader
    assert len(loaded) == 18 and loaded["left_shoulder_shadow"].homing_offset == -30
    assert loaded["right_elbow_shadow"].homing_offset == 17 and loaded["right_gripper"].id == 9
    robot.disconnect()
    monkeypatch.setattr("builtins.input", lambda *_: pytest.fail("a matching calibration must not prompt"))
    again = EmmaRobot(make_config(hw, tmp_path))
    again.connect()
    assert again.is_calibrated and again.is_connected
    again.disconnect()


def test_observation_matches_the_simulated_hardware(robot: EmmaRobot, hw: Hardware) -> None:
    action = hold_action(robot)
    target = np.array([0.3, -0.5, 0.6, 0.2, 0.4, -0.3, 0.8, -0.2, 0.1, 0.3, -0.4, 0.5, 0.7, 0.1])
    for _ in range(10):
        action.update({f"{j}.pos": float(v) for j, v in zip(schema.JOINT_NAMES, target, strict=True)})
        robot.send_action(action)
        time.sleep(0.02)
    assert wait_for(lambda: np.max(np.abs(sim_joints(hw) - target)) < 3 * TICK, 2.0)
    obs = robot.get_observation()
    assert list(obs) == list(robot.observation_features)
    state = np.array([obs[f"{j}.pos"] for j in schema.JOINT_NAMES])
    truth = sim_joints(hw)
    assert state[:6] == pytest.approx(truth[:6], abs=TICK) and state[7:13] == pytest.approx(truth[7:13], abs=TICK)
    assert state[[6, 13]] == pytest.approx(truth[[6, 13]], abs=2 / 1377)
    ee = np.array([obs[f"ee.{n}.pos"] for n in schema.EE_NAMES])
    assert ee == pytest.approx(rig.grippers_in_camera(truth, rig.RigGeometry()), abs=2e-3)  # FK of the true pose
    assert obs["embodiment.pos"] == float(schema.Embodiment.ROBOT)
    for k, name in enumerate(rig.CAMERA_NAMES):
        assert obs[name].shape == (224, 224, 3) and obs[name].dtype == np.uint8
        assert obs[name][100, 100].tolist() == [10 * (k + 1) + c for c in range(3)]


def test_base_command_reaches_the_bus_and_odometry_integrates(robot: EmmaRobot, hw: Hardware) -> None:
    action = hold_action(robot)
    action.update({"base_linear.vel": 0.5, "base_angular.vel": 0.0})
    t0 = time.time()
    while time.time() - t0 < 0.5:
        sent = robot.send_action(action)
        time.sleep(0.02)
    assert (sent["base_linear.vel"], sent["base_angular.vel"]) == (0.5, 0.0)
    assert hw.base is not None and any(c[1:] == (0.5, 0.0) for c in hw.base.commands_since(t0))
    obs = robot.get_observation()
    assert obs["base.x.pos"] == pytest.approx(hw.base.distance, abs=0.03) and obs["base.x.pos"] > 0.15
    ego = robot.config.rig.ego_pos  # the camera pose follows the odometry pose (heading 0: a pure x shift)
    assert (obs["camera.x.pos"], obs["camera.y.pos"], obs["camera.z.pos"]) == pytest.approx(
        (obs["base.x.pos"] + ego[0], obs["base.y.pos"] + ego[1], ego[2]), abs=1e-5
    )
    action.update({"base_linear.vel": 1.7, "base_angular.vel": -1.6})  # within the margin of the limits
    sent = robot.send_action(action)
    assert (sent["base_linear.vel"], sent["base_angular.vel"]) == (1.6, -1.5)  # clamped
    assert wait_for(lambda: hw.base.last_command()[1:] == (1.6, -1.5), 0.2)


# --- safety -------------------------------------------------------------------------------------------------
def test_stalled_control_loop_stops_the_base_by_watchdog(robot: EmmaRobot, hw: Hardware) -> None:
    action = hold_action(robot)
    action["base_linear.vel"] = 0.4
    t0 = time.time()
    robot.send_action(action)  # then the policy hangs: no further send_action
    assert hw.base is not None and wait_for(lambda: hw.base.commands_since(t0) and hw.base.v == 0.4, 0.3)
    timeout = robot.config.base.watchdog_timeout

    def stops_after_driving() -> list[tuple[float, float, float]]:
        """The commands from the first drive command on, once a stop follows it (the driver may repeat the hold
        just before driving: that zero is not the watchdog's)."""
        commands = hw.base.commands_since(t0)
        driving = next((i for i, c in enumerate(commands) if c[1] == 0.4), len(commands))
        return commands[driving:] if any(c[1:] == (0.0, 0.0) for c in commands[driving:]) else []

    assert wait_for(stops_after_driving, timeout + 0.5)
    first_zero = next(c[0] for c in stops_after_driving() if c[1:] == (0.0, 0.0))
    assert timeout <= first_zero - t0 <= timeout + 0.3  # the driver thread wakes every few ms; slack for a busy CI


def test_arm_targets_clamped_to_limits_and_per_step_change(robot: EmmaRobot, hw: Hardware) -> None:
    present = robot.read_joints()
    action = hold_action(robot)
    shoulder = viperx.ARM_JOINTS[1]
    margin = LIMIT_MARGIN * (shoulder.upper - shoulder.lower)
    action["left_shoulder.pos"] = shoulder.lower - 0.5 * margin  # beyond the limit, within the margin: clamped
    action["right_elbow.pos"] = float(present[9] + 1.0)  # a 1 rad jump
    sent = robot.send_action(action)
    assert sent["left_shoulder.pos"] == pytest.approx(present[1] - 0.3, abs=TICK)  # max_relative_target 0.3
    assert sent["right_elbow.pos"] == pytest.approx(present[9] + 0.3, abs=TICK)
    for _ in range(20):
        sent = robot.send_action(action)
        time.sleep(0.01)
    assert sent["left_shoulder.pos"] >= viperx.ARM_JOINTS[1].lower  # never past the joint limit
    assert wait_for(lambda: hw.left.angle("shoulder") >= viperx.ARM_JOINTS[1].lower - TICK, 1.0)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("left_elbow.pos", math.nan, "left_elbow.pos=nan"),
        ("base_linear.vel", math.inf, "base_linear.vel=inf"),
        ("right_waist.pos", 90.0, "right_waist.pos=90"),  # degrees by mistake
        ("left_gripper.pos", 2.0, "left_gripper.pos=2"),  # a 0-100 scale
        ("base_linear.vel", 1e6, "base_linear.vel=1e"),  # a runaway base command is not driven at full speed
        ("base_angular.vel", -1.7, "base_angular.vel=-1.7"),  # limit 1.5 rad/s, clamped up to 1.65
    ],
)
def test_bad_action_rejected_arms_hold_base_stops(
    robot: EmmaRobot, hw: Hardware, key: str, value: float, match: str
) -> None:
    action = hold_action(robot)
    action.update({"base_linear.vel": 0.4})
    robot.send_action(action)
    assert hw.base is not None and wait_for(lambda: hw.base.v == 0.4, 0.3)
    n_left, n_right = len(hw.left.writes("Goal_Position")), len(hw.right.writes("Goal_Position"))
    bad = dict(action, **{key: value})
    t0 = time.time()
    with pytest.raises(CommandRejected, match="rejected robot command") as info:
        robot.send_action(bad)
    assert match in str(info.value)
    assert (len(hw.left.writes("Goal_Position")), len(hw.right.writes("Goal_Position"))) == (n_left, n_right)
    assert wait_for(lambda: hw.base.commands_since(t0) and hw.base.v == 0.0, 0.3)
    assert all(c[1:] == (0.0, 0.0) for c in hw.base.commands_since(t0))
    missing = dict(action)
    del missing["right_gripper.pos"]
    with pytest.raises(ValueError, match="missing"):
        robot.send_action(missing)


def test_motor_bus_timeout_raises_and_stops_the_base(robot: EmmaRobot, hw: Hardware) -> None:
    action = hold_action(robot)
    action["base_linear.vel"] = 0.3
    robot.send_action(action)
    assert hw.base is not None and wait_for(lambda: hw.base.v == 0.3, 0.3)
    hw.right.servo(6).responding = False
    t0 = time.time()
    with pytest.raises(ArmBusError, match=hw.right.port):
        robot.send_action(action)
    assert wait_for(lambda: hw.base.v == 0.0, 0.3)
    cmds = hw.base.commands_since(t0)
    first_zero = next(c[0] for c in cmds if c[1:] == (0.0, 0.0))
    # while the bus read hangs the watchdog already zeroes the base; the error then stops it for good
    assert first_zero - t0 <= robot.config.base.watchdog_timeout + 0.15
    assert all(c[1:] == (0.0, 0.0) for c in cmds if c[0] >= first_zero)
    with pytest.raises(ArmBusError):
        robot.get_observation()
    hw.right.servo(6).responding = True


def test_missing_base_feedback_raises_and_stops(robot: EmmaRobot, hw: Hardware) -> None:
    action = hold_action(robot)
    action["base_linear.vel"] = 0.3
    robot.send_action(action)
    assert hw.base is not None
    hw.base.feedback_on = False
    time.sleep(robot.config.base.feedback_timeout + 0.15)
    with pytest.raises(TracerFeedbackError):
        robot.get_observation()
    assert wait_for(lambda: hw.base.v == 0.0, 0.3)
    with pytest.raises(TracerFeedbackError):
        robot.send_action(action)


def test_silent_can_bus_fails_connect_and_releases_the_arms(hw: Hardware, tmp_path: Path) -> None:
    assert hw.base is not None
    hw.base.close()
    hw.base = None
    r = EmmaRobot(make_config(hw, tmp_path))
    with pytest.raises(TracerConnectionError, match="no feedback"):
        r.connect()
    assert not r.is_connected and not any(arm.is_connected for arm in r.arms.values())


def test_disconnect_stops_base_parks_arms_then_disables_torque(robot: EmmaRobot, hw: Hardware) -> None:
    action = hold_action(robot)
    action["base_linear.vel"] = 0.3
    robot.send_action(action)
    assert hw.base is not None and wait_for(lambda: hw.base.v == 0.3, 0.3)
    t0 = time.time()
    robot.disconnect()
    assert hw.base.v == 0.0 and all(c[1:] == (0.0, 0.0) for c in hw.base.commands_since(t0))
    rest = np.asarray(robot.config.rest_pose_left)
    for chain in (hw.left, hw.right):
        assert all(chain.servo(i).get("Torque_Enable") == 0 for i in range(1, 10))
        for spec in viperx.ARM_JOINTS:  # every servo was switched off only once its joint was at rest
            expected = float(np.clip(rest[viperx.ARM_JOINT_NAMES.index(spec.name)], spec.lower, spec.upper))
            for dxl_id in spec.servo_ids:
                assert chain.torque_off_angles[dxl_id] == pytest.approx(expected, abs=0.021)
    assert not robot.is_connected


def test_arm_that_cannot_park_keeps_torque(hw: Hardware, tmp_path: Path) -> None:
    r = EmmaRobot(make_config(hw, tmp_path, rest_timeout=1.5))  # the free arm parks within it on a busy machine
    r.connect()
    hw.left.blocked.add("elbow")  # an obstacle under the forearm
    with pytest.raises(ArmBusError, match="left arm did not reach its rest pose"):
        r.disconnect()
    assert all(hw.left.servo(i).get("Torque_Enable") == 1 for i in range(1, 10))  # holds
    assert all(hw.right.servo(i).get("Torque_Enable") == 0 for i in range(1, 10))  # parked and released
    assert hw.base is not None and hw.base.v == 0.0


def test_interrupt_inside_a_session_stops_and_parks(hw: Hardware, tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt):
        with EmmaRobot(make_config(hw, tmp_path)) as r:
            action = hold_action(r)
            action["base_angular.vel"] = 0.5
            r.send_action(action)
            assert hw.base is not None and wait_for(lambda: hw.base.w == 0.5, 0.3)
            raise KeyboardInterrupt  # Ctrl-C in the control loop
    assert hw.base.w == 0.0 and hw.base.last_command()[1:] == (0.0, 0.0)
    assert all(hw.left.servo(i).get("Torque_Enable") == 0 for i in range(1, 10))


# --- LeRobot's own tools ------------------------------------------------------------------------------------
def test_lerobot_calibrate_runs_on_emma(hw: Hardware, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import logging

    from lerobot.scripts.lerobot_calibrate import CalibrateConfig, calibrate

    root = logging.getLogger()
    saved = (root.level, list(root.handlers))
    monkeypatch.setattr(root, "handlers", saved[1])  # lerobot's init_logging reconfigures the root logger
    monkeypatch.setattr(root, "level", saved[0])
    cfg = make_config(hw, tmp_path)
    calibrate(CalibrateConfig(robot=cfg))  # no file yet: measures and saves without asking
    path = tmp_path / "calibration" / "test_emma.json"
    first = path.read_text()
    answers = iter(["c"])  # second run: a file exists, the user asks for a new calibration
    monkeypatch.setattr("builtins.input", lambda *_: next(answers))
    calibrate(CalibrateConfig(robot=cfg))
    assert path.read_text() == first  # same servos, same calibration
    assert all(hw.left.servo(i).get("Torque_Enable") == 0 for i in range(1, 10))  # parked and released


def test_recorded_frames_round_trip_through_lerobot_dataset(robot: EmmaRobot, tmp_path: Path) -> None:
    features = {
        **hw_to_dataset_features(robot.action_features, "action", use_video=False),
        **hw_to_dataset_features(robot.observation_features, "observation", use_video=False),
    }
    assert features["observation.state"]["names"] == list(robot_observation.ROBOT_STATE_NAMES)
    assert features["action"]["names"] == list(schema.ROBOT_COMMAND_NAMES)
    ds = LeRobotDataset.create("local/emma_test", fps=30, features=features, root=tmp_path / "ds", robot_type="emma")
    states = []
    for _ in range(2):
        obs = robot.get_observation()
        sent = robot.send_action(hold_action(robot))
        frame = {**build_dataset_frame(features, obs, "observation"), **build_dataset_frame(features, sent, "action")}
        states.append(frame["observation.state"])
        ds.add_frame({**frame, "task": "hold"})
    ds.save_episode()
    ds.finalize()
    back = LeRobotDataset("local/emma_test", root=tmp_path / "ds")
    assert len(back) == 2
    got = back[1]["observation.state"].numpy()
    assert got == pytest.approx(states[1], abs=1e-6)
    parts = robot_observation.split_robot_state(got)
    assert parts[schema.OBS_EMBODIMENT][0] == float(schema.Embodiment.ROBOT)
    assert tuple(back[0]["observation.images.ego"].shape) == (3, 224, 224)


# --- Aria camera --------------------------------------------------------------------------------------------
def test_aria_camera_without_the_sdk_explains_how_to_install_it() -> None:
    import importlib.util

    from lerobot_emma.robots.emma import AriaCameraConfig
    from lerobot_emma.robots.emma.aria_camera import AriaCamera

    cam = AriaCamera(AriaCameraConfig(fps=30, width=224, height=224))
    if importlib.util.find_spec("aria") is None:
        with pytest.raises(ImportError, match="projectaria_client_sdk"):
            cam.connect()
        assert AriaCamera.find_cameras() == []
    else:  # the SDK is installed: the lazy import must give it
        from lerobot_emma.robots.emma.aria_camera import import_aria_sdk

        assert hasattr(import_aria_sdk(), "DeviceClient")
    with pytest.raises(ValueError, match="device_ip"):
        AriaCameraConfig(interface="wifi")


def test_aria_calibration_feeds_the_human_data_rectifier() -> None:
    from projectaria_tools.core.calibration import get_linear_camera_calibration

    from lerobot_emma.aria.calibration import calibration_from_projectaria
    from lerobot_emma.robots.emma.aria_camera import make_rectifier
    from lerobot_emma.robots.emma.config_aria_camera import AriaCameraConfig

    src = get_linear_camera_calibration(400, 400, 200.0, "camera-rgb")  # a pinhole "sensor", f = 200 px
    calib = calibration_from_projectaria(src)
    assert calib.model == "Linear" and calib.image_size == (400, 400) and calib.label == "camera-rgb"
    assert calib.focal_length == (200.0, 200.0) and np.allclose(calib.T_device_camera, np.eye(4))
    frame = np.zeros((400, 400, 3), dtype=np.uint8)
    cx, cy = calib.principal_point
    u_src = round(cx + 100)
    frame[round(cy) - 1 : round(cy) + 2, u_src - 1 : u_src + 2] = 255  # a dot 100 px right of the centre
    config = AriaCameraConfig(fps=30, width=224, height=224, fov_deg=90.0, rotate_upright=False)
    out = make_rectifier(calib, frame, config)(frame)
    assert out.shape == (224, 224, 3)
    # pinhole geometry: a ray at x/z = (u - cx) / 200 lands at 111.5 + 112 x/z in a 90 deg, 224 px image
    expected_u = 111.5 + 112.0 * (u_src - cx) / 200.0
    row = out[112, :, 0].astype(float)
    assert abs(float(np.argmax(row)) - expected_u) <= 1.0
