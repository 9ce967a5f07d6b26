"""Dynamixel X-series servos on one Protocol 2.0 bus, byte-exact, so the real dynamixel-sdk can be tested on a pty.

The control table and motor model here are written from the e-manual (hardware.md B1/B2), not
imported from the driver, so a wrong address in the driver shows up as a failing test.

Identity [doc, B1/B2]: a servo identifies itself only by numbers: Ping answers model number and
firmware version, and the control table has Model Number (0, 2 bytes), Model Information (2, 4 bytes,
read-only, its content not documented by the e-manual) and Firmware Version (6); there is no name or
serial field. The peer says it is a peer in Model Information: the four ASCII bytes `SGPR`
(PEER_MODEL_INFORMATION; ASSUMED: no real servo holds them there), which the driver reports as
`suregrip-peer`. Model Number and firmware stay those of the emulated model, so the driver's model
check is the real one.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from suregrip.sim.peers.dynamixel_packets import (
    BROADCAST_ID,
    BULK_READ,
    BULK_WRITE,
    ERR_ACCESS,
    ERR_CRC,
    ERR_DATA_LENGTH,
    ERR_DATA_LIMIT,
    ERR_INSTRUCTION,
    PING,
    READ,
    SYNC_READ,
    SYNC_WRITE,
    WRITE,
    Packet,
    decode_packets,
    status_packet,
)
from suregrip.sim.peers.pty_link import PtyPeer

# ---------------------------------------------------------------------------------------------- models

@dataclass(frozen=True)
class ServoModel:
    """What differs between the emulated models: the number ping reports, the current unit, the defaults."""

    name: str
    number: int
    current_unit_mA: float
    current_limit: int          # address 38, in the model's current unit
    velocity_limit: int         # address 44, 0.229 rpm
    position_p_gain: int        # address 84


MODELS: dict[str, ServoModel] = {m.name: m for m in (
    ServoModel("XL330-M288", 1200, 1.0, 1750, 445, 400),
    ServoModel("XM430-W350", 1020, 2.69, 1193, 350, 800),
    ServoModel("XM430-W210", 1030, 2.69, 1193, 350, 800),   # velocity limit as the W350 [unverified]
)}

#: Model Information (address 2, 4 bytes) of every emulated servo: marks the peer (module docstring)
PEER_MODEL_INFORMATION = b"SGPR"
ADDR_MODEL_INFORMATION = 2
TABLE_SIZE = 662                                # up to the end of the indirect data area
EEPROM_END = 64
ADDR_MODEL, ADDR_FIRMWARE, ADDR_ID, ADDR_BAUD = 0, 6, 7, 8
ADDR_OPERATING_MODE, ADDR_CURRENT_LIMIT, ADDR_VELOCITY_LIMIT = 11, 38, 44
ADDR_MAX_POSITION, ADDR_MIN_POSITION = 48, 52
ADDR_TORQUE, ADDR_STATUS_RETURN, ADDR_HW_ERROR, ADDR_P_GAIN = 64, 68, 70, 84
ADDR_GOAL_PWM, ADDR_GOAL_CURRENT, ADDR_PROFILE_ACC, ADDR_PROFILE_VEL, ADDR_GOAL_POSITION = 100, 102, 108, 112, 116
ADDR_TICK, ADDR_MOVING, ADDR_MOVING_STATUS, ADDR_PRESENT_PWM = 120, 122, 123, 124
ADDR_PRESENT_CURRENT, ADDR_PRESENT_VELOCITY, ADDR_PRESENT_POSITION = 126, 128, 132
ADDR_VOLTAGE, ADDR_TEMPERATURE = 144, 146
ADDR_PWM_LIMIT = 36

#: [start, end) of the read-only items; writing any byte of them is an Access error
READ_ONLY: tuple[tuple[int, int], ...] = ((0, 7), (70, 71), (120, 147))

MODE_CURRENT, MODE_VELOCITY, MODE_POSITION, MODE_EXTENDED, MODE_CURRENT_POSITION, MODE_PWM = 0, 1, 3, 4, 5, 16
_POSITION_MODES = (MODE_POSITION, MODE_EXTENDED, MODE_CURRENT_POSITION)
_RPM_UNIT = 0.229
_PULSES_PER_REV = 4096


class EmulatedServo:
    """One servo's control table and its motor: position follows the goal at a finite speed while torque is on."""

    def __init__(self, dxl_id: int, model: ServoModel, firmware: int) -> None:
        self.id, self.model = dxl_id, model
        self.table = bytearray(TABLE_SIZE)
        for address, size, value in (
            (ADDR_MODEL, 2, model.number), (ADDR_FIRMWARE, 1, firmware), (ADDR_ID, 1, dxl_id), (ADDR_BAUD, 1, 1),
            (9, 1, 250), (ADDR_OPERATING_MODE, 1, MODE_POSITION), (ADDR_PWM_LIMIT, 2, 885),
            (ADDR_CURRENT_LIMIT, 2, model.current_limit), (ADDR_VELOCITY_LIMIT, 4, model.velocity_limit),
            (ADDR_MAX_POSITION, 4, 4095), (ADDR_MIN_POSITION, 4, 0), (ADDR_STATUS_RETURN, 1, 2),
            (ADDR_P_GAIN, 2, model.position_p_gain), (ADDR_GOAL_PWM, 2, 885),
            (ADDR_GOAL_CURRENT, 2, model.current_limit), (ADDR_GOAL_POSITION, 4, 2048),
            (ADDR_PRESENT_POSITION, 4, 2048), (ADDR_VOLTAGE, 2, 50), (ADDR_TEMPERATURE, 1, 28),
        ):
            self.set(address, size, value)
        self.table[ADDR_MODEL_INFORMATION:ADDR_MODEL_INFORMATION + 4] = PEER_MODEL_INFORMATION
        self.position = 2048.0              # fractional pulses; the table holds the rounded value
        self.load = 0.0                     # 0..1 of the stall current, ramps while pressing on the obstacle
        self.contact_dir = 0                # +1 / -1 while pressing on the obstacle from that side

    # -- table access
    def get(self, address: int, size: int, signed: bool = False) -> int:
        return int.from_bytes(self.table[address:address + size], "little", signed=signed)

    def set(self, address: int, size: int, value: int) -> None:
        self.table[address:address + size] = (int(value) & ((1 << 8 * size) - 1)).to_bytes(size, "little")

    @property
    def torque_on(self) -> bool:
        return self.table[ADDR_TORQUE] != 0

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if address + length > TABLE_SIZE or length == 0:
            return ERR_ACCESS, b""
        return 0, bytes(self.table[address:address + length])

    def write(self, address: int, data: bytes) -> int:
        """Apply a write as the firmware does; the status error byte (0 = accepted)."""
        end = address + len(data)
        if not data or end > TABLE_SIZE or any(address < hi and lo < end for lo, hi in READ_ONLY):
            return ERR_ACCESS
        if address < EEPROM_END and self.torque_on:
            return ERR_ACCESS                       # EEPROM is locked while torque is on
        staged = bytearray(self.table)
        staged[address:end] = data
        error = self._limit_error(staged, address, end)
        if error:
            return error
        old_mode = self.table[ADDR_OPERATING_MODE]
        self.table[:] = staged
        if self.table[ADDR_OPERATING_MODE] != old_mode:
            self._mode_changed()
        if address <= ADDR_TORQUE < end:
            self.contact_dir = 0
            if self.torque_on:
                self.set(ADDR_GOAL_POSITION, 4, round(self.position))   # holds where it is [unverified]
            else:
                self._present(0, 0.0, 0.0)                              # a limp motor draws no current
        return 0

    def _limit_error(self, staged: bytearray, address: int, end: int) -> int:
        def item(a: int, size: int, signed: bool = True) -> int:
            return int.from_bytes(staged[a:a + size], "little", signed=signed)

        if address < ADDR_GOAL_CURRENT + 2 and end > ADDR_GOAL_CURRENT:
            if abs(item(ADDR_GOAL_CURRENT, 2)) > item(ADDR_CURRENT_LIMIT, 2, False):
                return ERR_DATA_LIMIT
        position_mode = staged[ADDR_OPERATING_MODE] == MODE_POSITION      # modes 4 and 5 are multi-turn
        if position_mode and address < ADDR_GOAL_POSITION + 4 and end > ADDR_GOAL_POSITION:
            goal = item(ADDR_GOAL_POSITION, 4)
            if not item(ADDR_MIN_POSITION, 4) <= goal <= item(ADDR_MAX_POSITION, 4):
                return ERR_DATA_LIMIT
        return 0

    def _mode_changed(self) -> None:
        """Changing the operating mode resets the goal current and PWM to their limits and the profile to 0."""
        self.set(ADDR_GOAL_CURRENT, 2, self.get(ADDR_CURRENT_LIMIT, 2))
        self.set(ADDR_GOAL_PWM, 2, self.get(ADDR_PWM_LIMIT, 2))
        self.set(ADDR_PROFILE_ACC, 4, 0)
        self.set(ADDR_PROFILE_VEL, 4, 0)

    # -- motor
    def step(self, dt_s: float, now_s: float, peer: DynamixelPeer) -> None:
        self.set(ADDR_TICK, 2, int(now_s * 1000) % 32768)
        if not self.torque_on:
            return                                  # present values stay as they are (or as a test poked them)
        goal = self.get(ADDR_GOAL_POSITION, 4, signed=True)
        delta = goal - self.position
        if self.table[ADDR_OPERATING_MODE] not in _POSITION_MODES or abs(delta) < 0.5:
            if abs(delta) < 0.5:
                self.position = float(goal)
            self._present(0, 0.0, 0.0)
            return
        direction = 1 if delta > 0 else -1
        obstacle = peer.obstacle_position.get(self.id)
        if self.contact_dir and (obstacle is None or obstacle != self.position or direction != self.contact_dir):
            self.contact_dir = 0                    # backing off the obstacle, or it was moved or taken away
        if self.contact_dir:
            self.load = min(1.0, self.load + dt_s / peer.current_rise_s)
            self._present(0, direction * self.load * self._stall_current(), 0.0)
            return
        new = self.position + direction * min(peer.speed_pulses_s * dt_s, abs(delta))
        if obstacle is not None and (obstacle - self.position) * direction > 0 >= (obstacle - new) * direction:
            self.position, self.contact_dir, self.load = float(obstacle), direction, 0.0
            self._present(0, 0.0, 0.0)
            return
        self.position = new
        self._present(1, direction * peer.free_current_mA / self.model.current_unit_mA,
                      direction * peer.speed_pulses_s * 60.0 / _PULSES_PER_REV / _RPM_UNIT)

    def _stall_current(self) -> float:
        if self.table[ADDR_OPERATING_MODE] == MODE_CURRENT_POSITION:
            return float(abs(self.get(ADDR_GOAL_CURRENT, 2, signed=True)))
        return float(self.get(ADDR_CURRENT_LIMIT, 2))

    def _present(self, moving: int, current: float, velocity: float) -> None:
        self.table[ADDR_MOVING] = moving
        self.table[ADDR_MOVING_STATUS] = 0 if moving else 1         # bit 0: in position
        self.set(ADDR_PRESENT_CURRENT, 2, round(current))
        self.set(ADDR_PRESENT_VELOCITY, 4, round(velocity))
        self.set(ADDR_PRESENT_POSITION, 4, round(self.position))


# ---------------------------------------------------------------------------------------------- peer

class DynamixelPeer(PtyPeer):
    """Several X-series servos sharing one half-duplex bus behind a pty.

    Answers PING (also broadcast), READ, WRITE, SYNC_READ, SYNC_WRITE, BULK_READ and BULK_WRITE;
    unknown and muted ids stay silent. Test switches: `mute_ids`, `corrupt_replies` (the CRC of the
    next N status packets is wrong), `obstacle_position[id]` (closing stalls there and the current
    rises to the goal current), `link.unplug()` / `link.replug()`.
    """

    name = "dynamixel"

    def __init__(self, servos: Mapping[int, str] | None = None, *, speed_pulses_s: float = 5120.0,
                 obstacle_position: Mapping[int, int] | None = None, free_current_mA: float = 20.0,
                 current_rise_s: float = 0.05, firmware: int = 38, directory: str | Path | None = None) -> None:
        super().__init__(directory)
        servos = {1: "XL330-M288"} if servos is None else servos
        unknown = set(servos.values()) - set(MODELS)
        if unknown:
            raise ValueError(f"unknown Dynamixel model(s) {sorted(unknown)}; known: {sorted(MODELS)}")
        self.servos = {i: EmulatedServo(i, MODELS[m], firmware) for i, m in sorted(servos.items())}
        self.speed_pulses_s = speed_pulses_s
        self.obstacle_position: dict[int, int] = dict(obstacle_position or {})
        self.free_current_mA = free_current_mA
        self.current_rise_s = current_rise_s
        self.mute_ids: set[int] = set()         # servos that stay silent, as if unpowered
        self.corrupt_replies = 0                # the next N status packets get a wrong CRC
        self.log: list[Packet] = []             # every instruction packet the driver sent, decoded
        self.lock = threading.Lock()            # held while the peer thread touches the servos
        self._buffer = bytearray()
        self._last_s: float | None = None

    # -- probes for tests (any thread)
    def value(self, dxl_id: int, address: int, size: int, signed: bool = False) -> int:
        with self.lock:
            return self.servos[dxl_id].get(address, size, signed)

    def poke(self, dxl_id: int, address: int, size: int, value: int) -> None:
        """Set a table item behind the firmware's back (present values, faults); position also moves the motor."""
        with self.lock:
            servo = self.servos[dxl_id]
            servo.set(address, size, value)
            if address == ADDR_PRESENT_POSITION:
                servo.position = float(value)

    def writes(self, dxl_id: int | None = None) -> list[tuple[int, int, bytes]]:
        """(id, address, data) of every WRITE instruction seen, in order; for asserting set-up sequences."""
        out = []
        for p in list(self.log):
            if p.instruction == WRITE and p.crc_ok and (dxl_id is None or p.id == dxl_id):
                out.append((p.id, int.from_bytes(p.params[:2], "little"), p.params[2:]))
        return out

    # -- peer thread
    def on_bytes(self, data: bytes) -> None:
        self._buffer += data
        for packet in decode_packets(self._buffer):
            self.log.append(packet)
            with self.lock:
                replies = self._handle(packet)
            for reply in replies:
                self._reply(reply)

    def on_idle(self, now_s: float) -> None:
        dt = 0.0 if self._last_s is None else min(now_s - self._last_s, 0.05)
        self._last_s = now_s
        with self.lock:
            for servo in self.servos.values():
                servo.step(dt, now_s, self)

    def _reply(self, packet: bytes) -> None:
        if self.corrupt_replies > 0:
            self.corrupt_replies -= 1
            packet = packet[:-2] + bytes([packet[-2] ^ 0xFF, packet[-1]])
        self.send(packet)

    def _answering(self, ids: Iterable[int]) -> list[EmulatedServo]:
        return [self.servos[i] for i in ids if i in self.servos and i not in self.mute_ids]

    def _handle(self, p: Packet) -> list[bytes]:
        targets = self._answering(self.servos if p.id == BROADCAST_ID else [p.id])
        if not p.crc_ok:
            return [status_packet(s.id, ERR_CRC) for s in targets if p.id != BROADCAST_ID]
        handler = {PING: self._ping, READ: self._read, WRITE: self._write, SYNC_READ: self._sync_read,
                   SYNC_WRITE: self._sync_write, BULK_READ: self._bulk_read, BULK_WRITE: self._bulk_write}.get(
                       p.instruction)
        if handler is None:
            return [status_packet(s.id, ERR_INSTRUCTION) for s in targets if p.id != BROADCAST_ID]
        return handler(p, targets)

    @staticmethod
    def _status(servo: EmulatedServo, error: int, params: bytes = b"", is_read: bool = False) -> list[bytes]:
        """A status packet unless Status Return Level (68) silences it: 0 = ping only, 1 = ping and read."""
        level = servo.table[ADDR_STATUS_RETURN]
        if level == 0 or (level == 1 and not is_read):
            return []
        return [status_packet(servo.id, error, params)]

    def _ping(self, p: Packet, targets: list[EmulatedServo]) -> list[bytes]:
        return [status_packet(s.id, 0, s.read(ADDR_MODEL, 2)[1] + bytes([s.table[ADDR_FIRMWARE]])) for s in targets]

    def _read(self, p: Packet, targets: list[EmulatedServo]) -> list[bytes]:
        if p.id == BROADCAST_ID or not targets:
            return []
        servo = targets[0]
        if len(p.params) != 4:
            return self._status(servo, ERR_DATA_LENGTH, is_read=True)
        address, length = int.from_bytes(p.params[:2], "little"), int.from_bytes(p.params[2:], "little")
        error, data = servo.read(address, length)
        return self._status(servo, error, data, is_read=True)

    def _write(self, p: Packet, targets: list[EmulatedServo]) -> list[bytes]:
        if len(p.params) < 3:
            return [] if p.id == BROADCAST_ID else [r for s in targets for r in self._status(s, ERR_DATA_LENGTH)]
        address = int.from_bytes(p.params[:2], "little")
        replies = []
        for servo in targets:
            error = servo.write(address, p.params[2:])
            if p.id != BROADCAST_ID:
                replies += self._status(servo, error)
        return replies

    def _sync_read(self, p: Packet, targets: list[EmulatedServo]) -> list[bytes]:
        address, length = int.from_bytes(p.params[:2], "little"), int.from_bytes(p.params[2:4], "little")
        replies = []
        for servo in self._answering(p.params[4:]):
            error, data = servo.read(address, length)
            replies += self._status(servo, error, data, is_read=True)
        return replies

    def _sync_write(self, p: Packet, targets: list[EmulatedServo]) -> list[bytes]:
        address, length = int.from_bytes(p.params[:2], "little"), int.from_bytes(p.params[2:4], "little")
        block = p.params[4:]
        for start in range(0, len(block) - length, length + 1):
            for servo in self._answering([block[start]]):
                servo.write(address, block[start + 1:start + 1 + length])
        return []

    def _bulk_read(self, p: Packet, targets: list[EmulatedServo]) -> list[bytes]:
        replies = []
        for start in range(0, len(p.params) - 4, 5):
            item = p.params[start:start + 5]
            for servo in self._answering([item[0]]):
                error, data = servo.read(int.from_bytes(item[1:3], "little"), int.from_bytes(item[3:5], "little"))
                replies += self._status(servo, error, data, is_read=True)
        return replies

    def _bulk_write(self, p: Packet, targets: list[EmulatedServo]) -> list[bytes]:
        start = 0
        while start + 5 <= len(p.params):
            dxl_id, address = p.params[start], int.from_bytes(p.params[start + 1:start + 3], "little")
            length = int.from_bytes(p.params[start + 3:start + 5], "little")
            for servo in self._answering([dxl_id]):
                servo.write(address, p.params[start + 5:start + 5 + length])
            start += 5 + length
        return []
