"""One ViperX 300s arm on LeRobot's own ``DynamixelMotorsBus``: units, shadow servos, calibration, clamping.

Servos (from :mod:`lerobot_emma.embodiment.viperx`, i.e. Interbotix's ``vx300s.yaml``)
    IDs 1..9 = waist, shoulder (2) + shoulder shadow (3), elbow (4) + elbow shadow (5), forearm_roll,
    wrist_angle, wrist_rotate, gripper. XM540-W270 for IDs 1-7, XM430-W350 for 8-9. 1 Mbit/s.

Shadow servos: explicit pairing, not ``Secondary_ID``
    Interbotix's driver sets a shadow's ``Secondary_ID`` register to its primary's ID, so the shadow
    executes every instruction sent to the primary without answering, and at start-up it rewrites the
    shadow's ``Homing_Offset`` so both report the same position (``xs_driver.cpp``,
    ``init_operating_modes``, ``calibrate: true``); the primary and shadow have opposite ``Drive_Mode``
    bit 0 (vx300s.yaml: shoulder 1 / shoulder_shadow 0) because the shadow is mounted mirrored. We keep
    the drive modes but pair the servos explicitly instead: both are motors of the LeRobot bus,
    ``Secondary_ID`` is disabled (255), and every goal is one SYNC WRITE carrying the same value for the
    primary and its shadow, so they receive it in the same packet. Why: with ``Secondary_ID`` every
    write addressed to the primary (LeRobot writes ``Homing_Offset`` and the position limits per ID in
    ``write_calibration``) would also overwrite the shadow's own calibration, and the shadow could not
    be read, so a slipped or unpowered shadow would go unnoticed. Here each read compares the shadow with
    its primary and raises :class:`ShadowMismatchError` beyond ``shadow_tolerance`` rad.

Units
    LeRobot normalises ``Present_Position`` / ``Goal_Position``: arm joints in ``MotorNormMode.DEGREES``
    (``deg = (ticks - mid) * 360 / 4095`` with ``mid`` the centre of the calibrated range), the gripper in
    ``RANGE_0_100`` over its calibrated closed..open range. The schema wants radians, with 0 at the
    Interbotix zero pose where the servo reads 2048 (dynamixel-workbench's ``value_of_zero_radian_position``),
    and a gripper opening in [0, 1]: ``q = (ticks - 2048) * 2 pi / 4096`` and ``opening = range / 100``.
    LeRobot converts a normalised goal back with ``int()`` (truncation), so goals are handed to it as the
    centre of the wanted tick (``tick + 0.5``), which makes the written tick the nearest one.

Calibration (a LeRobot calibration file, ``MotorCalibration`` per motor)
    ``range_min`` / ``range_max`` are the firmware position limits of the Interbotix yaml (LeRobot writes
    them to ``Min/Max_Position_Limit``); for the gripper the ALOHA closed / open angles. ``drive_mode`` is
    the yaml's. ``homing_offset`` is 0 for a factory-built arm ("factory") or measured with the arm held
    in its sleep pose ("sleep"); each shadow's offset is then measured so it reads what its primary reads.
    Every measured offset is verified by reading the servo back (the e-Manual's sign first, then the other,
    which Interbotix's driver uses for normal-mode shadows), so a firmware that disagrees cannot go unnoticed.

SDK
    dynamixel-sdk and deepdiff (extra ``hardware``) are required when a :class:`ViperXArm` is created; LeRobot's
    ``lerobot.motors.dynamixel`` imports the SDK only where it is installed, so this module imports without it.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from lerobot.motors import Motor, MotorCalibration, MotorNormMode
from lerobot.motors.dynamixel import DynamixelMotorsBus, OperatingMode
from lerobot.robots.utils import ensure_safe_goal_position

from lerobot_emma.embodiment import viperx
from lerobot_emma.extras import import_extra

logger = logging.getLogger(__name__)

ZERO_TICK = 2048
TICKS_PER_REV = 4096
LEROBOT_MAX_RES = 4095  # LeRobot's DEGREES scale: model resolution - 1
SECONDARY_ID_DISABLED = 255
MODELS = {"XM540-W270": "xm540-w270", "XM430-W350": "xm430-w350"}


class ArmBusError(ConnectionError):
    """The arm's Dynamixel bus failed: port, timeout (no status packet), corrupt packet or servo error."""


class ShadowMismatchError(ArmBusError):
    """A shadow servo does not report the position of its primary (slipped, unpowered or uncalibrated)."""


def radians_to_ticks(q: float) -> float:
    """Servo position (ticks, Interbotix zero at 2048) for a joint angle in radians."""
    return ZERO_TICK + q * TICKS_PER_REV / (2 * math.pi)


def ticks_to_radians(ticks: float) -> float:
    """Joint angle (rad) for a servo position in ticks."""
    return (ticks - ZERO_TICK) * 2 * math.pi / TICKS_PER_REV


def gripper_tick_range() -> tuple[int, int]:
    """Gripper (closed, open) ticks: ALOHA's puppet gripper angles through the Interbotix zero."""
    return round(radians_to_ticks(viperx.GRIPPER_JOINT_CLOSE)), round(radians_to_ticks(viperx.GRIPPER_JOINT_OPEN))


@dataclass(frozen=True)
class JointServos:
    """Bus motor names of one joint: its primary and its shadows."""

    joint: str
    primary: str
    shadows: tuple[str, ...]
    spec: viperx.JointSpec


def arm_joints(prefix: str = "") -> tuple[JointServos, ...]:
    """The 7 joints of an arm with bus motor names ``<prefix><joint>`` / ``<prefix><joint>_shadow[_k]``."""
    out = []
    for spec in viperx.JOINTS:
        primary = prefix + spec.name
        n = len(spec.servo_ids) - 1
        shadows = tuple(primary + ("_shadow" if n == 1 else f"_shadow_{k + 1}") for k in range(n))
        out.append(JointServos(spec.name, primary, shadows, spec))
    return tuple(out)


def make_motors(prefix: str = "") -> dict[str, Motor]:
    """LeRobot ``Motor`` table of one arm (9 servos)."""
    motors = {}
    for js in arm_joints(prefix):
        mode = MotorNormMode.RANGE_0_100 if js.spec.name == "gripper" else MotorNormMode.DEGREES
        for name, dxl_id in zip((js.primary, *js.shadows), js.spec.servo_ids, strict=True):
            motors[name] = Motor(dxl_id, MODELS[js.spec.servo_model], mode)
    return motors


def factory_calibration(prefix: str = "", homing_offsets: dict[str, int] | None = None) -> dict[str, MotorCalibration]:
    """LeRobot calibration of an arm: yaml drive modes and limits, the given (default 0) homing offsets."""
    homing_offsets = homing_offsets or {}
    calib = {}
    for js in arm_joints(prefix):
        lo, hi = gripper_tick_range() if js.spec.name == "gripper" else js.spec.position_limit_ticks
        for k, (name, dxl_id) in enumerate(zip((js.primary, *js.shadows), js.spec.servo_ids, strict=True)):
            calib[name] = MotorCalibration(
                id=dxl_id,
                drive_mode=js.spec.drive_modes[k],
                homing_offset=int(homing_offsets.get(name, 0)),
                range_min=int(lo),
                range_max=int(hi),
            )
    return calib


class ViperXArm:
    """A ViperX 300s on a ``DynamixelMotorsBus``: 7-D joint vector (6 rad + gripper opening) in and out."""

    def __init__(
        self,
        port: str,
        prefix: str = "",
        calibration: dict[str, MotorCalibration] | None = None,
        max_relative_target: float | dict[str, float] | None = None,
        shadow_tolerance: float = 0.05,
        gripper_current_limit: int | None = 300,
    ) -> None:
        self.port = port
        self.prefix = prefix
        self.joints = arm_joints(prefix)
        self.max_relative_target = max_relative_target
        self.shadow_tolerance = shadow_tolerance
        self.gripper_current_limit = gripper_current_limit
        for module, package in (("dynamixel_sdk", "dynamixel-sdk"), ("deepdiff", "deepdiff")):
            import_extra(module, package, "hardware", "The ViperX arm (Dynamixel bus)")
        mine = {k: v for k, v in (calibration or {}).items() if k in make_motors(prefix)}
        self.bus = DynamixelMotorsBus(port=port, motors=make_motors(prefix), calibration=mine)
        self._lower = np.array([js.spec.lower for js in self.joints[:-1]] + [0.0])
        self._upper = np.array([js.spec.upper for js in self.joints[:-1]] + [1.0])

    def __str__(self) -> str:
        return f"ViperX arm '{self.prefix.rstrip('_') or 'arm'}' on {self.port}"

    @property
    def lower(self) -> np.ndarray:
        """Lower limits of the 7-D joint vector (rad, gripper opening 0)."""
        return self._lower.copy()

    @property
    def upper(self) -> np.ndarray:
        """Upper limits of the 7-D joint vector (rad, gripper opening 1)."""
        return self._upper.copy()

    @property
    def names(self) -> tuple[str, ...]:
        """The joint names ``<prefix><joint>`` of the 7-D vector."""
        return tuple(js.primary for js in self.joints)

    # -- bus access with clear errors --
    def _call(self, what: str, fn: Callable, *args, **kwargs):  # noqa: ANN202
        try:
            return fn(*args, **kwargs)
        except (ConnectionError, RuntimeError, OSError) as e:
            if isinstance(e, ArmBusError):
                raise
            raise ArmBusError(f"{self}: {what} failed: {e}".strip()) from e

    @property
    def is_connected(self) -> bool:
        return self.bus.is_connected

    def connect(self) -> None:
        """Open the port and ping all 9 servos (IDs and models checked by LeRobot's handshake)."""
        self._call("connect (is the arm powered and the U2D2 on this port?)", self.bus.connect)

    @property
    def is_calibrated(self) -> bool:
        """Whether the bus's calibration equals what the servos hold (LeRobot's check)."""
        return bool(self.bus.calibration) and self._call("reading calibration", lambda: self.bus.is_calibrated)

    def _eeprom_items(self) -> list[tuple[str, str, int]]:
        """The EEPROM values this robot needs: shadow pairing off first, drive and operating modes, delays."""
        calib = self.bus.calibration or factory_calibration(self.prefix)
        items = [("Secondary_ID", name, SECONDARY_ID_DISABLED) for js in self.joints for name in js.shadows]
        for js in self.joints:
            mode = OperatingMode.CURRENT_POSITION if js.spec.name == "gripper" else OperatingMode.POSITION
            for name in (js.primary, *js.shadows):
                items += [
                    ("Drive_Mode", name, calib[name].drive_mode),
                    ("Operating_Mode", name, mode.value),
                    ("Return_Delay_Time", name, 0),
                ]
            if js.spec.name == "gripper" and self.gripper_current_limit is not None:
                items.append(("Current_Limit", js.primary, self.gripper_current_limit))
        return items

    def _write_eeprom_config(self, torque_off: bool = False) -> None:
        """Write the EEPROM values that differ (sparing write cycles); torque goes off only if one does.

        A holding arm is not dropped when its servos are already configured (``torque_off`` forces it).
        """
        items = self._eeprom_items()
        differ = []
        for item, name, value in items:
            read = self._call(f"reading {item} of {name}", self.bus.read, item, name, normalize=False, num_retry=2)
            if int(read) != value:
                differ.append((item, name, value))
        if torque_off or differ:
            self._call("disabling torque", self.bus.disable_torque, num_retry=2)
        for item, name, value in differ:  # Secondary_ID first: later writes to a primary no longer reach shadows
            self._call(f"writing {item} of {name}", self.bus.write, item, name, value, normalize=False, num_retry=2)

    def calibrate(self, pose: str = "factory", prompt: Callable[[str], str] = input) -> dict[str, MotorCalibration]:
        """Measure the homing offsets (``pose``: "factory" = 0, "sleep" = held in the sleep pose), align shadows.

        Writes and caches the calibration on the bus and returns it (the robot saves it as a LeRobot
        calibration file).
        """
        if pose not in viperx.CALIBRATION_POSES:
            raise ValueError(f"calibration pose must be one of {viperx.CALIBRATION_POSES}, got {pose!r}")
        self.bus.calibration = factory_calibration(self.prefix)
        self._write_eeprom_config(torque_off=True)
        self._call("resetting calibration", self.bus.reset_calibration)  # homing 0, full range, clears cache
        homing: dict[str, int] = {}
        if pose == "sleep":
            prompt(f"Hold {self} in its sleep pose (viperx.SLEEP_POSE, gripper closed) and press ENTER...")
            raw = self._call("reading positions", self.bus.sync_read, "Present_Position", normalize=False, num_retry=2)
            for js, q in zip(self.joints[:-1], viperx.SLEEP_POSE, strict=True):
                homing[js.primary] = self._set_homing(
                    js.primary, round(radians_to_ticks(float(q))), int(raw[js.primary])
                )
        raw = self._call("reading positions", self.bus.sync_read, "Present_Position", normalize=False, num_retry=2)
        for js in self.joints:
            for shadow in js.shadows:  # the shadow must read what its primary reads
                homing[shadow] = self._set_homing(shadow, int(raw[js.primary]), int(raw[shadow]))
        calib = factory_calibration(self.prefix, homing)
        self._call("writing calibration", self.bus.write_calibration, calib)
        self._check_shadows(self._read_raw())
        return calib

    def _set_homing(self, name: str, target: int, raw: int) -> int:
        """Write the Homing_Offset that makes ``name`` read ``target`` where it reads ``raw`` with offset 0.

        The e-Manual gives ``Present_Position = actual + Homing_Offset``; Interbotix's driver computes a
        normal-mode shadow's offset with the opposite sign. The offset is therefore verified by reading back,
        and the other sign is tried before giving up.
        """
        for offset in (target - raw, raw - target):
            self._call(f"writing {name}", self.bus.write, "Homing_Offset", name, offset, normalize=False, num_retry=2)
            got = int(self._read_raw()[name])
            if abs(got - target) <= 3:  # a few ticks of sag while torque is off
                return offset
        self._call(f"writing {name}", self.bus.write, "Homing_Offset", name, 0, normalize=False, num_retry=2)
        raise ArmBusError(f"{self}: {name} cannot be calibrated: it reads {got}, expected {target} (did it move?)")

    def apply_calibration(self, calibration: dict[str, MotorCalibration]) -> None:
        """Write a stored calibration (EEPROM config first, so drive modes match the file)."""
        self.bus.calibration = {k: calibration[k] for k in make_motors(self.prefix)}
        self._write_eeprom_config(torque_off=True)
        self._call("writing calibration", self.bus.write_calibration, self.bus.calibration)

    def configure(self) -> None:
        """EEPROM config (torque off only if it changes), check shadows, goals = present pose, torque on (no jump)."""
        if not self.bus.calibration:
            raise ArmBusError(f"{self} has no calibration: run lerobot-calibrate --robot.type=emma first")
        self._write_eeprom_config()
        raw = self._read_raw()
        self._check_shadows(raw)
        goals = {}
        for name, value in raw.items():
            cal = self.bus.calibration[name]
            goals[name] = int(min(max(value, cal.range_min), cal.range_max))
            if goals[name] != value:
                logger.warning(
                    "%s: %s is outside its limits (%d not in [%d, %d])", self, name, value, cal.range_min, cal.range_max
                )
        self._call("writing goals", self.bus.sync_write, "Goal_Position", goals, normalize=False)
        self._call("enabling torque", self.bus.enable_torque, num_retry=2)

    # -- state --
    def _read_raw(self) -> dict[str, int]:
        return self._call(
            "reading Present_Position", self.bus.sync_read, "Present_Position", normalize=False, num_retry=1
        )

    def _check_shadows(self, raw: dict[str, float]) -> None:
        for js in self.joints:
            for shadow in js.shadows:
                diff = abs(ticks_to_radians(raw[js.primary]) - ticks_to_radians(raw[shadow]))
                if diff > self.shadow_tolerance:
                    raise ShadowMismatchError(
                        f"{self}: shadow servo {shadow} (ID {self.bus.motors[shadow].id}) reads {raw[shadow]} ticks "
                        f"but its primary {js.primary} (ID {self.bus.motors[js.primary].id}) reads {raw[js.primary]} "
                        f"({diff:.3f} rad > shadow_tolerance {self.shadow_tolerance}): check the shadow's power and "
                        f"horn, then run lerobot-calibrate --robot.type=emma"
                    )

    def _from_normalized(self, values: dict[str, float]) -> np.ndarray:
        q = np.empty(len(self.joints))
        for i, js in enumerate(self.joints):
            value = float(values[js.primary])
            if js.spec.name == "gripper":
                q[i] = value / 100.0
            else:
                cal = self.bus.calibration[js.primary]
                mid = (cal.range_min + cal.range_max) / 2
                q[i] = ticks_to_radians(value * LEROBOT_MAX_RES / 360 + mid)
        return q

    def read(self) -> np.ndarray:
        """Present joint vector: 6 angles (rad) + gripper opening [0, 1]; shadows checked against primaries."""
        values = self._call("reading Present_Position", self.bus.sync_read, "Present_Position", num_retry=1)
        for js in self.joints:
            for shadow in js.shadows:
                if (
                    abs(values[shadow] - values[js.primary]) * math.pi / 180 * LEROBOT_MAX_RES / TICKS_PER_REV
                    > self.shadow_tolerance
                ):
                    self._check_shadows(self._read_raw())  # raises with the tick values
        return self._from_normalized(values)

    def _ticks(self, q: np.ndarray) -> list[int]:
        """Nearest goal tick of each joint inside the calibrated range (the firmware refuses goals outside it)."""
        ticks = []
        for js, value in zip(self.joints, q, strict=True):
            cal = self.bus.calibration[js.primary]
            if js.spec.name == "gripper":
                tick = round(cal.range_min + float(value) * (cal.range_max - cal.range_min))
                lo, hi = cal.range_min, cal.range_max
            else:
                tick = round(radians_to_ticks(float(value)))
                lo = max(cal.range_min, math.ceil(radians_to_ticks(js.spec.lower)))  # and inside the URDF limits
                hi = min(cal.range_max, math.floor(radians_to_ticks(js.spec.upper)))
            ticks.append(min(max(tick, lo), hi))
        return ticks

    def _to_normalized(self, q: np.ndarray) -> dict[str, float]:
        """LeRobot-normalised goals for primaries and shadows; the centre of each tick, as LeRobot truncates."""
        goals: dict[str, float] = {}
        for js, tick in zip(self.joints, self._ticks(q), strict=True):
            cal = self.bus.calibration[js.primary]
            if js.spec.name == "gripper":
                norm = (tick - cal.range_min + 0.5) / (cal.range_max - cal.range_min) * 100.0
            else:
                norm = (tick - (cal.range_min + cal.range_max) / 2 + 0.5) * 360 / LEROBOT_MAX_RES
            for name in (js.primary, *js.shadows):
                goals[name] = norm
        return goals

    def quantize(self, q: np.ndarray) -> np.ndarray:
        """The joint vector the servos actually receive for ``q`` (nearest tick inside the calibrated range)."""
        out = np.empty(len(self.joints))
        for i, (js, tick) in enumerate(zip(self.joints, self._ticks(q), strict=True)):
            cal = self.bus.calibration[js.primary]
            if js.spec.name == "gripper":
                out[i] = (tick - cal.range_min) / (cal.range_max - cal.range_min)
            else:
                out[i] = ticks_to_radians(tick)
        return out

    def clamp(self, target: np.ndarray, present: np.ndarray | None) -> np.ndarray:
        """Clip to joint limits, then cap the step from ``present`` by ``max_relative_target`` (LeRobot's rule)."""
        target = np.clip(np.asarray(target, dtype=np.float64), self._lower, self._upper)
        if self.max_relative_target is None or present is None:
            return target
        cap = self.max_relative_target
        if isinstance(cap, dict):
            cap = {name: float(cap[name]) for name in self.names}
        safe = ensure_safe_goal_position(
            {name: (float(g), float(p)) for name, g, p in zip(self.names, target, present, strict=True)}, cap
        )
        return np.clip(np.array([safe[name] for name in self.names]), self._lower, self._upper)

    def write(self, target: np.ndarray, present: np.ndarray | None = None) -> np.ndarray:
        """Clamp ``target`` (7-D) and send it to every servo in one SYNC WRITE; returns what was sent.

        ``present`` (default: read now) is the reference for ``max_relative_target``. Raises ValueError on a
        wrong shape or NaN (nothing is written: the arm holds its last goal).
        """
        target = np.asarray(target, dtype=np.float64)
        if target.shape != (len(self.joints),) or not np.isfinite(target).all():
            raise ValueError(f"{self}: target must be {len(self.joints)} finite values, got {target!r}")
        if present is None and self.max_relative_target is not None:
            present = self.read()
        sent = self.quantize(self.clamp(target, present))
        self._call("writing Goal_Position", self.bus.sync_write, "Goal_Position", self._to_normalized(sent))
        return sent

    def step_towards(self, target: np.ndarray, max_step: float, tolerance: float) -> bool:
        """Read, and unless within ``tolerance`` of ``target``, send a goal at most ``max_step`` closer."""
        target = np.clip(np.asarray(target, dtype=np.float64), self._lower, self._upper)
        present = self.read()
        if np.max(np.abs(present - target)) <= tolerance:
            return True
        goal = np.clip(present + np.clip(target - present, -max_step, max_step), self._lower, self._upper)
        self._call(
            "writing Goal_Position", self.bus.sync_write, "Goal_Position", self._to_normalized(self.quantize(goal))
        )
        return False

    def move_to(
        self,
        target: np.ndarray,
        max_step: float = 0.05,
        period: float = 0.02,
        tolerance: float = 0.05,
        timeout: float = 10.0,
    ) -> bool:
        """Drive to ``target`` in steps of at most ``max_step`` per ``period``; True once within ``tolerance``."""
        deadline = time.monotonic() + timeout
        while not self.step_towards(target, max_step, tolerance):
            if time.monotonic() > deadline:
                return False
            time.sleep(period)
        return True

    def disconnect(self, disable_torque: bool = True) -> None:
        """Close the port, disabling torque first if asked (LeRobot retries the torque writes)."""
        if self.bus.is_connected:
            self._call("disconnecting", self.bus.disconnect, disable_torque)
