"""The EMMA hardware robot as a LeRobot ``Robot``: ``lerobot-record / -replay / -calibrate --robot.type=emma``.

Hardware: two ViperX 300s arms (LeRobot ``DynamixelMotorsBus``, :mod:`.viperx_bus`), an AgileX TRACER base
over classical CAN (:mod:`lerobot_emma.robots.tracer`), Aria glasses as the ego camera and RealSense D405
wrist cameras through LeRobot's camera layer.

Features are those of ``emma_sim``, from :mod:`lerobot_emma.embodiment.rig`: observations
``robot_observation_features()`` (the schema's robot observation keys flattened, computed by
``RobotObservationBuilder`` from the 14 joint readings and the odometry pose, plus ``ego``,
``wrist_left`` and ``wrist_right`` frames resized to the schema's image shape); actions
``robot_action_features()``: 14 joint targets (rad, gripper opening [0, 1]) and the base command
(``base_linear.vel`` m/s, ``base_angular.vel`` rad/s).

Safety, whatever the policy outputs:

* ``send_action`` rejects a missing key or a command that ``lerobot_emma.robot_command.check_command``
  rejects (NaN/inf, or a value beyond a joint or base limit by more than 5% of its range; the same rule as
  ``emma_sim`` and the env) with ``ValueError``: nothing is written to the arms (they hold their last goal)
  and the base is commanded to zero. Accepted commands are clamped to the limits, arm targets also to
  ``max_relative_target`` per step from the present position, the base command by the TRACER driver to its
  caps (lowered by config, if so), whose watchdog zeroes it when commands stop for
  ``base.watchdog_timeout`` (default 0.2 s), e.g. when the process hangs or is interrupted.
* An arm bus failure (port, timeout, servo error, shadow mismatch), a CAN error or missing TRACER feedback,
  or a camera failure raises a clear error after commanding the base to zero.
* ``disconnect()`` (also on Ctrl-C through ``lerobot-record``'s ``finally`` or a ``with`` block) stops the
  base first, then parks both arms at the rest pose and disables torque only once they are there; an arm
  that cannot reach it keeps torque on (holding) and the error is reported.
"""

from __future__ import annotations

import logging
import time
from functools import cached_property
from typing import Any

import cv2
import numpy as np
from lerobot.cameras import make_cameras_from_configs
from lerobot.robots import Robot
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from lerobot_emma import robot_observation, schema
from lerobot_emma.embodiment import rig
from lerobot_emma.robot_command import CommandRejected, check_command
from lerobot_emma.robots.emma.config_emma import EmmaRobotConfig
from lerobot_emma.robots.emma.viperx_bus import ArmBusError, ViperXArm
from lerobot_emma.robots.tracer import TracerBase, TracerError

logger = logging.getLogger(__name__)

SIDES = schema.SIDES
JOINT_KEYS = tuple(f"{j}.pos" for j in schema.JOINT_NAMES)
BASE_KEYS = ("base_linear.vel", "base_angular.vel")


class EmmaRobot(Robot):
    """Aria + 2x ViperX 300s + AgileX TRACER with the features of ``emma_sim`` (see module docstring)."""

    config_class = EmmaRobotConfig
    name = "emma"

    def __init__(self, config: EmmaRobotConfig) -> None:
        super().__init__(config)
        self.config = config
        self.arms: dict[str, ViperXArm] = {
            side: ViperXArm(
                port=getattr(config, f"{side}_arm_port"),
                prefix=f"{side}_",
                calibration=self.calibration,
                max_relative_target=self._arm_caps(side),
                shadow_tolerance=config.shadow_tolerance,
                gripper_current_limit=config.gripper_current_limit,
            )
            for side in SIDES
        }
        self.base = TracerBase(config.base)
        self.cameras = make_cameras_from_configs(config.cameras)
        self.builder = robot_observation.RobotObservationBuilder(config.rig)
        half = len(schema.JOINT_NAMES) // 2
        self._slices = {side: slice(i * half, (i + 1) * half) for i, side in enumerate(SIDES)}

    def _arm_caps(self, side: str) -> float | dict[str, float] | None:
        cap = self.config.max_relative_target
        if not isinstance(cap, dict):
            return None if cap is None else float(cap)
        names = [j for j in schema.JOINT_NAMES if j.startswith(f"{side}_")]
        missing = [n for n in names if n not in cap]
        if missing:
            raise ValueError(f"emma robot config: max_relative_target is missing {missing}")
        return {n: float(cap[n]) for n in names}

    # -- features --
    @cached_property
    def observation_features(self) -> dict[str, type | tuple]:
        return robot_observation.robot_observation_features((self.config.image_size, self.config.image_size, 3))

    @cached_property
    def action_features(self) -> dict[str, type]:
        return robot_observation.robot_action_features()

    # -- lifecycle --
    @property
    def is_connected(self) -> bool:
        return (
            all(arm.is_connected for arm in self.arms.values())
            and self.base.is_connected
            and all(cam.is_connected for cam in self.cameras.values())
        )

    @property
    def is_calibrated(self) -> bool:
        return all(arm.is_calibrated for arm in self.arms.values())

    def connect(self, calibrate: bool = True) -> None:
        """Arms (ping, calibration check, configure), then base (CAN mode, feedback), then cameras."""
        if self.is_connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        try:
            for arm in self.arms.values():
                arm.connect()
            if self.is_calibrated:
                self.configure()
            elif calibrate:
                logger.info("%s: servos do not match the calibration file (or there is none): calibrating", self)
                self.calibrate()
            else:
                logger.warning("%s is not calibrated: arms left with torque off (run lerobot-calibrate)", self)
            self.base.connect()
            self.base.reset_pose()
            for cam in self.cameras.values():
                cam.connect()
        except BaseException:
            self._release(park=False)
            raise
        self.builder.reset()
        logger.info("%s connected", self)

    def calibrate(self) -> None:
        """Write the calibration file to the servos, or measure a new one (``calibration_pose``) and save it."""
        if self.calibration:
            answer = input(
                f"Press ENTER to write the calibration file of id {self.id} to the servos, or type 'c' and press "
                "ENTER to calibrate again: "
            )
            if answer.strip().lower() != "c":
                for arm in self.arms.values():
                    arm.apply_calibration(self.calibration)
                self.configure()
                return
        calibration = {}
        for arm in self.arms.values():
            calibration.update(arm.calibrate(self.config.calibration_pose))
        self.calibration = calibration
        self._save_calibration()
        logger.info("%s: calibration saved to %s", self, self.calibration_fpath)
        self.configure()

    def configure(self) -> None:
        """Arms: EEPROM config, shadow check, hold the present pose with torque on."""
        for arm in self.arms.values():
            arm.configure()

    def reset_episode(self) -> None:
        """Restart the waypoint history and the odometry pose (a new episode's world frame)."""
        self.builder.reset()
        if self.base.is_connected:
            self.base.reset_pose()

    # -- I/O --
    def _stop_base(self) -> None:
        """Command zero velocity if the base is reachable (errors are already latched by the driver)."""
        try:
            if self.base.is_connected:
                self.base.stop()
        except TracerError as e:
            logger.error("%s: could not command the base to stop: %s", self, e)

    def _require_connected(self) -> None:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected. Run `.connect()` first.")

    def _fit_image(self, name: str, frame: Any) -> np.ndarray:
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"{self}: camera {name!r} returned a frame of shape {frame.shape}, expected (H, W, 3)")
        h = w = self.config.image_size
        if frame.shape[:2] != (h, w):
            frame = cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def read_joints(self) -> np.ndarray:
        """The 14 joint readings (rad, gripper openings) in ``schema.JOINT_NAMES`` order."""
        return np.concatenate([self.arms[side].read() for side in SIDES])

    def get_observation(self) -> dict[str, Any]:
        """Joints, odometry and camera frames in the flat layout of ``observation_features``."""
        try:
            self._require_connected()
            joints = self.read_joints()
            feedback = self.base.read_feedback()
            obs: dict[str, Any] = robot_observation.flatten_observation(self.builder(joints, np.asarray(feedback.pose)))
            for name in rig.CAMERA_NAMES:
                obs[name] = self._fit_image(name, self.cameras[name].read_latest())
        except BaseException:
            self._stop_base()
            raise
        return obs

    def _validate(self, action: dict[str, Any]) -> tuple[np.ndarray, float, float]:
        """The action as numbers, checked and clamped by :func:`lerobot_emma.robot_command.check_command`."""
        missing = [k for k in (*JOINT_KEYS, *BASE_KEYS) if k not in action]
        if missing:
            raise ValueError(f"{self}: action is missing {missing}")
        values, bad = [], []
        for key in (*JOINT_KEYS, *BASE_KEYS):
            try:
                values.append(float(action[key]))
            except (TypeError, ValueError):
                bad.append(f"{key}={action[key]!r}")
        if bad:
            raise ValueError(f"{self}: rejected non-numeric action ({', '.join(bad)}): arms hold, base stopped")
        try:
            command = check_command(np.array(values))
        except CommandRejected as exc:
            raise CommandRejected(f"{self}: {exc}: arms hold, base stopped") from None
        return command[:14], float(command[14]), float(command[15])

    def send_action(self, action: dict[str, Any]) -> dict[str, float]:
        """Validate, clamp and send the 16-D command; returns the command actually sent."""
        try:
            self._require_connected()
            q, v, omega = self._validate(action)
            sent = np.empty_like(q)
            for side in SIDES:
                sent[self._slices[side]] = self.arms[side].write(q[self._slices[side]])
            v, omega = self.base.send_velocity(v, omega)
        except BaseException:
            self._stop_base()
            raise
        out = {key: float(value) for key, value in zip(JOINT_KEYS, sent, strict=True)}
        out.update({BASE_KEYS[0]: float(v), BASE_KEYS[1]: float(omega)})
        return out

    # -- shutdown --
    def _park_arms(self) -> dict[str, bool]:
        """Step both arms to their rest poses together; which ones got there within ``rest_timeout``."""
        cfg = self.config
        rest = {"left": np.asarray(cfg.rest_pose_left), "right": np.asarray(cfg.rest_pose_right)}
        reached = {side: False for side, arm in self.arms.items() if arm.is_connected and arm.bus.calibration}
        failed: set[str] = set()
        deadline = time.monotonic() + cfg.rest_timeout
        while True:
            for side in reached:
                if reached[side] or side in failed:
                    continue
                try:
                    reached[side] = self.arms[side].step_towards(rest[side], cfg.rest_max_step, cfg.rest_tolerance)
                except ArmBusError as e:
                    logger.error("%s: %s arm failed while parking: %s", self, side, e)
                    failed.add(side)
            pending = [s for s in reached if not reached[s] and s not in failed]
            if not pending or time.monotonic() > deadline:
                return reached
            time.sleep(cfg.rest_period)

    def _release(self, park: bool) -> list[BaseException]:
        """Stop the base, optionally park the arms, release torque only where parked; collect errors."""
        errors: list[BaseException] = []
        try:
            self.base.disconnect()
        except TracerError as e:
            errors.append(e)
        reached = self._park_arms() if park else {}
        for side, arm in self.arms.items():
            if not arm.is_connected:
                continue
            torque_off = self.config.disable_torque_on_disconnect and reached.get(side, False)
            if park and side in reached and not reached[side]:
                errors.append(
                    ArmBusError(
                        f"{self}: {side} arm did not reach its rest pose within {self.config.rest_timeout} s: "
                        "torque left ON so it holds; support it and power it off by hand"
                    )
                )
            try:
                arm.disconnect(disable_torque=torque_off)
            except ArmBusError as e:
                errors.append(e)
                try:
                    arm.bus.port_handler.closePort()
                except Exception:  # noqa: BLE001 - best effort
                    pass
        for cam in self.cameras.values():
            try:
                if cam.is_connected:
                    cam.disconnect()
            except Exception as e:  # noqa: BLE001 - keep releasing the others
                errors.append(e)
        return errors

    def disconnect(self) -> None:
        """Stop the base, park the arms at the rest pose, then disable torque; raise the first error after."""
        if not (self.base.is_connected or any(arm.is_connected for arm in self.arms.values())):
            raise DeviceNotConnectedError(f"{self} is not connected.")
        errors = self._release(park=True)
        for e in errors:
            logger.error("%s: %s", self, e)
        if errors:
            raise errors[0]
        logger.info("%s disconnected", self)
