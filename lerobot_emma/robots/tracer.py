"""AgileX TRACER differential-drive base driver over classical CAN (python-can).

Protocol (AgileX CAN protocol "V2", 500 kbit/s, standard 11-bit IDs, big-endian fields), as implemented by
AgileX's own Python SDK ``pyagxrobots`` 0.8.4 (PyPI, MIT), which Mobile ALOHA uses for its TRACER:

- IDs: ``pyagxrobots/UGVConfigMsg.py`` class ``CanIDV2``.
- Command encoding: ``pyagxrobots/agxrobots.py`` class ``UGV`` (``EnableCANCtrl``, ``SetMotionCommand``,
  ``SetLightCommand``).
- Feedback decoding: ``pyagxrobots/agxrobots.py`` class ``CanMsgsGet``, method ``CanMsgsProcessV2``.

==========  =====================  ==========================================================================
ID          name                   payload
==========  =====================  ==========================================================================
``0x421``   CTRL_MODE_CONFIG_ID    1 byte ``0x01`` = enable CAN command mode (remote's SWB switch must be up)
``0x111``   MOTION_COMMAND_ID      int16 linear [mm/s] | int16 angular [0.001 rad/s] | int16 lateral | int16
                                   steering (lateral/steering are 0 on a differential-drive TRACER)
``0x121``   LIGHT_COMMAND_ID       ``0x01`` (enable light ctrl), front mode, front custom, rear mode, rear
                                   custom, 0, 0, 0
``0x211``   SYSTEM_STATE_ID        u8 vehicle state | u8 control mode | u16 battery [0.1 V] | u8 (unused) |
                                   u8 error code | u8 (unused) | u8 count
``0x221``   MOTION_STATE_ID        int16 linear [mm/s] | int16 angular [0.001 rad/s] | int16 lateral | int16
                                   steering (each /1000)
``0x311``   ODOMETRY_ID            int32 left wheel [mm] | int32 right wheel [mm]
==========  =====================  ==========================================================================

Differences from pyagxrobots, on purpose: the command is *rounded* to the nearest unit (pyagxrobots truncates
with ``int()`` after a float multiply, so e.g. 1.001 m/s becomes 1000 mm/s there, 1001 here); values outside
int16 raise instead of wrapping. pyagxrobots keeps all decoded state in a module-level global dict, so it is
used only as an independent reference in the tests, never as the driver.

python-can (extra ``hardware``) is imported when a frame is built or a :class:`TracerBase` is created, not
with this module: the plugin imports :class:`TracerConfig` to register ``--robot.type=emma`` on any install.

Safety behaviour of :class:`TracerBase`:

- ``send_velocity`` clamps to ``|v| <= v_max`` and ``|omega| <= omega_max`` (hardware caps 1.6 m/s and
  1.5 rad/s, :mod:`lerobot_emma.embodiment.base`; the config may only lower them). NaN/inf raises
  ``ValueError`` *and* commands a stop (zero velocity): a policy emitting garbage should not keep the base
  moving on a stale command.
- A control thread re-sends the current command at ``control_rate`` and, when no ``send_velocity`` arrived
  within ``watchdog_timeout`` (default 0.2 s), switches the command to zero (the watchdog).
- Missing feedback for longer than ``feedback_timeout``, or a ``can.CanError`` while sending/receiving,
  latches a fault: the base is commanded to zero from then on and ``send_velocity``/``read_feedback`` raise
  (:class:`TracerFeedbackError` / :class:`TracerBusError`) until ``disconnect()`` + ``connect()``.
- ``disconnect()`` (also run by the context manager and at interpreter exit) sends zero and closes the bus.

The base pose ``(x, y, theta)`` is integrated from the *measured* velocities of the motion-state frame
(0x221), not from wheel odometry, because the latter needs the track width, which the protocol does not
report; the raw wheel odometry (0x311) is exposed alongside. Each motion-state sample is integrated over the
interval to the previous one (trapezoidal in v and omega, exact arc), with the CAN receive timestamp; gaps
longer than ``feedback_timeout`` are not integrated.
"""

from __future__ import annotations

import atexit
import logging
import math
import struct
import threading
import time
from dataclasses import dataclass, field
from types import ModuleType, TracebackType
from typing import TYPE_CHECKING

from lerobot_emma.embodiment.base import MAX_ANGULAR_VELOCITY, MAX_LINEAR_VELOCITY
from lerobot_emma.extras import import_extra

if TYPE_CHECKING:
    import can

logger = logging.getLogger(__name__)

# --- protocol constants (pyagxrobots UGVConfigMsg.CanIDV2) -------------------------------------------------
CTRL_MODE_CONFIG_ID = 0x421
MOTION_COMMAND_ID = 0x111
LIGHT_COMMAND_ID = 0x121
SYSTEM_STATE_ID = 0x211
MOTION_STATE_ID = 0x221
ODOMETRY_ID = 0x311
FEEDBACK_IDS = frozenset({SYSTEM_STATE_ID, MOTION_STATE_ID, ODOMETRY_ID})

CAN_COMMAND_MODE = 0x01
LINEAR_SCALE = 1000.0  # units per m/s (mm/s)
ANGULAR_SCALE = 1000.0  # units per rad/s (0.001 rad/s)
BATTERY_SCALE = 0.1  # V per unit
ODOMETRY_SCALE = 0.001  # m per unit (mm)

_INT16_MIN, _INT16_MAX = -(2**15), 2**15 - 1


def import_can() -> ModuleType:
    """python-can, imported on first use: the plugin (which imports :class:`TracerConfig`) loads without it."""
    return import_extra("can", "python-can", "hardware", "The AgileX TRACER base (CAN bus)")


# --- errors -------------------------------------------------------------------------------------------------
class TracerError(RuntimeError):
    """Base class for TRACER driver errors."""


class TracerConnectionError(TracerError, ConnectionError):
    """The bus could not be opened or the base did not answer."""


class TracerBusError(TracerError):
    """A CAN bus error occurred while sending or receiving."""


class TracerFeedbackError(TracerError, TimeoutError):
    """Feedback frames stopped arriving for longer than the configured timeout."""


# --- config -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TracerConfig:
    """TRACER connection and safety settings.

    ``v_max``/``omega_max`` may lower, never raise, the hardware caps. ``control_rate`` [Hz] is how often the
    control thread re-sends the current command and checks the watchdog and feedback timeouts.
    """

    channel: str = "can0"
    interface: str = "socketcan"
    bitrate: int = 500_000
    v_max: float = MAX_LINEAR_VELOCITY
    omega_max: float = MAX_ANGULAR_VELOCITY
    watchdog_timeout: float = 0.2
    feedback_timeout: float = 0.5
    connect_timeout: float = 1.0
    control_rate: float = 50.0
    send_timeout: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 < self.v_max <= MAX_LINEAR_VELOCITY:
            raise ValueError(f"v_max must be in (0, {MAX_LINEAR_VELOCITY}] m/s, got {self.v_max}")
        if not 0.0 < self.omega_max <= MAX_ANGULAR_VELOCITY:
            raise ValueError(f"omega_max must be in (0, {MAX_ANGULAR_VELOCITY}] rad/s, got {self.omega_max}")
        for name in ("watchdog_timeout", "feedback_timeout", "connect_timeout", "control_rate", "send_timeout"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value}")
        if 1.0 / self.control_rate > self.watchdog_timeout:
            raise ValueError("control period (1/control_rate) must not exceed watchdog_timeout")


# --- decoded frames -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SystemState:
    """0x211: vehicle state, control mode, battery voltage [V], error code, rolling count."""

    vehicle_state: int
    control_mode: int
    battery_voltage: float
    error_code: int
    count: int


@dataclass(frozen=True)
class MotionState:
    """0x221: measured linear [m/s], angular [rad/s], lateral [m/s] velocity and steering angle [rad]."""

    linear_velocity: float
    angular_velocity: float
    lateral_velocity: float = 0.0
    steering_angle: float = 0.0


@dataclass(frozen=True)
class Odometry:
    """0x311: cumulative left/right wheel travel in mm (as sent) and m."""

    left_mm: int
    right_mm: int

    @property
    def left_m(self) -> float:
        return self.left_mm * ODOMETRY_SCALE

    @property
    def right_m(self) -> float:
        return self.right_mm * ODOMETRY_SCALE


@dataclass(frozen=True)
class TracerFeedback:
    """Snapshot of the latest decoded feedback, the integrated pose and the command in force."""

    system: SystemState | None
    motion: MotionState | None
    odometry: Odometry | None
    pose: tuple[float, float, float]  # x [m], y [m], theta [rad] in the frame where connect()/reset_pose() ran
    feedback_age: float  # s since the last feedback frame
    command: tuple[float, float]  # (v, omega) being sent now, after clamping / watchdog
    watchdog_tripped: bool


# --- pure encode / decode -----------------------------------------------------------------------------------
def _to_int16(value: float, scale: float, name: str) -> int:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    raw = round(value * scale)
    if not _INT16_MIN <= raw <= _INT16_MAX:
        raise ValueError(f"{name}={value} does not fit the int16 CAN field (scale {scale})")
    return raw


def _check(msg: can.Message, arbitration_id: int, dlc: int) -> None:
    if msg.arbitration_id != arbitration_id:
        raise ValueError(f"expected CAN id 0x{arbitration_id:03X}, got 0x{msg.arbitration_id:03X}")
    if len(msg.data) < dlc:
        raise ValueError(f"frame 0x{arbitration_id:03X} needs {dlc} data bytes, got {len(msg.data)}")


def encode_enable_can_mode() -> can.Message:
    """0x421 [0x01]: switch the base to CAN command mode."""
    return import_can().Message(arbitration_id=CTRL_MODE_CONFIG_ID, data=[CAN_COMMAND_MODE], is_extended_id=False)


def encode_motion_command(v: float, omega: float) -> can.Message:
    """0x111 motion command from linear v [m/s] and angular omega [rad/s] (rounded, not clamped)."""
    lin = _to_int16(v, LINEAR_SCALE, "v")
    ang = _to_int16(omega, ANGULAR_SCALE, "omega")
    return import_can().Message(
        arbitration_id=MOTION_COMMAND_ID, data=struct.pack(">hhhh", lin, ang, 0, 0), is_extended_id=False
    )


def encode_light_command(
    front_mode: int, front_custom: int = 0, rear_mode: int = 0, rear_custom: int = 0
) -> can.Message:
    """0x121 light command with light control enabled."""
    data = [0x01, front_mode, front_custom, rear_mode, rear_custom, 0, 0, 0]
    return import_can().Message(arbitration_id=LIGHT_COMMAND_ID, data=data, is_extended_id=False)


def decode_motion_command(msg: can.Message) -> tuple[float, float]:
    """Inverse of :func:`encode_motion_command`: (v [m/s], omega [rad/s])."""
    _check(msg, MOTION_COMMAND_ID, 4)
    lin, ang = struct.unpack_from(">hh", bytes(msg.data))
    return lin / LINEAR_SCALE, ang / ANGULAR_SCALE


def decode_system_state(msg: can.Message) -> SystemState:
    """Decode a 0x211 system-state frame."""
    _check(msg, SYSTEM_STATE_ID, 8)
    d = bytes(msg.data)
    (battery,) = struct.unpack_from(">H", d, 2)
    return SystemState(d[0], d[1], battery * BATTERY_SCALE, d[5], d[7])


def decode_motion_state(msg: can.Message) -> MotionState:
    """Decode a 0x221 motion-state frame (measured velocities)."""
    _check(msg, MOTION_STATE_ID, 8)
    lin, ang, lat, steer = struct.unpack_from(">hhhh", bytes(msg.data))
    return MotionState(lin / LINEAR_SCALE, ang / ANGULAR_SCALE, lat / LINEAR_SCALE, steer / ANGULAR_SCALE)


def decode_odometry(msg: can.Message) -> Odometry:
    """Decode a 0x311 wheel-odometry frame."""
    _check(msg, ODOMETRY_ID, 8)
    left, right = struct.unpack_from(">ii", bytes(msg.data))
    return Odometry(left, right)


def integrate_pose(pose: tuple[float, float, float], v: float, omega: float, dt: float) -> tuple[float, float, float]:
    """Advance a planar pose by constant (v, omega) over dt along the exact arc."""
    x, y, th = pose
    if abs(omega) < 1e-9:
        return x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th
    th2 = th + omega * dt
    r = v / omega
    return x + r * (math.sin(th2) - math.sin(th)), y - r * (math.cos(th2) - math.cos(th)), th2


# --- driver -------------------------------------------------------------------------------------------------
@dataclass
class _State:
    system: SystemState | None = None
    motion: MotionState | None = None
    odometry: Odometry | None = None
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    last_motion_stamp: float | None = None
    last_feedback_mono: float | None = None
    feedback_event: threading.Event = field(default_factory=threading.Event)


class TracerBase:
    """AgileX TRACER base: velocity commands with clamping and watchdog, feedback decoding, pose integration."""

    def __init__(self, config: TracerConfig | None = None) -> None:
        self.config = config or TracerConfig()
        self._can = import_can()
        self._bus: can.BusABC | None = None
        self._tx_lock = threading.RLock()  # serialises "choose command + send" between caller and control thread
        self._state_lock = threading.Lock()
        self._state = _State()
        self._command: tuple[float, float] = (0.0, 0.0)
        self._last_command_mono = 0.0
        self._watchdog_tripped = False
        self._fault: TracerError | None = None
        self._stop_event = threading.Event()
        self._rx_thread: threading.Thread | None = None
        self._ctrl_thread: threading.Thread | None = None

    # -- lifecycle --
    @property
    def is_connected(self) -> bool:
        return self._bus is not None

    @property
    def _where(self) -> str:
        return f"{self.config.interface} channel {self.config.channel!r}"

    def connect(self) -> None:
        """Open the bus, enable CAN command mode and wait for feedback; raise TracerConnectionError if none."""
        if self._bus is not None:
            raise TracerError(f"TRACER on {self._where} is already connected")
        cfg, can = self.config, self._can
        try:
            self._bus = can.Bus(interface=cfg.interface, channel=cfg.channel, bitrate=cfg.bitrate)
        except (can.CanError, OSError, ValueError) as e:
            raise TracerConnectionError(
                f"cannot open CAN bus for the TRACER on {self._where}: {e}. "
                f"Is it up? (sudo ip link set {cfg.channel} up type can bitrate {cfg.bitrate})"
            ) from e
        self._state = _State()
        self._fault = None
        self._command, self._watchdog_tripped = (0.0, 0.0), False
        self._stop_event.clear()
        self._rx_thread = threading.Thread(target=self._rx_loop, name="tracer-rx", daemon=True)
        self._rx_thread.start()
        try:
            self._send(encode_enable_can_mode())
        except TracerBusError as e:
            self._close()
            raise TracerConnectionError(f"cannot send on {self._where}: {e}") from e
        if not self._state.feedback_event.wait(cfg.connect_timeout):
            self._close()
            raise TracerConnectionError(
                f"no feedback from the AgileX TRACER on {self._where} within {cfg.connect_timeout} s "
                f"(bus silent: base powered? CAN wiring/termination? bitrate {cfg.bitrate}?)"
            )
        self._last_command_mono = time.monotonic()
        self._ctrl_thread = threading.Thread(target=self._control_loop, name="tracer-ctrl", daemon=True)
        self._ctrl_thread.start()
        atexit.register(self.disconnect)
        logger.info("TRACER connected on %s", self._where)

    def disconnect(self) -> None:
        """Stop the base (send zero), stop the threads and close the bus. Idempotent."""
        if self._bus is None:
            return
        atexit.unregister(self.disconnect)
        error: Exception | None = None
        with self._tx_lock:
            self._command = (0.0, 0.0)
            self._stop_event.set()
            for _ in range(3):  # a few zero frames: a single lost frame must not leave the base moving
                try:
                    self._send(encode_motion_command(0.0, 0.0))
                except TracerBusError as e:
                    error = e
        self._close()
        if error is not None:
            raise TracerBusError(f"could not send the stop command on {self._where}: {error}") from error

    def _close(self) -> None:
        self._stop_event.set()
        for t in (self._ctrl_thread, self._rx_thread):
            if t is not None and t is not threading.current_thread():
                t.join(timeout=1.0)
        self._ctrl_thread = self._rx_thread = None
        if self._bus is not None:
            try:
                self._bus.shutdown()
            finally:
                self._bus = None

    def __enter__(self) -> TracerBase:
        self.connect()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.disconnect()

    # -- commands --
    def send_velocity(self, v: float, omega: float) -> tuple[float, float]:
        """Command (v [m/s], omega [rad/s]); returns the clamped command actually sent.

        NaN/inf raises ValueError after commanding a stop. Raises the latched fault if one occurred.
        """
        self._require_connected()
        self._raise_if_faulted()
        if not (math.isfinite(v) and math.isfinite(omega)):
            self.stop()
            raise ValueError(f"non-finite base command v={v}, omega={omega}: base stopped")
        cfg = self.config
        cmd = (min(max(float(v), -cfg.v_max), cfg.v_max), min(max(float(omega), -cfg.omega_max), cfg.omega_max))
        if cmd != (v, omega):
            logger.debug("TRACER command (%s, %s) clamped to %s", v, omega, cmd)
        with self._tx_lock:
            self._command = cmd
            self._last_command_mono = time.monotonic()
            self._watchdog_tripped = False
            self._send_or_fault(encode_motion_command(*cmd))
        return cmd

    def stop(self) -> None:
        """Command zero velocity now (it stays zero until the next send_velocity)."""
        self._require_connected()
        with self._tx_lock:
            self._command = (0.0, 0.0)
            self._last_command_mono = time.monotonic()
            self._send_or_fault(encode_motion_command(0.0, 0.0))

    def set_light(self, front_mode: int, front_custom: int = 0) -> None:
        """Send a light command (0x121)."""
        self._require_connected()
        self._send_or_fault(encode_light_command(front_mode, front_custom))

    # -- feedback --
    def read_feedback(self) -> TracerFeedback:
        """Latest feedback snapshot; raises the latched fault or TracerFeedbackError if feedback is stale."""
        self._require_connected()
        self._check_feedback_fresh()
        self._raise_if_faulted()
        with self._state_lock:
            s = self._state
            age = time.monotonic() - (s.last_feedback_mono or 0.0)
            return TracerFeedback(s.system, s.motion, s.odometry, s.pose, age, self._command, self._watchdog_tripped)

    def reset_pose(self, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Reset the integrated base pose."""
        x, y, th = pose
        with self._state_lock:
            self._state.pose = (float(x), float(y), float(th))

    @property
    def fault(self) -> TracerError | None:
        """The latched fault, if any."""
        return self._fault

    # -- internals --
    def _require_connected(self) -> None:
        if self._bus is None:
            raise TracerError(f"TRACER on {self._where} is not connected")

    def _raise_if_faulted(self) -> None:
        if self._fault is not None:
            raise self._fault

    def _check_feedback_fresh(self) -> None:
        last = self._state.last_feedback_mono
        if self._fault is None and last is not None:
            age = time.monotonic() - last
            if age > self.config.feedback_timeout:
                self._latch(
                    TracerFeedbackError(
                        f"no feedback from the TRACER on {self._where} for {age:.3f} s "
                        f"(> feedback_timeout {self.config.feedback_timeout} s): base stopped"
                    )
                )

    def _latch(self, fault: TracerError) -> None:
        """Record a fault (first one wins) and command zero; the control thread keeps sending zero."""
        with self._tx_lock:
            if self._fault is None:
                self._fault = fault
                logger.error("%s", fault)
            self._command = (0.0, 0.0)
            try:
                self._send(encode_motion_command(0.0, 0.0))
            except TracerBusError:
                pass  # already faulted; the control thread keeps trying

    def _send(self, msg: can.Message) -> None:
        bus = self._bus
        if bus is None:
            raise TracerBusError(f"bus on {self._where} is closed")
        try:
            bus.send(msg, timeout=self.config.send_timeout)
        except self._can.CanError as e:
            raise TracerBusError(f"CAN send of 0x{msg.arbitration_id:03X} failed on {self._where}: {e}") from e

    def _send_or_fault(self, msg: can.Message) -> None:
        try:
            self._send(msg)
        except TracerBusError as e:
            self._latch(e)  # attempts a stop
            raise

    def _control_loop(self) -> None:
        period = 1.0 / self.config.control_rate
        next_t = time.monotonic()
        while not self._stop_event.is_set():
            next_t += period
            delay = next_t - time.monotonic()
            if delay < 0:
                next_t = time.monotonic()
            elif self._stop_event.wait(delay):
                break
            self._check_feedback_fresh()
            with self._tx_lock:
                if self._stop_event.is_set():
                    break
                if self._fault is not None:
                    self._command = (0.0, 0.0)
                elif time.monotonic() - self._last_command_mono > self.config.watchdog_timeout:
                    if not self._watchdog_tripped and self._command != (0.0, 0.0):
                        logger.warning("TRACER watchdog: no command for %.3f s, stopping", self.config.watchdog_timeout)
                    self._watchdog_tripped = True
                    self._command = (0.0, 0.0)
                try:
                    self._send(encode_motion_command(*self._command))
                except TracerBusError as e:
                    if self._fault is None:
                        self._fault = e
                        logger.error("%s", e)

    def _rx_loop(self) -> None:
        bus = self._bus
        assert bus is not None
        while not self._stop_event.is_set():
            try:
                msg = bus.recv(timeout=0.02)
            except (self._can.CanError, OSError) as e:
                if not self._stop_event.is_set():
                    self._latch(TracerBusError(f"CAN receive failed on {self._where}: {e}"))
                return
            if msg is None or msg.is_error_frame or msg.arbitration_id not in FEEDBACK_IDS:
                continue
            try:
                self._handle(msg)
            except ValueError as e:  # malformed frame: ignore, does not count as feedback
                logger.warning("ignoring malformed TRACER frame: %s", e)

    def _handle(self, msg: can.Message) -> None:
        now = time.monotonic()
        if msg.arbitration_id == SYSTEM_STATE_ID:
            system = decode_system_state(msg)
            with self._state_lock:
                self._state.system = system
        elif msg.arbitration_id == ODOMETRY_ID:
            odom = decode_odometry(msg)
            with self._state_lock:
                self._state.odometry = odom
        else:
            motion = decode_motion_state(msg)
            stamp = msg.timestamp if msg.timestamp > 0 else time.time()
            with self._state_lock:
                s = self._state
                if s.motion is not None and s.last_motion_stamp is not None:
                    dt = stamp - s.last_motion_stamp
                    if 0.0 < dt <= self.config.feedback_timeout:
                        v = 0.5 * (s.motion.linear_velocity + motion.linear_velocity)
                        w = 0.5 * (s.motion.angular_velocity + motion.angular_velocity)
                        s.pose = integrate_pose(s.pose, v, w, dt)
                s.motion, s.last_motion_stamp = motion, stamp
        with self._state_lock:
            self._state.last_feedback_mono = now
        self._state.feedback_event.set()
