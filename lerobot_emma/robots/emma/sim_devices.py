"""Simulated EMMA hardware at the wire level: a Dynamixel Protocol 2.0 servo chain and an AgileX TRACER.

These are device simulators, not mocks of our classes: the real drivers (LeRobot's ``DynamixelMotorsBus`` on
``dynamixel_sdk``, our :class:`~lerobot_emma.robots.tracer.TracerBase` on ``python-can``) talk to them through
the same byte streams they use on the robot. The tests use them; they also allow a dry run of the ``emma``
robot without hardware (``python -m lerobot_emma.robots.emma.sim_devices [--can-channel vcan0]`` prints the
``--robot.*`` flags; python-can's virtual bus is in-process only, so a dry run across processes puts the
TRACER on a Linux ``vcan`` interface).

:class:`DynamixelChainSim` (a pseudo-terminal)
    The servo side of Dynamixel Protocol 2.0 (ROBOTIS e-Manual, "Protocol 2.0"): instruction packets
    ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params | CRC_L CRC_H`` with byte stuffing (``FF FF FD`` ->
    ``FF FF FD FD``) and the CRC-16 of the e-Manual (polynomial 0x8005, computed here bit by bit, not with
    the SDK's table); PING, READ, WRITE, SYNC READ, SYNC WRITE and REBOOT; status packets (instruction
    0x55) with the error byte (a packet with a wrong CRC is answered with the CRC error). Each ID holds an
    X-series control table (addresses of LeRobot's ``X_SERIES_CONTROL_TABLE``): EEPROM writes (address < 64)
    are refused with an access error while torque is on, read-only items are refused, goal positions outside
    the position limits are refused with a limit error; ``Secondary_ID`` makes a servo execute writes
    addressed to that ID without answering.

    Firmware position model (e-Manual "Homing Offset" and "Drive Mode"): ``Present_Position = f(actual) +
    Homing_Offset`` with ``f(a) = a`` in normal mode and ``f(a) = 4096 - a`` in reverse mode
    (``Drive_Mode`` bit 0), where ``actual`` is the shaft encoder count. The mirror in reverse mode is this
    simulator's assumption; the drivers rely only on the documented ``+ Homing_Offset`` and on the direction.

    Mechanics: servos sit on joints. A servo's shaft count is ``mount_offset + mount_sign * angle * 4096 /
    2 pi``; the shoulder and elbow carry a primary and a mirrored shadow servo (opposite ``mount_sign``),
    so the two must be commanded consistently or they fight. A joint moves towards the mean of the angles
    its torqued servos command, at ``speed`` rad/s; ``fight_ticks`` records the largest disagreement seen.

:class:`TracerSim` (python-can's virtual bus; python-can, extra ``hardware``, is imported when one is created)
    Answers 0x421 (CAN command mode) and 0x111 (motion command), records each received command with the
    bus timestamp, and sends 0x211 / 0x221 / 0x311 feedback at ``rate`` Hz, packed with ``struct`` from
    the protocol table (not with the driver's encoders).
"""

from __future__ import annotations

import math
import os
import pty
import select
import struct
import threading
import time
import tty
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lerobot_emma.embodiment import viperx
from lerobot_emma.extras import import_extra

if TYPE_CHECKING:
    import can

# --- Protocol 2.0 -------------------------------------------------------------------------------------------
HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
INST_PING, INST_READ, INST_WRITE, INST_REBOOT = 0x01, 0x02, 0x03, 0x08
INST_SYNC_READ, INST_SYNC_WRITE, INST_STATUS = 0x82, 0x83, 0x55
ERR_INSTRUCTION, ERR_CRC, ERR_DATA_LIMIT, ERR_ACCESS = 0x02, 0x03, 0x06, 0x07

# X-series addresses (LeRobot's X_SERIES_CONTROL_TABLE / ROBOTIS e-Manual).
ADDR = {
    "Model_Number": (0, 2),
    "Firmware_Version": (6, 1),
    "ID": (7, 1),
    "Baud_Rate": (8, 1),
    "Return_Delay_Time": (9, 1),
    "Drive_Mode": (10, 1),
    "Operating_Mode": (11, 1),
    "Secondary_ID": (12, 1),
    "Protocol_Type": (13, 1),
    "Homing_Offset": (20, 4),
    "Velocity_Limit": (44, 4),
    "Max_Position_Limit": (48, 4),
    "Min_Position_Limit": (52, 4),
    "Torque_Enable": (64, 1),
    "Status_Return_Level": (68, 1),
    "Hardware_Error_Status": (70, 1),
    "Profile_Acceleration": (108, 4),
    "Profile_Velocity": (112, 4),
    "Goal_Position": (116, 4),
    "Moving": (122, 1),
    "Present_Position": (132, 4),
    "Present_Temperature": (146, 1),
}
EEPROM_END = 64
READ_ONLY = [(0, 7), (70, 71), (120, 147)]
MODEL_NUMBERS = {"XM540-W270": 1120, "XM430-W350": 1020}
TICKS_PER_REV = 4096


def crc16(data: bytes) -> int:
    """Dynamixel Protocol 2.0 CRC-16 (CRC-16/BUYPASS: poly 0x8005, init 0, no reflection), bit by bit."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Byte stuffing of the instruction + parameter field: every ``FF FF FD`` gets an extra ``FD``."""
    out = bytearray()
    for i, b in enumerate(body):
        out.append(b)
        if b == 0xFD and i >= 2 and body[i - 1] == 0xFF and body[i - 2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Inverse of :func:`stuff`: drop the ``FD`` that follows each ``FF FF FD``."""
    out = bytearray()
    for i, b in enumerate(body):
        if b == 0xFD and i >= 3 and body[i - 1] == 0xFD and body[i - 2] == 0xFF and body[i - 3] == 0xFF:
            continue
        out.append(b)
    return bytes(out)


def make_packet(dxl_id: int, instruction: int, payload: bytes) -> bytes:
    """A complete Protocol 2.0 packet (header, stuffed body, CRC) for ``instruction`` + ``payload``."""
    body = stuff(bytes([instruction]) + payload)
    head = HEADER + bytes([dxl_id]) + struct.pack("<H", len(body) + 2)
    crc = crc16(head + body)
    return head + body + struct.pack("<H", crc)


# --- servos and mechanics -----------------------------------------------------------------------------------
@dataclass
class SimServo:
    """One X-series servo: its control table and how it is mounted on its joint."""

    dxl_id: int
    model: str
    joint: str
    mount_sign: int = 1
    mount_offset: float = 2048.0
    table: bytearray = field(default_factory=lambda: bytearray(256))
    responding: bool = True
    homing_sign: int = 1  # -1: a firmware that subtracts Homing_Offset (to test drivers against both signs)

    def __post_init__(self) -> None:
        defaults = {
            "Model_Number": MODEL_NUMBERS[self.model],
            "Firmware_Version": 45,
            "ID": self.dxl_id,
            "Baud_Rate": 3,  # 1 Mbit/s
            "Return_Delay_Time": 250,
            "Drive_Mode": 0,
            "Operating_Mode": 3,
            "Secondary_ID": 255,
            "Protocol_Type": 2,
            "Velocity_Limit": 131,
            "Max_Position_Limit": 4095,
            "Min_Position_Limit": 0,
            "Status_Return_Level": 2,
            "Present_Temperature": 35,
        }
        for name, value in defaults.items():
            self.set(name, value)

    def get(self, name: str) -> int:
        addr, size = ADDR[name]
        raw = int.from_bytes(self.table[addr : addr + size], "little")
        if size == 4 and raw >= 2**31:
            raw -= 2**32
        return raw

    def set(self, name: str, value: int) -> None:
        addr, size = ADDR[name]
        self.table[addr : addr + size] = int(value).to_bytes(size, "little", signed=value < 0)

    # firmware position model
    def actual_from_angle(self, angle: float) -> float:
        return self.mount_offset + self.mount_sign * angle * TICKS_PER_REV / (2 * math.pi)

    def present_from_angle(self, angle: float) -> int:
        actual = self.actual_from_angle(angle)
        f = TICKS_PER_REV - actual if self.get("Drive_Mode") & 1 else actual
        return int(round(f)) + self.homing_sign * self.get("Homing_Offset")

    def angle_from_present(self, present: float) -> float:
        f = present - self.homing_sign * self.get("Homing_Offset")
        actual = TICKS_PER_REV - f if self.get("Drive_Mode") & 1 else f
        return (actual - self.mount_offset) / self.mount_sign * 2 * math.pi / TICKS_PER_REV


class DynamixelChainSim:
    """A daisy chain of simulated X-series servos behind a pseudo-terminal (see module docstring)."""

    def __init__(self, servos: list[SimServo], angles: dict[str, float] | None = None, speed: float = 8.0) -> None:
        self.servos = {s.dxl_id: s for s in servos}
        if len(self.servos) != len(servos):
            raise ValueError("duplicate servo ids")
        self.angles = {s.joint: 0.0 for s in servos}
        self.angles.update(angles or {})
        self.speed = speed
        self.fight_ticks = 0.0
        self.blocked: set[str] = set()  # joints that cannot move (an obstacle)
        self.torque_off_angles: dict[int, float] = {}  # joint angle when each servo's torque was switched off
        self.log: list[tuple[float, int, str, int]] = []  # (time, id, item, value) of every executed write
        self._lock = threading.RLock()
        self._last_update = self._packet_time = time.monotonic()
        self._master, self._slave = pty.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="dxl-sim", daemon=True)
        self._thread.start()

    # -- test helpers --
    def servo(self, dxl_id: int) -> SimServo:
        return self.servos[dxl_id]

    def set_angle(self, joint: str, angle: float) -> None:
        """Move a joint by hand (e.g. while torque is off)."""
        with self._lock:
            self._update()
            self.angles[joint] = float(angle)

    def angle(self, joint: str) -> float:
        with self._lock:
            self._update()
            return self.angles[joint]

    def commanded_angle(self, dxl_id: int) -> float:
        """The joint angle that servo ``dxl_id``'s Goal_Position corresponds to (through its mounting)."""
        s = self.servos[dxl_id]
        return s.angle_from_present(s.get("Goal_Position"))

    def writes(self, item: str, dxl_id: int | None = None) -> list[tuple[float, int, int]]:
        with self._lock:
            return [(t, i, v) for t, i, n, v in self.log if n == item and (dxl_id is None or i == dxl_id)]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> DynamixelChainSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- mechanics --
    def _update(self) -> None:
        now = time.monotonic()
        dt, self._last_update = now - self._last_update, now
        by_joint: dict[str, list[float]] = {}
        for s in self.servos.values():
            if s.get("Torque_Enable"):
                by_joint.setdefault(s.joint, []).append(s.angle_from_present(s.get("Goal_Position")))
        for joint, targets in by_joint.items():
            if len(targets) > 1:
                spread = (max(targets) - min(targets)) * TICKS_PER_REV / (2 * math.pi)
                self.fight_ticks = max(self.fight_ticks, spread)
            if joint in self.blocked:
                continue
            target = float(np.mean(targets))
            step = self.speed * dt
            self.angles[joint] += float(np.clip(target - self.angles[joint], -step, step))
        for s in self.servos.values():
            s.set("Present_Position", s.present_from_angle(self.angles[s.joint]))
            goal_angle = s.angle_from_present(s.get("Goal_Position"))
            s.set("Moving", int(bool(s.get("Torque_Enable")) and abs(goal_angle - self.angles[s.joint]) > 1e-3))

    # -- protocol --
    def _serve(self) -> None:
        buf = bytearray()
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.02)
            if not ready:
                continue
            try:
                buf += os.read(self._master, 4096)
            except OSError:
                return
            while True:
                packet = self._take_packet(buf)
                if packet is None:
                    break
                reply = self._handle(*packet)
                if reply:
                    os.write(self._master, reply)

    @staticmethod
    def _take_packet(buf: bytearray) -> tuple[int, int, bytes] | None:
        """Remove and return the first complete packet (id, instruction, unstuffed params) from ``buf``."""
        while True:
            start = buf.find(HEADER)
            if start < 0:
                del buf[: max(0, len(buf) - 3)]
                return None
            del buf[:start]
            if len(buf) < 7:
                return None
            length = struct.unpack_from("<H", buf, 5)[0]
            if len(buf) < 7 + length:
                return None
            raw = bytes(buf[: 7 + length])
            del buf[: 7 + length]
            if crc16(raw[:-2]) != struct.unpack("<H", raw[-2:])[0]:
                return raw[4], -1, b""  # answered with a CRC error
            body = unstuff(raw[7:-2])
            return raw[4], body[0], body[1:]

    def _status(self, dxl_id: int, error: int = 0, params: bytes = b"") -> bytes:
        return make_packet(dxl_id, INST_STATUS, bytes([error]) + params)

    def _targets(self, dxl_id: int) -> list[SimServo]:
        """Servos that execute an instruction addressed to ``dxl_id`` (its own ID or its Secondary_ID)."""
        return [
            s for s in self.servos.values() if s.responding and (s.dxl_id == dxl_id or s.get("Secondary_ID") == dxl_id)
        ]

    def _handle(self, dxl_id: int, inst: int, params: bytes) -> bytes:
        if inst < 0:  # corrupt packet: the addressed servo answers with a CRC error, a broadcast gets nothing
            s = self.servos.get(dxl_id)
            return self._status(dxl_id, ERR_CRC) if s is not None and s.responding else b""
        with self._lock:
            self._update()
            self._packet_time = time.monotonic()  # every write of one packet is logged with the same time
            if inst == INST_PING:
                ids = sorted(self.servos) if dxl_id == BROADCAST_ID else [dxl_id]
                out = b""
                for i in ids:
                    s = self.servos.get(i)
                    if s is not None and s.responding:
                        out += self._status(i, 0, struct.pack("<HB", s.get("Model_Number"), s.get("Firmware_Version")))
                return out
            if inst == INST_READ:
                s = self.servos.get(dxl_id)
                if s is None or not s.responding:
                    return b""
                addr, size = struct.unpack_from("<HH", params)
                return self._status(dxl_id, 0, bytes(s.table[addr : addr + size]))
            if inst == INST_WRITE:
                addr = struct.unpack_from("<H", params)[0]
                data = params[2:]
                error = 0
                for s in self._targets(dxl_id):
                    err = self._write(s, addr, data)
                    if s.dxl_id == dxl_id:
                        error = err
                own = self.servos.get(dxl_id)
                if own is None or not own.responding or dxl_id == BROADCAST_ID:
                    return b""
                return self._status(dxl_id, error)
            if inst == INST_SYNC_WRITE:
                addr, size = struct.unpack_from("<HH", params)
                chunk = 1 + size
                for k in range(4, len(params), chunk):
                    target_id, data = params[k], params[k + 1 : k + chunk]
                    for s in self._targets(target_id):
                        self._write(s, addr, data)
                return b""
            if inst == INST_SYNC_READ:
                addr, size = struct.unpack_from("<HH", params)
                out = b""
                for target_id in params[4:]:
                    s = self.servos.get(target_id)
                    if s is not None and s.responding:
                        out += self._status(target_id, 0, bytes(s.table[addr : addr + size]))
                return out
            if inst == INST_REBOOT:
                s = self.servos.get(dxl_id)
                if s is None or not s.responding:
                    return b""
                s.set("Torque_Enable", 0)
                s.set("Hardware_Error_Status", 0)
                return self._status(dxl_id)
            s = self.servos.get(dxl_id)
            return self._status(dxl_id, ERR_INSTRUCTION) if s is not None and s.responding else b""

    def _write(self, s: SimServo, addr: int, data: bytes) -> int:
        end = addr + len(data)
        if any(lo < end and addr < hi for lo, hi in READ_ONLY):
            return ERR_ACCESS
        if addr < EEPROM_END and s.get("Torque_Enable"):
            return ERR_ACCESS  # EEPROM is locked while torque is on
        goal_addr = ADDR["Goal_Position"][0]
        if addr <= goal_addr < end and s.get("Operating_Mode") == 3:
            goal = int.from_bytes(data[goal_addr - addr : goal_addr - addr + 4], "little", signed=True)
            if not s.get("Min_Position_Limit") <= goal <= s.get("Max_Position_Limit"):
                return ERR_DATA_LIMIT
        s.table[addr:end] = data
        names = {a: n for n, (a, _) in ADDR.items()}
        if addr in names:
            self.log.append((self._packet_time, s.dxl_id, names[addr], s.get(names[addr])))
        if addr <= ADDR["Torque_Enable"][0] < end and not s.get("Torque_Enable"):
            self.torque_off_angles[s.dxl_id] = self.angles[s.joint]
        return 0


# --- a ViperX 300s on the chain -----------------------------------------------------------------------------
def viperx_servos(
    prefix_joint: str = "", shadow_offsets: dict[str, float] | None = None, zero_offsets: dict[str, float] | None = None
) -> list[SimServo]:
    """The 9 servos of a ViperX 300s (IDs and models from :mod:`viperx`), mounted as Interbotix builds them.

    At the zero pose with Interbotix's drive modes and zero homing offsets every servo reads 2048. The
    primary's ``mount_sign`` is -1 where its drive mode is reversed, so that Present_Position grows with
    the joint angle; a shadow is mirrored (opposite sign). ``shadow_offsets`` / ``zero_offsets`` (ticks)
    add assembly errors to a joint's shadow / to all its servos.
    """
    shadow_offsets = shadow_offsets or {}
    zero_offsets = zero_offsets or {}
    servos = []
    for spec in viperx.JOINTS:
        joint = prefix_joint + spec.name
        primary_sign = -1 if spec.drive_modes[0] & 1 else 1
        for k, dxl_id in enumerate(spec.servo_ids):
            sign = primary_sign if k == 0 else -primary_sign
            offset = zero_offsets.get(spec.name, 0.0) * sign
            if k > 0:
                offset += shadow_offsets.get(spec.name, 0.0)
            base = TICKS_PER_REV / 2
            servos.append(SimServo(dxl_id, spec.servo_model, joint, mount_sign=sign, mount_offset=base + offset))
    return servos


def interbotix_eeprom(chain: DynamixelChainSim) -> None:
    """Write the EEPROM values Interbotix's vx300s motor config loads (drive modes, limits, Secondary_ID)."""
    for spec in viperx.JOINTS:
        for k, dxl_id in enumerate(spec.servo_ids):
            s = chain.servos[dxl_id]
            s.set("Drive_Mode", spec.drive_modes[k])
            s.set("Min_Position_Limit", spec.position_limit_ticks[0])
            s.set("Max_Position_Limit", spec.position_limit_ticks[1])
            s.set("Return_Delay_Time", 0)
            s.set("Secondary_ID", spec.servo_ids[0] if k > 0 else 255)


# --- TRACER -------------------------------------------------------------------------------------------------
class TracerSim:
    """A TRACER on a python-can bus: feedback at ``rate`` Hz, ideal actuator following the last command."""

    def __init__(self, channel: str, interface: str = "virtual", rate: float = 100.0, track: float = 0.5) -> None:
        self._can = import_extra("can", "python-can", "hardware", "The simulated TRACER (python-can bus)")
        self.bus = self._can.Bus(interface=interface, channel=channel)
        self.period, self.track = 1.0 / rate, track
        self.enabled = False
        self.feedback_on = True
        self.v = self.w = 0.0
        self.distance = 0.0  # ground truth, integrated from the actuated v
        self.left_mm = self.right_mm = 0.0
        self.commands: list[tuple[float, float, float]] = []  # (bus send stamp, v, omega)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="tracer-sim", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.bus.shutdown()

    def commands_since(self, t: float) -> list[tuple[float, float, float]]:
        with self._lock:
            return [c for c in self.commands if c[0] >= t]

    def last_command(self) -> tuple[float, float, float]:
        with self._lock:
            return self.commands[-1]

    def _handle(self, msg: can.Message) -> None:
        if msg.arbitration_id == 0x421 and bytes(msg.data[:1]) == b"\x01":
            self.enabled = True
        elif msg.arbitration_id == 0x111:
            lin, ang = struct.unpack(">hh", bytes(msg.data[:4]))
            with self._lock:
                self.commands.append((msg.timestamp, lin / 1000, ang / 1000))
            if self.enabled:
                self.v, self.w = lin / 1000, ang / 1000

    def _run(self) -> None:
        last = next_emit = time.monotonic()
        count = 0
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.002)
            if msg is not None:
                self._handle(msg)
            now = time.monotonic()
            if now < next_emit:
                continue
            dt, last = now - last, now
            next_emit = max(next_emit + self.period, now)
            self.distance += self.v * dt
            self.left_mm += (self.v - self.w * self.track / 2) * dt * 1000
            self.right_mm += (self.v + self.w * self.track / 2) * dt * 1000
            if not self.feedback_on:
                continue
            count = (count + 1) % 256
            mode = 1 if self.enabled else 0
            frames = {
                0x211: struct.pack(">BBHBBBB", 0, mode, 245, 0, 0, 0, count),  # 24.5 V, no error
                0x221: struct.pack(">hhhh", round(self.v * 1000), round(self.w * 1000), 0, 0),
                0x311: struct.pack(">ii", round(self.left_mm), round(self.right_mm)),
            }
            for arb, data in frames.items():
                self.bus.send(self._can.Message(arbitration_id=arb, data=data, is_extended_id=False))


def main(argv: list[str] | None = None) -> None:  # pragma: no cover - interactive dry run
    """Start two simulated ViperX chains (and a TRACER on a SocketCAN channel) and print the robot flags."""
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--can-channel", default=None, help="e.g. vcan0 (sudo ip link add dev vcan0 type vcan)")
    args = parser.parse_args(argv)
    chains = {side: DynamixelChainSim(viperx_servos()) for side in ("left", "right")}
    base = TracerSim(args.can_channel, interface="socketcan") if args.can_channel else None
    flags = [f"--robot.{side}_arm_port={chain.port}" for side, chain in chains.items()]
    for chain in chains.values():
        interbotix_eeprom(chain)
    if base is not None:
        flags.append(f"--robot.base.channel={args.can_channel}")
    print("simulated EMMA hardware running; use:", " ".join(flags), "(Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        for chain in chains.values():
            chain.close()
        if base is not None:
            base.close()


if __name__ == "__main__":  # pragma: no cover
    main()
