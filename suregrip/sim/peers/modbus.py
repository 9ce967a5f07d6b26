"""A Modbus load-cell transmitter for tests and demos: a real pymodbus server on 127.0.0.1 or on a pty bridge.

The driver talks to it through the real pymodbus client, so frames, CRCs, exception responses and
timeouts are the library's own; the registers follow hardware.md A3's suggested simulator default.

Identity: the vendor maps of A3 have no common identity register; Modbus itself has Read Device
Identification (FC43 / MEI type 14, Modbus Application Protocol Specification V1.1b3 §6.21), whose basic
objects VendorName, ProductCode and MajorMinorRevision are free ASCII. The peer answers it (pymodbus's
server does) with ProductCode `suregrip-peer` (ASSUMED: no real transmitter's product code is that);
many real transmitters do not implement FC43 and answer exception 1, which the driver accepts.
"""

from __future__ import annotations

import asyncio
import logging
import os
import select
import threading
import time
from collections.abc import Coroutine
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, TypeVar

from pymodbus import FramerType, ModbusDeviceIdentification
from pymodbus.client.mixin import ModbusClientMixin
from pymodbus.constants import ExcCodes
from pymodbus.pdu import ExceptionResponse, ModbusPDU
from pymodbus.server import ModbusSerialServer, ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice

from suregrip.devices.units import newtons_per
from suregrip.sim.peers.load import PullCycle
from suregrip.sim.peers.pty_link import PtyLink

_DT = ModbusClientMixin.DATATYPE
T = TypeVar("T")
READ_FCS = {3: "holding", 4: "input"}
PEER_PRODUCT_CODE = "suregrip-peer"          # the FC43 ProductCode: the identity token of every SureGrip peer
WRITE_FCS = {6, 16}


class Load(Protocol):
    def restart(self, now_s: float | None = None) -> None: ...
    def force_N(self, now_s: float | None = None) -> float: ...


@dataclass(frozen=True)
class Layout:
    """Register map of the emulated transmitter (0-based wire addresses; None leaves a register out).

    Default = hardware.md A3 "suggested simulator default": 0-1 float32, 2-3 int32 counts
    (value × 10^decimals), 4 decimal places, FC06 of 0xAA55 to HR 10 tares.
    """

    float32_address: int | None = 0
    int32_address: int | None = 2
    decimals_address: int | None = 4
    int16_address: int | None = None    # e.g. 5: a generic transmitter's int16 value (same decimals)
    decimals: int = 2
    tare_address: int | None = 10       # always a holding register
    tare_value: int = 0xAA55
    register_kind: Literal["holding", "input", "both"] = "holding"  # where the value registers live
    word_order: Literal["big", "little"] = "big"                    # of float32 / int32
    unit: str = "N"                     # unit of the published value
    scale: float = 1.0                  # published value = force in unit / scale
    tension_sign: int = 1               # sign the transmitter gives tension

    def value_registers(self, force_N: float) -> dict[int, list[int]]:
        """The registers (address → words) that publish a force given in newtons of tension."""
        value = force_N / newtons_per(self.unit) / self.scale * (1 if self.tension_sign > 0 else -1)
        counts = round(value * 10**self.decimals)
        regs: dict[int, list[int]] = {}
        if self.float32_address is not None:
            regs[self.float32_address] = _to_regs(value, _DT.FLOAT32, self.word_order)
        if self.int32_address is not None:
            regs[self.int32_address] = _to_regs(_clip(counts, 31), _DT.INT32, self.word_order)
        if self.int16_address is not None:
            regs[self.int16_address] = _to_regs(_clip(counts, 15), _DT.INT16, "big")
        if self.decimals_address is not None:
            regs[self.decimals_address] = [self.decimals]
        return regs


def _to_regs(value: float, data_type: ModbusClientMixin.DATATYPE, word_order: Literal["big", "little"]) -> list[int]:
    return ModbusClientMixin.convert_to_registers(value, data_type, word_order=word_order)


def _clip(counts: int, bits: int) -> int:
    """Saturate as a transmitter does at the end of its range."""
    return max(-(2**bits), min(2**bits - 1, counts))


class PtyBridge:
    """Two pty pairs joined by a relay thread (socat PTY,PTY): the server opens `server_path`, the driver `path`.

    The driver's side is a PtyLink behind a stable symlink, so `unplug()` / `replug()` pull the
    cable; `from_driver` / `to_driver` record every byte relayed, for byte-exact assertions.
    """

    def __init__(self, name: str = "modbus-gauge", directory: str | Path | None = None) -> None:
        self._own_dir = directory is None
        self.driver = PtyLink(name, directory)
        self.server = PtyLink(name + ".server", Path(self.driver.path).parent)
        self.from_driver = bytearray()
        self.to_driver = bytearray()
        self.server_listening = True     # False: bytes from the driver are lost (a powered-down device)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._relay, name=f"{name}-bridge", daemon=True)
        self._thread.start()

    @property
    def path(self) -> str:
        return self.driver.path

    @property
    def server_path(self) -> str:
        return self.server.path

    def unplug(self) -> None:
        self.driver.unplug()

    def replug(self) -> None:
        self.driver.replug()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.driver.close()
        self.server.close()
        if self._own_dir:
            try:
                os.rmdir(Path(self.driver.path).parent)
            except OSError:
                pass

    def _relay(self) -> None:
        while not self._stop.is_set():
            fds = [link.master for link in (self.driver, self.server) if link.plugged and link.master >= 0]
            try:
                ready, _, _ = select.select(fds, [], [], 0.01) if fds else ([], [], [])
            except (OSError, ValueError):   # an fd closed under us by unplug()
                continue
            if not fds:
                time.sleep(0.01)
            for fd in ready:
                self._forward(fd)

    def _forward(self, fd: int) -> None:
        try:
            data = os.read(fd, 4096)
        except (BlockingIOError, OSError):
            return
        if fd == self.driver.master:
            self.from_driver += data
            if self.server_listening:
                self.server.write(data)
        elif fd == self.server.master:
            self.to_driver += data
            self.driver.write(data)


class ModbusPeer:
    """A load-cell transmitter answering Modbus TCP on 127.0.0.1 or Modbus RTU on a pty bridge.

    Registers follow `layout`; the value registers are refreshed from `load.force_N(now)` on every
    read request, and an FC06/FC16 write of layout.tare_value to layout.tare_address restarts the
    load (a new pull). Fault switches: `silent` (stop answering → client timeout),
    `shut_down()` / `bring_up()` (server off and back on the same port), `shut_down_after(n)`
    (mid-stream), and for RTU `unplug()` / `replug()` (cable pulled).
    `unknown_id` says how the peer treats a request for a device id it is not, whatever the
    pymodbus server's own version would do (3.16.1 answers exception 4, 3.16.3 exception 11):
    "silent" is an RS-485 slave ignoring a frame not addressed to it (Modbus over Serial Line
    V1.02 §2.2); 4 is a pymodbus-based device's "device failure"; 10 and 11 are a TCP gateway's
    "path unavailable" and "target device failed to respond" (Modbus Application Protocol
    V1.1b3 §7). The peer answers these itself, so the driver's contract is tested, not pymodbus's.
    """

    def __init__(
        self,
        transport: Literal["tcp", "rtu"] = "tcp",
        device_id: int = 1,
        layout: Layout | None = None,
        load: Load | None = None,
        *,
        unknown_id: Literal["silent", 4, 10, 11] = "silent",
        baudrate: int = 9600,
        tcp_port: int = 0,
        directory: str | Path | None = None,
    ) -> None:
        _quiet_pymodbus()
        self.transport = transport
        self.device_id = device_id
        self.layout = layout or Layout()
        self.load: Load = load if load is not None else PullCycle()
        self.unknown_id = unknown_id
        self.baudrate = baudrate
        self.host: str | None = "127.0.0.1" if transport == "tcp" else None
        self.tcp_port: int | None = tcp_port if transport == "tcp" else None
        self.silent = False
        self.requests = 0                                 # requests answered or ignored for our id
        self.writes: list[tuple[int, list[int]]] = []     # (address, values) of every write request
        self.tares = 0
        self._directory = directory
        self._bridge: PtyBridge | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._server: ModbusTcpServer | ModbusSerialServer | None = None
        self._down_after: int | None = None
        self._foreign: dict[int, int] = {}                # transaction id -> device id asked for, to refuse

    # ---- where the driver connects ----
    @property
    def port(self) -> str:
        """RTU: the pty symlink path; TCP: "127.0.0.1:PORT"."""
        if self.transport == "rtu":
            if self._bridge is None:
                raise RuntimeError("ModbusPeer.port: start() the peer first")
            return self._bridge.path
        return f"{self.host}:{self.tcp_port}"

    @property
    def bridge(self) -> PtyBridge:
        """The RTU pty bridge (bytes relayed both ways)."""
        if self._bridge is None:
            raise RuntimeError("ModbusPeer.bridge: RTU only, after start()")
        return self._bridge

    # ---- lifecycle ----
    def start(self) -> ModbusPeer:
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="modbus-peer", daemon=True)
        self._thread.start()
        if self.transport == "rtu" and self._bridge is None:
            self._bridge = PtyBridge(directory=self._directory)
        self.bring_up()
        return self

    def stop(self) -> None:
        if self._loop is not None:
            self.shut_down()
            self._loop.call_soon_threadsafe(self._loop.stop)
            if self._thread is not None:
                self._thread.join(timeout=2.0)
            self._loop.close()
            self._loop = None
        if self._bridge is not None:
            self._bridge.close()
            self._bridge = None

    def __enter__(self) -> ModbusPeer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def bring_up(self) -> None:
        """Start (or restart) the pymodbus server, on the same TCP port or pty as before."""
        if self._server is None:
            self._run(self._serve())
            if self._bridge is not None:
                self._bridge.server_listening = True

    def shut_down(self) -> None:
        """Stop the server: TCP connections close; an RTU line goes silent (the device lost power)."""
        self._down_after = None
        if self._bridge is not None:
            self._bridge.server_listening = False
        if self._server is not None:
            server, self._server = self._server, None
            self._run(server.shutdown())

    def shut_down_after(self, n_requests: int) -> None:
        """Answer n more requests, then shut down (for a fault in the middle of a stream)."""
        self._down_after = self.requests + n_requests

    def unplug(self) -> None:
        self.bridge.unplug()

    def replug(self) -> None:
        self.bridge.replug()

    # ---- inspection ----
    def register(self, address: int, kind: Literal["holding", "input"] = "holding") -> int:
        """Current value of one register, read inside the server."""
        if self._server is None:
            raise RuntimeError("ModbusPeer.register: the server is down")
        values = self._run(self._server.async_getValues(self.device_id, 3 if kind == "holding" else 4, address, 1))
        return int(values[0])

    # ---- internals ----
    def _run(self, coro: Coroutine[Any, Any, T]) -> T:
        if self._loop is None:
            raise RuntimeError("ModbusPeer: start() the peer first")
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(timeout=5.0)

    async def _serve(self) -> None:
        device = SimDevice(id=self.device_id, simdata=self._simdata(), action=self._on_access)
        if self.transport == "tcp":
            server: ModbusTcpServer | ModbusSerialServer = ModbusTcpServer(
                device, address=("127.0.0.1", self.tcp_port or 0), trace_pdu=self._trace_pdu,
                identity=self._identity())
        else:
            server = ModbusSerialServer(device, framer=FramerType.RTU, port=self.bridge.server_path,
                                        baudrate=self.baudrate, trace_pdu=self._trace_pdu,
                                        identity=self._identity())
        await server.serve_forever(background=True)
        if self.transport == "tcp" and not self.tcp_port:
            self.tcp_port = server.transport.sockets[0].getsockname()[1]
        self._server = server

    @staticmethod
    def _identity() -> ModbusDeviceIdentification:
        """FC43 / MEI 14 basic objects (Modbus Application Protocol V1.1b3 §6.21); the token in ProductCode.

        pymodbus keeps one identity per process (its control block is a singleton), so every peer has it.
        """
        return ModbusDeviceIdentification(info_name={
            "VendorName": "SureGrip Lab", "ProductCode": PEER_PRODUCT_CODE, "MajorMinorRevision": "1.0",
            "ProductName": "simulated Modbus load-cell transmitter", "ModelName": "suregrip-peer load cell"})

    def _simdata(self) -> list[SimData] | tuple[list[SimData], list[SimData], list[SimData], list[SimData]]:
        value = [SimData(address=a, count=len(r), values=0, datatype=DataType.REGISTERS, readonly=True)
                 for a, r in self.layout.value_registers(0.0).items()]
        tare = []
        if self.layout.tare_address is not None:
            tare = [SimData(address=self.layout.tare_address, values=0, datatype=DataType.REGISTERS)]
        if self.layout.register_kind == "both":
            return value + tare
        bits = [SimData(address=0, values=False, datatype=DataType.BITS)]
        if self.layout.register_kind == "holding":
            return bits, bits, value + tare, [SimData(address=1000, values=0, datatype=DataType.REGISTERS)]
        return bits, bits, tare or [SimData(address=1000, values=0, datatype=DataType.REGISTERS)], value

    def _trace_pdu(self, sending: bool, pdu: ModbusPDU) -> ModbusPDU | None:
        """Drop requests the device would not answer; returning None means no response."""
        if sending:
            if pdu.transaction_id in self._foreign:
                asked = self._foreign.pop(pdu.transaction_id)
                return ExceptionResponse(pdu.function_code & 0x7F, int(self.unknown_id), asked, pdu.transaction_id)
            return pdu
        if pdu.dev_id != self.device_id:
            if self.unknown_id == "silent" or self.silent:
                return None
            # served as our own request so that the server surely answers; the answer becomes the exception
            self._foreign[pdu.transaction_id] = pdu.dev_id
            pdu.dev_id = self.device_id
            return pdu
        self.requests += 1
        if self._down_after is not None and self.requests > self._down_after:
            self._down_after = None
            asyncio.get_running_loop().call_soon(lambda: asyncio.ensure_future(self._async_shut_down()))
            return None
        return None if self.silent else pdu

    async def _async_shut_down(self) -> None:
        if self._bridge is not None:
            self._bridge.server_listening = False
        if self._server is not None:
            server, self._server = self._server, None
            await server.shutdown()

    async def _on_access(self, fc: int, start: int, address: int, count: int, registers: list[int],
                         values: list[int] | list[bool] | None) -> ExcCodes | None:
        """SimDevice action: fresh value registers on reads, tare on the tare write."""
        if fc in READ_FCS:
            if self.layout.register_kind in ("both", READ_FCS[fc]):
                self._publish(start, registers)
        elif fc in WRITE_FCS and values is not None:
            self._on_write(address, [int(v) for v in values])
        return None

    def _publish(self, start: int, registers: list[int]) -> None:
        for addr, words in self.layout.value_registers(self.load.force_N(time.monotonic())).items():
            offset = addr - start
            if 0 <= offset and offset + len(words) <= len(registers):
                registers[offset:offset + len(words)] = words

    def _on_write(self, address: int, values: list[int]) -> None:
        self.writes.append((address, values))
        tare = self.layout.tare_address
        if tare is not None and address <= tare < address + len(values):
            if values[tare - address] == self.layout.tare_value:
                self.tares += 1
                self.load.restart()


def _quiet_pymodbus() -> None:
    """pymodbus logs errors (and tracebacks) for conditions the harness reports itself; keep them off stderr."""
    logger = logging.getLogger("pymodbus")
    if logger.level == logging.NOTSET:
        logger.setLevel(logging.CRITICAL)


__all__ = ["Layout", "ModbusPeer", "PtyBridge"]
