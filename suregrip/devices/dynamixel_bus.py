"""One Dynamixel Protocol 2.0 bus through dynamixel-sdk: the X-series control table, the models, and
`DynamixelBus` (any number of ids on one cable: the gripper, a limb's joints), every SDK result checked."""

from __future__ import annotations

import termios
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import dynamixel_sdk as dxl
from serial import SerialException

from suregrip.devices.interfaces import DeviceError
from suregrip.devices.serial_line import WRONG_PORT_HINT, not_a_serial_port

PULSES_PER_REV = 4096
DEG_PER_PULSE = 360.0 / PULSES_PER_REV


@dataclass(frozen=True)
class Item:
    """One control-table item: where it is, how wide, whether the servo stores it two's complement."""

    address: int
    size: int
    signed: bool = False


#: X-series Protocol 2.0 control table (XL330-M288 and XM430-W350/W210 share these addresses), hardware.md B2
CONTROL_TABLE: dict[str, Item] = {
    "model_number": Item(0, 2),
    "model_information": Item(2, 4),
    "firmware_version": Item(6, 1),
    "id": Item(7, 1),
    "baud_rate": Item(8, 1),
    "return_delay_time": Item(9, 1),
    "drive_mode": Item(10, 1),
    "operating_mode": Item(11, 1),
    "homing_offset": Item(20, 4, True),
    "pwm_limit": Item(36, 2),
    "current_limit": Item(38, 2),
    "velocity_limit": Item(44, 4),
    "max_position_limit": Item(48, 4),
    "min_position_limit": Item(52, 4),
    "torque_enable": Item(64, 1),
    "led": Item(65, 1),
    "status_return_level": Item(68, 1),
    "hardware_error_status": Item(70, 1),
    "position_p_gain": Item(84, 2),
    "goal_pwm": Item(100, 2, True),
    "goal_current": Item(102, 2, True),
    "goal_velocity": Item(104, 4, True),
    "profile_acceleration": Item(108, 4),
    "profile_velocity": Item(112, 4),
    "goal_position": Item(116, 4, True),
    "realtime_tick": Item(120, 2),
    "moving": Item(122, 1),
    "moving_status": Item(123, 1),
    "present_pwm": Item(124, 2, True),
    "present_current": Item(126, 2, True),
    "present_velocity": Item(128, 4, True),
    "present_position": Item(132, 4, True),
    "present_input_voltage": Item(144, 2),
    "present_temperature": Item(146, 1),
}
#: Model Information bytes of a SureGrip peer (suregrip/sim/peers/dynamixel.py); no real servo has them
PEER_MODEL_INFORMATION = b"SGPR"
EEPROM_END = 64                     # items below this address can be written only with torque off
MODE_CURRENT_BASED_POSITION = 5


@dataclass(frozen=True)
class DynamixelModel:
    name: str
    number: int
    current_unit_mA: float          # one unit of goal / present current / current limit


MODELS: dict[int, DynamixelModel] = {m.number: m for m in (
    DynamixelModel("XL330-M288", 1200, 1.0),
    DynamixelModel("XM430-W350", 1020, 2.69),
    DynamixelModel("XM430-W210", 1030, 2.69),
)}

_COMM_HINTS = {
    dxl.COMM_RX_TIMEOUT: "no reply: check power, id and baud rate",
    dxl.COMM_RX_CORRUPT: "corrupt packet (bad CRC or cut short): check the cable, the baud rate and that "
                         "no other program uses the port",
    dxl.COMM_PORT_BUSY: "port busy: another transaction is using it",
    dxl.COMM_TX_FAIL: "could not send the instruction packet: check the USB adapter",
    dxl.COMM_TX_ERROR: "instruction packet too long",
    dxl.COMM_NOT_AVAILABLE: "not available (broadcast id or protocol)",
}
_ERROR_HINTS = {
    1: "result fail: the servo could not process the instruction",
    2: "instruction error: undefined instruction, or Action without Reg Write",
    3: "CRC error: the servo received a damaged packet; check the cable",
    4: "data range error: the value is out of range for that item",
    5: "data length error: too few bytes for that item",
    6: "data limit error: the value exceeds a limit (position limits 48/52, current limit 38)",
    7: "access error: EEPROM items (address < 64, e.g. operating mode) can be written only with torque off, "
       "read-only items never",
}
_ALERT = 0x80
_PORT_LOST = (SerialException, OSError, termios.error)


def _encode(value: int, size: int) -> bytes:
    if not -(1 << (8 * size - 1)) <= value < (1 << (8 * size)):
        raise ValueError(f"{value} does not fit in {size} byte(s)")
    return (value & ((1 << 8 * size) - 1)).to_bytes(size, "little")


class _Port(dxl.PortHandler):
    """The SDK's port, waiting instead of spinning, with a floor under the reply window.

    The SDK reads with timeout=0 in a busy loop (a core at 100 % per transaction) and allows a reply
    2 x 16 ms latency + 2 ms + transmission time: a busy host (a Raspberry Pi, a loaded CI runner)
    misses that and reports a present servo as silent. A 1 ms read timeout returns as soon as the
    bytes asked for are in, so replies are no slower.
    """

    def __init__(self, port: str, min_reply_timeout_ms: float) -> None:
        super().__init__(port)
        self.min_reply_timeout_ms = min_reply_timeout_ms

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 - the SDK's name
        ok = super().setupPort(cflag_baud)
        self.ser.timeout = 0.001
        return ok

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - the SDK's name
        super().setPacketTimeout(packet_length)
        self.packet_timeout = max(self.packet_timeout, self.min_reply_timeout_ms)


class DynamixelBus:
    """One Protocol 2.0 bus: typed, signed-aware reads and writes; every fault becomes a DeviceError.

    A lost port (cable pulled) raises DeviceError "disconnected"; the next call opens the port again,
    so a bench can carry on after the cable is back. `generation` counts (re)opens, so users can tell
    that the line was down. Thread-safe: one transaction at a time. `reply_timeout_s` is the least
    time a servo gets to answer (the SDK's own window is about 36 ms at 57600 baud); it only delays
    the report of a silent id.
    """

    def __init__(self, port: str, baudrate: int = 57600, reply_timeout_s: float = 0.1) -> None:
        self.port, self.baudrate, self.reply_timeout_s = port, baudrate, reply_timeout_s
        self.packets = dxl.PacketHandler(2.0)
        self.generation = 0
        self._handler: _Port | None = None
        self._lock = threading.RLock()

    # -- port
    def _open(self, device: str) -> _Port:
        if self._handler is not None:
            return self._handler
        handler = _Port(self.port, self.reply_timeout_s * 1000.0)
        try:
            ok = handler.setBaudRate(self.baudrate)     # opens the port; openPort() would open it at 1 Mbps first
        except _PORT_LOST as exc:
            wrong = not_a_serial_port(self.port)
            if wrong:
                raise DeviceError(device, self.port, f"cannot open the port: {wrong}; {WRONG_PORT_HINT}") from None
            raise DeviceError(device, self.port, f"cannot open the port ({exc}): check the USB cable and the "
                                                 "port path") from None
        if not ok:
            raise DeviceError(device, self.port, f"baud rate {self.baudrate} is not one dynamixel-sdk supports "
                                                 "(57600, 115200, 1000000, ...)")
        self._handler = handler
        self.generation += 1
        return handler

    def connect(self, device: str = "dynamixel bus") -> int:
        """Open the port unless it is open; the generation, which changes on every (re)open."""
        with self._lock:
            self._open(device)
            return self.generation

    def close(self) -> None:
        """Close the port; a later call opens it again."""
        with self._lock:
            handler, self._handler = self._handler, None
            if handler is not None and handler.ser is not None:
                try:
                    handler.closePort()
                except _PORT_LOST:
                    pass

    def _call(self, device: str, what: str, fn, *args):
        """Run one SDK transaction; a port that fails underneath it is closed and reported as disconnected."""
        with self._lock:
            handler = self._open(device)
            try:
                return fn(handler, *args)
            except _PORT_LOST as exc:
                self.close()
                raise DeviceError(device, self.port, f"disconnected while {what} ({exc}): check the USB cable; "
                                                     "the next call reopens the port") from None
            finally:
                handler.is_using = False    # the SDK leaves it set when an exception escapes a transaction

    def _check(self, device: str, what: str, comm: int, error: int = 0) -> None:
        if comm != dxl.COMM_SUCCESS:
            hint = _COMM_HINTS.get(comm, "communication failed")
            raise DeviceError(device, self.port, f"{hint} ({what}; {self.packets.getTxRxResult(comm)})")
        if error:
            hint = "hardware error (Alert): read Hardware Error Status (70), then reboot the servo" \
                if error & _ALERT else _ERROR_HINTS.get(error & 0x7F, f"status error {error}")
            raise DeviceError(device, self.port, f"{hint} ({what}; {self.packets.getRxPacketError(error)})")

    # -- transactions
    def ping(self, dxl_id: int) -> tuple[int, int]:
        """(model number, firmware version); the SDK's ping() drops the firmware byte, so the reply is parsed here."""
        device = f"dynamixel id {dxl_id}"
        tx = [0] * 10
        tx[4], tx[5], tx[6], tx[7] = dxl_id, 3, 0, dxl.INST_PING
        rx, comm, error = self._call(device, "pinging", self.packets.txRxPacket, tx)
        self._check(device, "ping", comm, error)
        return rx[9] | rx[10] << 8, rx[11]

    def scan(self) -> dict[int, tuple[int, int]]:
        """Every id that answers a broadcast ping: {id: (model number, firmware)}; takes about a second."""
        device = "dynamixel bus"
        found, comm = self._call(device, "scanning", self.packets.broadcastPing)
        if comm not in (dxl.COMM_SUCCESS, dxl.COMM_RX_TIMEOUT):
            self._check(device, "broadcast ping", comm)
        return {i: (m, fw) for i, (m, fw) in sorted(found.items())}

    def read_bytes(self, dxl_id: int, address: int, size: int) -> bytes:
        device = f"dynamixel id {dxl_id}"
        data, comm, error = self._call(device, f"reading address {address}", self.packets.readTxRx,
                                       dxl_id, address, size)
        self._check(device, f"reading {size} byte(s) at address {address}", comm, error)
        return bytes(data)

    def read(self, dxl_id: int, address: int, size: int, signed: bool = False) -> int:
        return int.from_bytes(self.read_bytes(dxl_id, address, size), "little", signed=signed)

    def write_bytes(self, dxl_id: int, address: int, data: bytes) -> None:
        device = f"dynamixel id {dxl_id}"
        comm, error = self._call(device, f"writing address {address}", self.packets.writeTxRx,
                                 dxl_id, address, len(data), list(data))
        self._check(device, f"writing {bytes(data).hex(' ')} at address {address}", comm, error)

    def write(self, dxl_id: int, address: int, size: int, value: int) -> None:
        """Write an integer; negative values are sent two's complement."""
        self.write_bytes(dxl_id, address, _encode(int(value), size))

    def sync_read(self, ids: Iterable[int], address: int, size: int, signed: bool = False) -> dict[int, int]:
        """One item from several ids in one instruction; the status error of each id is checked too."""
        ids = list(ids)
        device = f"dynamixel ids {','.join(map(str, ids))}"
        return self._call(device, f"sync-reading address {address}", self._sync_read, ids, address, size, signed)

    def _sync_read(self, handler: dxl.PortHandler, ids: list[int], address: int, size: int,
                   signed: bool) -> dict[int, int]:
        # GroupSyncRead discards each reply's error byte; syncReadTx + readRx keep it.
        what = f"sync read of {size} byte(s) at address {address}"
        comm = self.packets.syncReadTx(handler, address, size, ids, len(ids), False)
        self._check(f"dynamixel ids {','.join(map(str, ids))}", what, comm)
        out = {}
        for dxl_id in ids:
            data, comm, error = self.packets.readRx(handler, dxl_id, size)
            self._check(f"dynamixel id {dxl_id}", what, comm, error)
            out[dxl_id] = int.from_bytes(bytes(data), "little", signed=signed)
        return out

    def bulk_read(self, items: Mapping[int, tuple[int, int]]) -> dict[int, bytes]:
        """A different item from each id in one instruction: {id: (address, size)} -> {id: raw bytes}."""
        device = f"dynamixel ids {','.join(map(str, items))}"
        return self._call(device, "bulk-reading", self._bulk_read, dict(items))

    def _bulk_read(self, handler: dxl.PortHandler, items: dict[int, tuple[int, int]]) -> dict[int, bytes]:
        param = []
        for dxl_id, (address, size) in items.items():
            param += [dxl_id, *address.to_bytes(2, "little"), *size.to_bytes(2, "little")]
        comm = self.packets.bulkReadTx(handler, param, len(param), False)
        self._check(f"dynamixel ids {','.join(map(str, items))}", "bulk read", comm)
        out = {}
        for dxl_id, (address, size) in items.items():
            data, comm, error = self.packets.readRx(handler, dxl_id, size)
            self._check(f"dynamixel id {dxl_id}", f"bulk read of {size} byte(s) at address {address}", comm, error)
            out[dxl_id] = bytes(data)
        return out

    def sync_write(self, address: int, size: int, values: Mapping[int, int]) -> None:
        """One item to several ids in one broadcast instruction (no status reply, so no per-id check)."""
        device = f"dynamixel ids {','.join(map(str, values))}"
        group = None

        def send(handler: dxl.PortHandler) -> int:
            nonlocal group
            group = dxl.GroupSyncWrite(handler, self.packets, address, size)
            for dxl_id, value in values.items():
                group.addParam(dxl_id, list(_encode(int(value), size)))
            return group.txPacket()

        comm = self._call(device, f"sync-writing address {address}", send)
        self._check(device, f"sync write at address {address}", comm)

    def peer_mark(self, dxl_id: int) -> str:
        """" (suregrip-peer)" when the servo's Model Information (address 2) is a SureGrip peer's, else ""."""
        item = CONTROL_TABLE["model_information"]
        return " (suregrip-peer)" if self.read_bytes(dxl_id, item.address, item.size) == PEER_MODEL_INFORMATION else ""

    def read_item(self, dxl_id: int, name: str) -> int:
        item = CONTROL_TABLE[name]
        return self.read(dxl_id, item.address, item.size, item.signed)

    def write_item(self, dxl_id: int, name: str, value: int) -> None:
        item = CONTROL_TABLE[name]
        self.write(dxl_id, item.address, item.size, value)
