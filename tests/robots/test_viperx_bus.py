"""ViperX arm on LeRobot's DynamixelMotorsBus against a simulated servo chain behind a pseudo-terminal.

The chain (``sim_devices.DynamixelChainSim``) implements the servo side of Dynamixel Protocol 2.0 (packet
parsing, CRC, byte stuffing, status packets, an X-series control table per ID, EEPROM lock, position limits,
Secondary_ID) and the arm's mechanics (primary and mirrored shadow servos on one joint). Assertions are made
on independent facts: the simulated joint angles and registers, the Interbotix yaml, ALOHA's gripper angles
and dynamixel_sdk's own CRC table.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator

import dynamixel_sdk as dxl
import numpy as np
import pytest

from lerobot_emma.embodiment import viperx
from lerobot_emma.robots.emma import sim_devices as sd
from lerobot_emma.robots.emma.viperx_bus import (
    ArmBusError,
    ShadowMismatchError,
    ViperXArm,
    factory_calibration,
    gripper_tick_range,
)
from tests.robots.polling import wait_for

pytestmark = pytest.mark.usefixtures("slow_dynamixel_host")

TICK = 2 * math.pi / 4096
SHOULDER, SHOULDER_SHADOW, ELBOW, ELBOW_SHADOW = 2, 3, 4, 5


@pytest.fixture
def chain() -> Iterator[sd.DynamixelChainSim]:
    sim = sd.DynamixelChainSim(viperx_servos_default(), speed=20.0)
    sd.interbotix_eeprom(sim)
    yield sim
    sim.close()


def viperx_servos_default() -> list[sd.SimServo]:
    return sd.viperx_servos(shadow_offsets={"shoulder": 37, "elbow": -21})


def connected_arm(sim: sd.DynamixelChainSim, pose: str = "factory", **kwargs) -> ViperXArm:  # noqa: ANN003
    arm = ViperXArm(sim.port, "left_", **kwargs)
    arm.connect()
    arm.calibrate(pose, prompt=lambda _msg: "")
    arm.configure()
    return arm


# --- protocol -----------------------------------------------------------------------------------------------
def test_crc_and_stuffing_agree_with_dynamixel_sdk() -> None:
    ph = dxl.PacketHandler(2.0)
    rng = random.Random(0)
    for _ in range(300):
        data = [rng.randrange(256) for _ in range(rng.randrange(1, 40))]
        assert sd.crc16(bytes(data)) == ph.updateCRC(0, data, len(data))
    # the SDK's own stuffing of a packet whose parameters contain FF FF FD
    body = [dxl.INST_WRITE, 0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x01]
    pkt = [0xFF, 0xFF, 0xFD, 0x00, 1, len(body) + 2, 0] + body + [0, 0]
    stuffed = ph.addStuffing(pkt)
    assert bytes(stuffed[7:-2]) == sd.stuff(bytes(body)) and sd.unstuff(sd.stuff(bytes(body))) == bytes(body)


def test_servo_answers_status_packets_and_flags_a_bad_crc(chain: sd.DynamixelChainSim) -> None:
    port, ph = dxl.PortHandler(chain.port), dxl.PacketHandler(2.0)
    assert port.openPort()
    try:
        model, comm, error = ph.ping(port, 4)
        assert (model, comm, error) == (1120, dxl.COMM_SUCCESS, 0)  # XM540-W270
        value, comm, error = ph.read1ByteTxRx(port, 5, 12)  # elbow shadow's Secondary_ID
        assert (value, comm, error) == (4, dxl.COMM_SUCCESS, 0)
        good = sd.make_packet(3, dxl.INST_READ, bytes([132, 0, 4, 0]))
        port.writePort(good[:-1] + bytes([good[-1] ^ 0xFF]))  # corrupt the CRC
        port.setPacketTimeout(11)
        status, comm = ph.rxPacket(port, False)
        assert comm == dxl.COMM_SUCCESS and status[8] == 0x03 and "CRC" in ph.getRxPacketError(status[8])
        comm, error = ph.write1ByteTxRx(port, 1, 10, 1)  # Drive_Mode (EEPROM) with torque off: accepted
        assert comm == dxl.COMM_SUCCESS and error == 0
        ph.write1ByteTxRx(port, 1, 64, 1)  # torque on
        comm, error = ph.write1ByteTxRx(port, 1, 10, 0)
        assert error == 0x07 and chain.servo(1).get("Drive_Mode") == 1  # EEPROM locked by torque
    finally:
        port.closePort()


def test_handshake_reads_models_and_eeprom(chain: sd.DynamixelChainSim) -> None:
    arm = ViperXArm(chain.port, "left_")
    arm.connect()  # LeRobot's handshake pings every ID and checks its model number
    cal = arm.bus.read_calibration()
    assert {m.id for m in arm.bus.motors.values()} == set(range(1, 10))
    assert cal["left_shoulder"].drive_mode == 1 and cal["left_shoulder_shadow"].drive_mode == 0
    assert (cal["left_elbow"].range_min, cal["left_elbow"].range_max) == (898, 3094)  # vx300s.yaml
    arm.disconnect(disable_torque=False)


def test_missing_servo_fails_the_handshake_with_its_id() -> None:
    sim = sd.DynamixelChainSim([s for s in sd.viperx_servos() if s.dxl_id != ELBOW_SHADOW])
    try:
        arm = ViperXArm(sim.port, "left_")
        with pytest.raises(ArmBusError, match=r"(?s)Missing motor IDs.*- 5") as info:
            arm.connect()
        assert sim.port in str(info.value)
    finally:
        sim.close()


# --- units and calibration ----------------------------------------------------------------------------------
def test_read_converts_ticks_to_radians_and_gripper_opening(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    arm.bus.disable_torque()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(viperx.ARM_JOINT_LOWER + 0.1, viperx.ARM_JOINT_UPPER - 0.1)
        g = rng.uniform(viperx.GRIPPER_JOINT_CLOSE, viperx.GRIPPER_JOINT_OPEN)
        for spec, value in zip(viperx.JOINTS, [*q, g], strict=True):
            chain.set_angle(spec.name, float(value))
        got = arm.read()
        assert got[:6] == pytest.approx(q, abs=TICK)
        assert got[6] == pytest.approx(float(viperx.gripper_opening_from_joint(g)), abs=2 / 1377)
    arm.disconnect()


def test_calibrate_sets_drive_modes_and_aligns_shadows_from_factory_eeprom() -> None:
    sim = sd.DynamixelChainSim(viperx_servos_default(), angles={"shoulder": -0.4, "elbow": 0.9})
    try:  # factory EEPROM: every Drive_Mode 0, Secondary_ID off, full range
        arm = ViperXArm(sim.port, "left_")
        arm.connect()
        calib = arm.calibrate("factory")
        for spec in viperx.JOINTS:
            for k, dxl_id in enumerate(spec.servo_ids):
                assert sim.servo(dxl_id).get("Drive_Mode") == spec.drive_modes[k]
        assert calib["left_shoulder_shadow"].homing_offset == -37 and calib["left_elbow_shadow"].homing_offset == 21
        arm.configure()
        assert arm.read()[1:3] == pytest.approx([-0.4, 0.9], abs=TICK)  # positive = the joint's positive sense
        arm.write(np.array([0.0, 0.3, -0.5, 0.0, 0.2, 0.0, 0.5]), present=None)
        assert wait_for(lambda: _at(arm, np.array([0.0, 0.3, -0.5, 0.0, 0.2, 0.0, 0.5])), 2.0, step=0.01)
        assert sim.fight_ticks <= 1.0  # primary and mirrored shadow never pulled apart
        arm.disconnect()
    finally:
        sim.close()


def test_calibration_holds_for_either_homing_offset_sign() -> None:
    """Interbotix computes a normal-mode shadow's offset with the e-Manual's opposite sign: verify, don't trust."""
    servos = sd.viperx_servos(shadow_offsets={"shoulder": 37, "elbow": -21}, zero_offsets={"waist": 30})
    for s in servos:
        s.homing_sign = -1  # firmware variant: Present = f(actual) - Homing_Offset
    sim = sd.DynamixelChainSim(servos, speed=20.0)
    try:
        for name, q in zip(viperx.ARM_JOINT_NAMES, viperx.SLEEP_POSE, strict=True):
            sim.set_angle(name, float(q))
        arm = ViperXArm(sim.port, "left_")
        arm.connect()
        calib = arm.calibrate("sleep", prompt=lambda _msg: "")
        assert calib["left_shoulder_shadow"].homing_offset == 37  # the opposite sign of the e-Manual's
        arm.configure()
        assert arm.read()[:6] == pytest.approx(viperx.SLEEP_POSE, abs=TICK)
        target = np.array([0.2, -0.4, 0.5, 0.0, 0.3, 0.0, 0.5])
        arm.write(target)
        assert wait_for(lambda: _at(arm, target), 2.0, step=0.01) and sim.fight_ticks <= 1.0
        arm.disconnect()
    finally:
        sim.close()


def test_sleep_pose_calibration_measures_homing_offsets() -> None:
    errors = {"waist": 40, "elbow": -25, "wrist_angle": 13}
    sim = sd.DynamixelChainSim(sd.viperx_servos(zero_offsets=errors))
    try:
        for name, q in zip(viperx.ARM_JOINT_NAMES, viperx.SLEEP_POSE, strict=True):
            sim.set_angle(name, float(q))
        arm = ViperXArm(sim.port, "left_")
        arm.connect()
        prompts: list[str] = []
        arm.calibrate("sleep", prompt=prompts.append)
        assert prompts and "sleep pose" in prompts[0]
        assert arm.read()[:6] == pytest.approx(viperx.SLEEP_POSE, abs=TICK)
        for name, q in zip(viperx.ARM_JOINT_NAMES, [0.3, -0.2, 0.4, 1.0, -0.6, 2.0], strict=True):
            sim.set_angle(name, q)  # move by hand: the calibration must hold everywhere, not only at sleep
        assert arm.read()[:6] == pytest.approx([0.3, -0.2, 0.4, 1.0, -0.6, 2.0], abs=TICK)
        arm.disconnect()
    finally:
        sim.close()


def test_stored_calibration_round_trip_and_is_calibrated(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    stored = dict(arm.bus.calibration)
    arm.disconnect()
    again = ViperXArm(chain.port, "left_", calibration=stored)
    again.connect()
    assert again.is_calibrated
    chain.servo(SHOULDER_SHADOW).set("Homing_Offset", 0)  # e.g. a servo swapped: the file no longer matches
    assert not again.is_calibrated
    again.apply_calibration(stored)
    assert again.is_calibrated
    again.disconnect(disable_torque=False)


def test_configure_disables_secondary_id_and_holds_present_pose(chain: sd.DynamixelChainSim) -> None:
    assert chain.servo(SHOULDER_SHADOW).get("Secondary_ID") == SHOULDER  # Interbotix pairing
    chain.set_angle("shoulder", -0.7)
    arm = connected_arm(chain)
    assert chain.servo(SHOULDER_SHADOW).get("Secondary_ID") == 255
    assert chain.servo(ELBOW_SHADOW).get("Secondary_ID") == 255
    assert all(chain.servo(i).get("Torque_Enable") == 1 for i in range(1, 10))
    assert chain.angle("shoulder") == pytest.approx(-0.7, abs=TICK)  # torque on without a jump
    arm.disconnect()


def test_uncalibrated_shadow_is_refused(chain: sd.DynamixelChainSim) -> None:
    arm = ViperXArm(chain.port, "left_", calibration=factory_calibration("left_"))  # shadow homing 0: 37 ticks off
    arm.connect()
    with pytest.raises(ShadowMismatchError, match=r"left_shoulder_shadow \(ID 3\)"):
        arm.configure()
    assert all(chain.servo(i).get("Torque_Enable") == 0 for i in range(1, 10))
    arm.disconnect()


def test_slipped_shadow_raises_on_read(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    chain.servo(ELBOW_SHADOW).mount_offset += 120  # horn slipped by 120 ticks
    with pytest.raises(ShadowMismatchError, match=r"left_elbow_shadow \(ID 5\)"):
        arm.read()
    arm.disconnect()


# --- writing, pairing and clamping --------------------------------------------------------------------------
def _at(arm: ViperXArm, target: np.ndarray) -> bool:
    """Whether the arm reads ``target`` to within two encoder ticks."""
    return bool(np.max(np.abs(arm.read() - target)) <= 2 * TICK)


def test_write_moves_primary_and_shadow_together(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    target = np.array([0.5, -0.6, 0.8, -1.0, 0.4, 1.2, 0.25])
    sent = arm.write(target)
    arm.read()  # a round trip: the simulator has processed the (unanswered) SYNC WRITE before it
    assert sent == pytest.approx(target, abs=TICK)
    for primary, shadow in ((SHOULDER, SHOULDER_SHADOW), (ELBOW, ELBOW_SHADOW)):
        # both goals command the same physical angle through their own (mirrored) mounting
        assert chain.commanded_angle(shadow) == pytest.approx(chain.commanded_angle(primary), abs=1e-9)
        t_primary = [t for t, _i, _v in chain.writes("Goal_Position", primary)][-1]
        t_shadow = [t for t, _i, _v in chain.writes("Goal_Position", shadow)][-1]
        assert t_primary == t_shadow  # one SYNC WRITE packet
    assert wait_for(lambda: _at(arm, sent), 2.0, step=0.01)
    angles = [chain.angle(j) for j in viperx.ARM_JOINT_NAMES]
    assert angles == pytest.approx(target[:6], abs=TICK)
    assert chain.angle("gripper") == pytest.approx(float(viperx.gripper_joint_from_opening(0.25)), abs=2 * TICK)
    assert chain.fight_ticks <= 1.0
    arm.disconnect()


def test_targets_are_clipped_to_joint_limits(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    wild = np.array([4.0, -3.0, 3.0, -4.0, 3.0, 4.0, 1.7])
    sent = arm.write(wild)
    arm.read()  # a round trip: the simulator has processed the (unanswered) SYNC WRITE before it
    lo = [j.lower for j in viperx.ARM_JOINTS]
    hi = [j.upper for j in viperx.ARM_JOINTS]
    expected = np.clip(wild, [*lo, 0.0], [*hi, 1.0])
    assert sent == pytest.approx(expected, abs=1.01 * TICK)  # the nearest tick inside the firmware limits
    assert np.all(sent >= [*lo, 0.0]) and np.all(sent <= [*hi, 1.0])
    shoulder_goal = chain.servo(SHOULDER).get("Goal_Position")
    assert 841 <= shoulder_goal <= 2867  # accepted by the firmware limits (a refused goal would be ignored)
    closed, opened = gripper_tick_range()
    assert chain.servo(9).get("Goal_Position") == opened
    assert wait_for(lambda: _at(arm, sent), 2.0, step=0.01)
    arm.disconnect()


def test_max_relative_target_caps_each_step(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain, max_relative_target=0.1)
    start = arm.read()
    sent = arm.write(start + np.array([0.5, -0.5, 0.05, 0.0, 0.3, -0.3, 0.8]))
    assert sent - start == pytest.approx([0.1, -0.1, 0.05, 0.0, 0.1, -0.1, 0.1], abs=TICK)
    arm.disconnect()


def test_nan_target_raises_and_writes_nothing(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    n = len(chain.writes("Goal_Position"))
    with pytest.raises(ValueError, match="finite"):
        arm.write(np.array([0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.5]))
    assert len(chain.writes("Goal_Position")) == n
    arm.disconnect()


def test_bus_timeout_raises_clear_error(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    chain.servo(7).responding = False  # wrist_angle servo stops answering (cable, power)
    with pytest.raises(ArmBusError, match="Present_Position") as info:
        arm.read()
    assert chain.port in str(info.value) and "status packet" in str(info.value)
    chain.servo(7).responding = True
    arm.disconnect()


def test_move_to_reaches_rest_pose(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    rest = np.array([*viperx.SLEEP_POSE, 0.0])
    assert arm.move_to(rest, max_step=0.2, period=0.005, tolerance=0.01, timeout=5.0)
    assert [chain.angle(j) for j in viperx.ARM_JOINT_NAMES] == pytest.approx(
        np.clip(viperx.SLEEP_POSE, viperx.ARM_JOINT_LOWER, viperx.ARM_JOINT_UPPER), abs=0.011
    )
    chain.blocked.add("elbow")
    assert not arm.move_to(np.zeros(7), max_step=0.2, period=0.005, tolerance=0.01, timeout=0.3)
    arm.disconnect()


def test_reconnecting_a_configured_holding_arm_does_not_drop_it(chain: sd.DynamixelChainSim) -> None:
    arm = connected_arm(chain)
    stored = dict(arm.bus.calibration)
    arm.disconnect(disable_torque=False)  # e.g. the previous session could not park: torque still on
    n = len(chain.writes("Torque_Enable"))
    again = ViperXArm(chain.port, "left_", calibration=stored)
    again.connect()
    assert again.is_calibrated
    again.configure()
    assert all(v == 1 for _t, _i, v in chain.writes("Torque_Enable")[n:])  # never switched off in between
    again.disconnect()
