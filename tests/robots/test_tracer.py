"""Tests for the AgileX TRACER CAN driver against python-can's virtual bus and a simulated TRACER.

The simulated TRACER (``sim_devices.TracerSim``) runs in a thread on the same virtual channel, packs its feedback frames
with ``struct`` from the protocol table (not with the driver's encoders), answers 0x421 / 0x111 and records
every motion command it receives with the send time that the virtual bus stamps (``time.time()``), so
assertions are made on frames seen on the bus.

pyagxrobots is the independent reference for the byte layout. Its package ``__init__`` imports
``pysdkugv``, which needs an old ``wrapt`` API (``transient_function_wrapper``); when that import fails we
load ``pyagxrobots.agxrobots`` / ``UGVConfigMsg`` without running the package ``__init__``.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import random
import struct
import sys
import time
import types
import uuid
from collections.abc import Iterator

import can
import pytest

from lerobot_emma.robots import tracer as tr
from lerobot_emma.robots.emma.sim_devices import TracerSim
from tests.robots.polling import wait_for

# Generous margin for thread scheduling on a loaded CI machine; the lower bounds below are exact.
MARGIN = 0.15


# --- pyagxrobots reference ----------------------------------------------------------------------------------
def _load_pyagxrobots() -> tuple[types.ModuleType, types.ModuleType] | None:
    try:
        agx = importlib.import_module("pyagxrobots.agxrobots")
        return agx, importlib.import_module("pyagxrobots.UGVConfigMsg")
    except ImportError:
        pass
    spec = importlib.util.find_spec("pyagxrobots")
    if spec is None or not spec.submodule_search_locations:
        return None
    saved = {k: v for k, v in sys.modules.items() if k == "pyagxrobots" or k.startswith("pyagxrobots.")}
    for k in saved:
        del sys.modules[k]
    stub = types.ModuleType("pyagxrobots")
    stub.__path__ = list(spec.submodule_search_locations)
    sys.modules["pyagxrobots"] = stub
    try:
        return importlib.import_module("pyagxrobots.agxrobots"), importlib.import_module("pyagxrobots.UGVConfigMsg")
    except ImportError:
        return None
    finally:  # leave sys.modules as we found it; the loaded modules stay referenced here
        for k in [k for k in sys.modules if k == "pyagxrobots" or k.startswith("pyagxrobots.")]:
            del sys.modules[k]
        sys.modules.update(saved)


_AGX = _load_pyagxrobots()
needs_agx = pytest.mark.skipif(_AGX is None, reason="pyagxrobots not importable (pip install pyagxrobots)")


def agx_encode(method: str, *args: float) -> can.Message:
    """Run pyagxrobots's UGV encoder for protocol V2 without opening a bus (SendMsg captured)."""
    assert _AGX is not None
    ugv = _AGX[0].UGV.__new__(_AGX[0].UGV)
    ugv.base_version = 2
    sent: list[can.Message] = []
    ugv.SendMsg = sent.append
    getattr(ugv, method)(*args)
    assert len(sent) == 1
    return sent[0]


def agx_decode(msg: can.Message) -> types.ModuleType:
    """Feed one frame to pyagxrobots's V2 decoder; returns its (module-global) state module."""
    assert _AGX is not None
    agx, cfg = _AGX
    cfg._init()
    agx.CanMsgsGet().CanMsgsProcessV2(msg)
    return cfg


# --- simulated TRACER (lerobot_emma.robots.emma.sim_devices.TracerSim) --------------------------------------
SimTracer = TracerSim


def _channel() -> str:
    return f"tracer-test-{uuid.uuid4().hex}"


@pytest.fixture
def rig() -> Iterator[tuple[SimTracer, tr.TracerBase]]:
    channel = _channel()
    sim = SimTracer(channel)
    base = tr.TracerBase(tr.TracerConfig(channel=channel, interface="virtual", feedback_timeout=0.3))
    base.connect()
    try:
        yield sim, base
    finally:
        base.disconnect()
        sim.close()


# --- pure encode / decode -----------------------------------------------------------------------------------
def test_encode_motion_command_scaling_and_rounding() -> None:
    msg = tr.encode_motion_command(0.5, 0.0)
    assert msg.arbitration_id == 0x111 and not msg.is_extended_id
    assert bytes(msg.data) == bytes.fromhex("01f4000000000000")  # 500 mm/s
    assert bytes(tr.encode_motion_command(-0.5, -1.0).data) == bytes.fromhex("fe0cfc1800000000")  # -500, -1000
    assert bytes(tr.encode_motion_command(0.0, 1.5).data)[2:4] == (1500).to_bytes(2, "big")
    # rounding to the nearest mm/s and mrad/s
    assert tr.decode_motion_command(tr.encode_motion_command(0.0004, -0.0004)) == (0.0, 0.0)
    assert tr.decode_motion_command(tr.encode_motion_command(0.0006, -0.0006)) == (0.001, -0.001)
    assert tr.decode_motion_command(tr.encode_motion_command(1.001, 0.0)) == (1.001, 0.0)
    for k in range(-1600, 1601, 7):
        assert tr.decode_motion_command(tr.encode_motion_command(k / 1000, -k / 1000)) == (k / 1000, -k / 1000)
    for bad in (math.nan, math.inf, -math.inf, 40.0):
        with pytest.raises(ValueError):
            tr.encode_motion_command(bad, 0.0)
    assert bytes(tr.encode_enable_can_mode().data) == b"\x01" and tr.encode_enable_can_mode().arbitration_id == 0x421


def test_decode_feedback_frames() -> None:
    def m(arb: int, data: bytes) -> can.Message:
        return can.Message(arbitration_id=arb, data=data, is_extended_id=False)

    ms = tr.decode_motion_state(m(0x221, struct.pack(">hhhh", 500, -1234, 0, 0)))
    assert (ms.linear_velocity, ms.angular_velocity) == (0.5, -1.234)
    ss = tr.decode_system_state(m(0x211, bytes([0, 1, 0x00, 0xF5, 0, 7, 0, 42])))
    assert ss == tr.SystemState(
        vehicle_state=0, control_mode=1, battery_voltage=pytest.approx(24.5), error_code=7, count=42
    )
    od = tr.decode_odometry(m(0x311, struct.pack(">ii", -1500, 2_000_000)))
    assert (od.left_mm, od.right_mm, od.left_m) == (-1500, 2_000_000, -1.5)
    with pytest.raises(ValueError, match="0x221"):
        tr.decode_motion_state(m(0x311, bytes(8)))
    with pytest.raises(ValueError, match="data bytes"):
        tr.decode_odometry(m(0x311, bytes(4)))


def test_integrate_pose_arc() -> None:
    x, y, th = tr.integrate_pose((0.0, 0.0, 0.0), 1.0, math.pi / 2, 1.0)  # quarter circle of radius 2/pi
    r = 2 / math.pi
    assert (x, y, th) == pytest.approx((r, r, math.pi / 2))


# --- agreement with pyagxrobots -----------------------------------------------------------------------------
@needs_agx
def test_command_bytes_match_pyagxrobots() -> None:
    ref = agx_encode("EnableCANCtrl")
    ours = tr.encode_enable_can_mode()
    assert (ref.arbitration_id, bytes(ref.data), ref.is_extended_id) == (0x421, bytes(ours.data), False)
    rng = random.Random(0)
    grid = [rng.randint(-1500, 1500) / 1000 for _ in range(600)]
    pairs = [(0.0, 0.0), (0.5, 0.0), (-0.5, 1.5), (1.6, -1.5), (-1.6, 0.25)]
    pairs += list(zip(grid[::2], grid[1::2], strict=True))
    compared = 0
    for v, w in pairs:
        if int(v * 1000) != round(v * 1000) or int(w * 1000) != round(w * 1000):
            continue  # pyagxrobots truncates after a float multiply; covered by the divergence test below
        ref = agx_encode("SetMotionCommand", v, w, 0.0, 0.0)
        ours = tr.encode_motion_command(v, w)
        assert ref.arbitration_id == ours.arbitration_id == 0x111
        assert bytes(ref.data) == bytes(ours.data), (v, w)
        compared += 1
    assert compared >= 150  # of 305 pairs; the rest hit pyagxrobots's truncation
    light = agx_encode("SetLightCommand", 2, 77, 0, 0)
    assert (light.arbitration_id, bytes(light.data)) == (0x121, bytes(tr.encode_light_command(2, 77).data))


@needs_agx
def test_documented_rounding_divergence_from_pyagxrobots() -> None:
    ref = agx_encode("SetMotionCommand", 1.001, 0.0, 0.0, 0.0)
    assert struct.unpack(">h", bytes(ref.data[:2]))[0] == 1000  # int(1.001 * 1000) == 1000
    assert struct.unpack(">h", bytes(tr.encode_motion_command(1.001, 0.0).data[:2]))[0] == 1001


@needs_agx
def test_feedback_decoding_matches_pyagxrobots() -> None:
    rng = random.Random(1)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(8))
        ms = tr.decode_motion_state(can.Message(arbitration_id=0x221, data=data))
        ref = agx_decode(can.Message(arbitration_id=0x221, data=data))
        assert (ms.linear_velocity, ms.angular_velocity) == (ref.GetLinearVelocity(), ref.GetAngularVelocity())
        assert (ms.lateral_velocity, ms.steering_angle) == (ref.GetLateralVelocity(), ref.GetSteeringAngle())

        od = tr.decode_odometry(can.Message(arbitration_id=0x311, data=data))
        ref = agx_decode(can.Message(arbitration_id=0x311, data=data))
        assert (od.left_mm, od.right_mm) == (ref.GetLeftWheel(), ref.GetRightWheel())

        ss = tr.decode_system_state(can.Message(arbitration_id=0x211, data=data))
        ref = agx_decode(can.Message(arbitration_id=0x211, data=data))
        assert (ss.vehicle_state, ss.control_mode, ss.error_code) == (
            ref.GetVehicleState(),
            ref.GetControlMode(),
            ref.GetErrorCode(),
        )
        assert ss.battery_voltage == pytest.approx(ref.GetBatteryVoltage())


# --- driver against the simulated TRACER --------------------------------------------------------------------
def test_config_rejects_caps_above_hardware() -> None:
    with pytest.raises(ValueError, match="v_max"):
        tr.TracerConfig(v_max=2.0)
    with pytest.raises(ValueError, match="omega_max"):
        tr.TracerConfig(omega_max=1.6)
    with pytest.raises(ValueError, match="watchdog_timeout"):
        tr.TracerConfig(watchdog_timeout=0.0)


def test_silent_bus_raises_on_connect() -> None:
    channel = _channel()
    base = tr.TracerBase(tr.TracerConfig(channel=channel, interface="virtual", connect_timeout=0.3))
    t0 = time.time()
    with pytest.raises(tr.TracerConnectionError, match=channel) as info:
        base.connect()
    assert isinstance(info.value, ConnectionError)
    assert time.time() - t0 < 0.3 + 1.0
    assert not base.is_connected
    base.disconnect()  # no-op


def test_connect_enables_can_mode_and_reads_feedback(rig: tuple[SimTracer, tr.TracerBase]) -> None:
    sim, base = rig
    assert sim.enabled
    # the first frames may predate the sim processing 0x421; wait for one reporting CAN command mode
    assert wait_for(lambda: (fb := base.read_feedback()).system is not None and fb.system.control_mode == 1, 1.0)
    fb = base.read_feedback()
    assert fb.odometry is not None
    assert fb.system is not None and fb.system.control_mode == 1 and fb.system.battery_voltage == pytest.approx(24.5)
    assert fb.motion == tr.MotionState(0.0, 0.0) and fb.command == (0.0, 0.0)


def test_watchdog_sends_zero_after_commands_stop(rig: tuple[SimTracer, tr.TracerBase]) -> None:
    sim, base = rig
    timeout = base.config.watchdog_timeout
    t0 = time.time()
    base.send_velocity(0.4, 0.2)
    assert wait_for(lambda: any(c[1:] == (0.0, 0.0) for c in sim.commands_since(t0)), timeout + MARGIN + 0.5)
    cmds = sim.commands_since(t0)
    first_zero = next(c[0] for c in cmds if c[1:] == (0.0, 0.0))
    assert cmds[0][1:] == (0.4, 0.2)
    assert sum(c[1:] == (0.4, 0.2) for c in cmds) >= 3  # re-sent at the control rate until the watchdog trips
    # exact lower bound: the watchdog may only trip after `timeout`; upper: timeout + one period + margin
    assert timeout <= first_zero - t0 <= timeout + 1 / base.config.control_rate + MARGIN
    assert all(c[1:] == (0.0, 0.0) for c in cmds if c[0] >= first_zero)
    assert base.read_feedback().watchdog_tripped
    assert wait_for(lambda: sim.v == 0.0, MARGIN)


def test_clamping_on_the_bus(rig: tuple[SimTracer, tr.TracerBase]) -> None:
    sim, base = rig
    for cmd, expected in [((5.0, -9.0), (1.6, -1.5)), ((-2.0, 2.0), (-1.6, 1.5)), ((0.3, 0.1), (0.3, 0.1))]:
        t0 = time.time()
        assert base.send_velocity(*cmd) == expected
        assert wait_for(lambda t0=t0: sim.commands_since(t0), MARGIN)
        assert sim.commands_since(t0)[0][1:] == expected
        assert all(abs(v) <= 1.6 and abs(w) <= 1.5 for _, v, w in sim.commands_since(0.0))


def test_lower_configured_caps() -> None:
    channel = _channel()
    sim = SimTracer(channel)
    try:
        cfg = tr.TracerConfig(channel=channel, interface="virtual", v_max=0.5, omega_max=0.25)
        with tr.TracerBase(cfg) as base:
            t0 = time.time()
            assert base.send_velocity(1.0, -1.0) == (0.5, -0.25)
            assert wait_for(lambda: sim.commands_since(t0), MARGIN)
            assert sim.commands_since(t0)[0][1:] == (0.5, -0.25)
        assert not base.is_connected
        assert sim.last_command()[1:] == (0.0, 0.0)  # context exit stopped the base
    finally:
        sim.close()


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.2, math.inf), (-math.inf, math.nan)])
def test_non_finite_command_raises_and_stops(rig: tuple[SimTracer, tr.TracerBase], bad: tuple[float, float]) -> None:
    sim, base = rig
    base.send_velocity(0.5, 0.5)
    assert wait_for(lambda: sim.v == 0.5, MARGIN)
    t0 = time.time()
    with pytest.raises(ValueError, match="non-finite"):
        base.send_velocity(*bad)
    assert base.read_feedback().command == (0.0, 0.0)
    assert wait_for(lambda: sim.commands_since(t0), MARGIN)
    assert all(c[1:] == (0.0, 0.0) for c in sim.commands_since(t0))
    assert wait_for(lambda: sim.v == 0.0, MARGIN)
    assert base.send_velocity(0.1, 0.0) == (0.1, 0.0)  # a NaN is not a latched fault: valid commands resume


def test_feedback_loss_mid_run_stops_and_raises(rig: tuple[SimTracer, tr.TracerBase]) -> None:
    sim, base = rig
    base.send_velocity(0.3, 0.0)
    assert wait_for(lambda: sim.v == 0.3, MARGIN)
    sim.feedback_on = False
    t0 = time.time()
    assert wait_for(lambda: base.fault is not None, base.config.feedback_timeout + MARGIN + 0.5)
    assert time.time() - t0 >= base.config.feedback_timeout - 0.05
    assert isinstance(base.fault, tr.TracerFeedbackError) and base.config.channel in str(base.fault)
    t1 = time.time()
    assert wait_for(lambda: sim.commands_since(t1), MARGIN)
    assert all(c[1:] == (0.0, 0.0) for c in sim.commands_since(t1))  # latched stop, kept sent
    with pytest.raises(tr.TracerFeedbackError):
        base.send_velocity(0.3, 0.0)
    with pytest.raises(tr.TracerFeedbackError):
        base.read_feedback()


def test_can_error_on_send_stops_and_raises(
    rig: tuple[SimTracer, tr.TracerBase], monkeypatch: pytest.MonkeyPatch
) -> None:
    sim, base = rig
    base.send_velocity(0.3, 0.0)
    bus = base._bus
    assert bus is not None
    real_send = bus.send
    attempts: list[tuple[float, float]] = []

    def failing_send(msg: can.Message, timeout: float | None = None) -> None:
        if msg.arbitration_id == 0x111:
            attempts.append(tr.decode_motion_command(msg))
        raise can.CanOperationError("simulated bus-off")

    monkeypatch.setattr(bus, "send", failing_send)
    with pytest.raises(tr.TracerBusError, match="bus-off"):
        base.send_velocity(0.5, 0.0)
    assert (0.0, 0.0) in attempts  # a stop was attempted after the failure
    monkeypatch.setattr(bus, "send", real_send)  # bus recovers: the latched fault keeps the base at zero
    t0 = time.time()
    assert wait_for(lambda: sim.commands_since(t0), MARGIN)
    assert all(c[1:] == (0.0, 0.0) for c in sim.commands_since(t0))
    with pytest.raises(tr.TracerBusError):
        base.send_velocity(0.3, 0.0)


def test_disconnect_stops_and_is_idempotent(rig: tuple[SimTracer, tr.TracerBase]) -> None:
    sim, base = rig
    base.send_velocity(0.3, -0.2)
    assert wait_for(lambda: sim.v == 0.3, MARGIN)
    t0 = time.time()
    base.disconnect()
    assert not base.is_connected
    assert wait_for(lambda: sim.commands_since(t0), MARGIN)
    assert all(c[1:] == (0.0, 0.0) for c in sim.commands_since(t0))
    assert wait_for(lambda: sim.v == 0.0, MARGIN)
    n = len(sim.commands_since(0.0))
    base.disconnect()
    time.sleep(0.05)
    assert len(sim.commands_since(0.0)) == n  # nothing sent after the bus was closed
    with pytest.raises(tr.TracerError, match="not connected"):
        base.send_velocity(0.1, 0.0)


def test_pose_after_driving_straight(rig: tuple[SimTracer, tr.TracerBase]) -> None:
    """0.5 m/s for ~1 s gives ~0.5 m.

    Tolerances: against the simulator's own integrated distance 0.02 m (trapezoid vs. zero-order hold at
    100 Hz differs by <= v * period / 2 = 2.5 mm per velocity step, plus timestamp jitter); against
    0.5 m/s * measured drive time 0.06 m (command-to-actuation latency and scheduling jitter on a loaded
    machine of up to ~0.1 s).
    """
    sim, base = rig
    base.reset_pose()
    t0 = time.time()
    while time.time() - t0 < 1.0:
        base.send_velocity(0.5, 0.0)
        time.sleep(0.02)
    drive_time = time.time() - t0
    base.stop()
    assert wait_for(lambda: base.read_feedback().motion == tr.MotionState(0.0, 0.0), MARGIN)
    time.sleep(0.03)
    x, y, theta = base.read_feedback().pose
    assert x == pytest.approx(sim.distance, abs=0.02)
    assert x == pytest.approx(0.5 * drive_time, abs=0.06)
    assert x == pytest.approx(0.5, abs=0.1)
    assert (y, theta) == (0.0, 0.0)
