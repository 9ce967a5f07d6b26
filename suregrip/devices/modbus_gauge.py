"""Load-cell transmitters and weighing indicators over Modbus RTU or TCP, as a Gauge (pymodbus sync clients).

There is no universal register map (hardware.md A3), so every register, type and word order comes
from the rig file; faults become one DeviceError line that says what to check.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterator
from typing import Literal

from pymodbus.client import ModbusSerialClient, ModbusTcpClient
from pymodbus.exceptions import ConnectionException, ModbusException, ModbusIOException
from pymodbus.pdu import ExceptionResponse, ModbusPDU

from suregrip.devices.interfaces import DeviceError, GaugeReading
from suregrip.devices.serial_line import WRONG_PORT_HINT, not_a_serial_port
from suregrip.devices.units import newtons_per, tension_N
from suregrip.errors import SureGripError

DEVICE = "gauge modbus"
RETRIES = 1                    # one resend per request: a glitch on a long RS-485 line, not a dead device
MAX_DECIMALS = 6
N_REGISTERS = {"float32": 2, "int32": 2, "int16": 1}
log = logging.getLogger(__name__)

EXCEPTION_HINTS: dict[int, str] = {
    1: "illegal function: the device does not serve this read or write; check register_kind in the rig file",
    2: "illegal data address: check address/register_kind (and decimals_address, tare_address) in the rig file",
    3: "illegal data value: check data_type (register count) and tare_value in the rig file",
    4: "device failure: the transmitter reported a fault; pymodbus-based servers also answer 4 for a device id "
       "they do not have, so check device_id in the rig file",
    5: "acknowledge: the device is busy with a long command; try again",
    6: "device busy: try again",
    10: "gateway path unavailable: check the gateway's routing and device_id in the rig file",
    11: "gateway target failed to respond: check device_id in the rig file and the RS-485 wiring behind the gateway",
}


class ModbusGauge:
    """A force gauge read from one Modbus register value (float32, int32 or int16 with a decimal-point register).

    read() is one register read; zero() writes `tare_value` to `tare_address` when the rig file
    names one (the transmitter tares itself), else it tares in software: the current tension is
    remembered and subtracted from later readings. peak() is the largest tension read since zero().
    The decimal-point register (int types) is read on connecting and at each zero(), not per sample.
    A lost connection raises DeviceError and is reopened lazily on the next call.
    """

    def __init__(
        self,
        *,
        transport: Literal["rtu", "tcp"] = "rtu",
        port: str | None = None,
        host: str | None = None,
        tcp_port: int = 502,
        baudrate: int = 9600,
        parity: Literal["N", "E", "O"] = "N",
        stopbits: Literal[1, 2] = 1,
        device_id: int = 1,
        address: int = 0,
        register_kind: Literal["holding", "input"] = "holding",
        data_type: Literal["float32", "int32", "int16"] = "float32",
        word_order: Literal["big", "little"] = "big",
        decimals_address: int | None = None,
        scale: float = 1.0,
        unit: str = "N",
        tension_sign: Literal[-1, 1] = 1,
        tare_address: int | None = None,
        tare_value: int = 0xAA55,
        timeout_s: float = 1.0,
    ) -> None:
        _quiet_pymodbus()
        self.transport, self.device_id, self.address = transport, device_id, address
        self.register_kind, self.data_type, self.word_order = register_kind, data_type, word_order
        self.decimals_address, self.scale, self.unit, self.tension_sign = decimals_address, scale, unit, tension_sign
        self.tare_address, self.tare_value, self.timeout_s = tare_address, tare_value, timeout_s
        self.port = self._where(transport, port, host, tcp_port)
        self._check_config()
        self._client = self._make_client(transport, port, host, tcp_port, baudrate, parity, stopbits)
        self._connected = False
        self._decimals = 0
        self._offset_N = 0.0
        self._peak_N: float | None = None
        self._device_info: dict[str, str] | None = None
        self._t0_s = time.monotonic()
        self.achieved_rate_hz: float | None = None   # of the last stream()
        self._connect()

    # ---- the Gauge contract ----
    def identify(self) -> str:
        kind = "HR" if self.register_kind == "holding" else "IR"
        last = self.address + N_REGISTERS[self.data_type] - 1
        regs = f"{kind} {self.address}" + (f"-{last}" if last > self.address else "")
        value = f"{self.data_type} {self.word_order}-endian" if self.data_type != "int16" else "int16"
        parts = [f"modbus {self.transport} {self.port} id {self.device_id}: {regs} {value}"]
        if self.data_type != "float32" and self.decimals_address is not None:
            parts.append(f"decimals {kind} {self.decimals_address}")
        if self.scale != 1.0:
            parts.append(f"scale {self.scale:g}")
        parts.append(self.unit)
        parts.append(f"tare 0x{self.tare_value:04X} -> HR {self.tare_address}" if self.tare_address is not None
                     else "software tare")
        info = self.device_information()
        if info:
            parts.append("device " + " ".join(info[k] for k in ("VendorName", "ProductCode", "MajorMinorRevision")
                                              if info.get(k)))
        return ", ".join(parts)

    def device_information(self) -> dict[str, str]:
        """FC43 / MEI 14 basic identification (VendorName, ProductCode, MajorMinorRevision), asked once.

        Many transmitters do not implement it (exception 1) or stay silent: then {} and nothing fails.
        """
        if self._device_info is None:
            self._ensure_connected()
            info: dict[str, str] = {}
            try:
                response = self._client.read_device_information(read_code=1, object_id=0, device_id=self.device_id)
                if not isinstance(response, ExceptionResponse) and not response.isError():
                    names = {0: "VendorName", 1: "ProductCode", 2: "MajorMinorRevision"}
                    for key, value in (getattr(response, "information", None) or {}).items():
                        if key in names and isinstance(value, bytes):
                            info[names[key]] = value.decode("latin-1").strip()
            except (ModbusException, OSError):
                self.close()                  # a silent or lost device: the next call reconnects
            self._device_info = info
        return self._device_info

    def settings(self) -> dict:
        """What the driver knows of the transmitter's set-up, without asking it (FC43 objects once asked)."""
        return {"driver": "modbus", "transport": self.transport, "port": self.port, "device_id": self.device_id,
                "register_kind": self.register_kind, "address": self.address, "data_type": self.data_type,
                "word_order": self.word_order, "decimals": self._decimals, "scale": self.scale, "unit": self.unit,
                "tare_address": self.tare_address, "rate_hz": self.achieved_rate_hz,
                "model": (self._device_info or {}).get("ProductCode"), "timeout_s": self.timeout_s}

    def zero(self) -> None:
        """Tare: on the device when tare_address is set, else in software; resets the peak either way."""
        self._ensure_connected()
        self._decimals = self._read_decimals()
        tare_address = self.tare_address
        if tare_address is not None:
            self._check(self._call(lambda: self._client.write_register(
                tare_address, self.tare_value, device_id=self.device_id)), f"tare write to HR {tare_address}")
            self._offset_N = 0.0
        else:
            self._offset_N = 0.0
            self._offset_N = self._read_tension_N()
        self._peak_N = None

    def read(self) -> GaugeReading:
        t_s = time.monotonic() - self._t0_s
        return GaugeReading(t_s=t_s, force_N=self._read_tension_N())

    def stream(self, duration_s: float, rate_hz: float) -> Iterator[GaugeReading]:
        """Poll at rate_hz for duration_s (as fast as the link allows if slower); t_s from the start, monotonic.

        The rate reached is left in `achieved_rate_hz` (and logged when it falls short).
        """
        if rate_hz <= 0 or duration_s < 0:
            raise DeviceError(DEVICE, self.port, f"stream needs rate_hz > 0 and duration_s >= 0, "
                                                 f"got {rate_hz} Hz for {duration_s} s")
        period_s, start_s, n, last_s = 1.0 / rate_hz, time.monotonic(), 0, 0.0
        next_s = start_s
        try:
            while True:
                wait_s = next_s - time.monotonic()
                if wait_s > 0:
                    time.sleep(wait_s)
                t_s = time.monotonic() - start_s
                if t_s > duration_s:
                    break
                force_N = self._read_tension_N()
                n, last_s = n + 1, t_s
                yield GaugeReading(t_s=t_s, force_N=force_N)
                next_s = max(next_s + period_s, time.monotonic())   # behind: read at once, no burst to catch up
        finally:
            self.achieved_rate_hz = (n - 1) / last_s if n > 1 and last_s > 0 else None
        self._warn_if_slow(rate_hz)

    def peak(self) -> float:
        """Largest tension (N) read since zero(); 0.0 when nothing has been read yet."""
        return self._peak_N if self._peak_N is not None else 0.0

    def close(self) -> None:
        self._client.close()
        self._connected = False

    def __enter__(self) -> ModbusGauge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- connection ----
    @staticmethod
    def _where(transport: str, port: str | None, host: str | None, tcp_port: int) -> str:
        if transport == "tcp":
            if not host:
                raise DeviceError(DEVICE, None, "transport tcp needs host: set host (and tcp_port) in the rig file")
            return f"{host}:{tcp_port}"
        if transport == "rtu":
            if not port:
                raise DeviceError(DEVICE, None, "transport rtu needs port: set port (serial path or URL) in the rig "
                                                "file")
            return port
        raise DeviceError(DEVICE, None, f"transport must be rtu or tcp, not {transport!r}")

    def _check_config(self) -> None:
        if self.data_type not in N_REGISTERS:
            raise DeviceError(DEVICE, self.port, f"data_type must be float32, int32 or int16, not {self.data_type!r}")
        if self.register_kind not in ("holding", "input"):
            raise DeviceError(DEVICE, self.port, f"register_kind must be holding or input, not {self.register_kind!r}")
        try:
            newtons_per(self.unit)      # an unknown unit fails here, before any I/O
        except SureGripError as exc:
            raise DeviceError(DEVICE, self.port, f"{exc}: check unit in the rig file") from None

    def _make_client(self, transport: str, port: str | None, host: str | None, tcp_port: int,
                     baudrate: int, parity: str, stopbits: int) -> ModbusSerialClient | ModbusTcpClient:
        if transport == "tcp":
            return ModbusTcpClient(host or "", port=tcp_port, timeout=self.timeout_s, retries=RETRIES)
        return ModbusSerialClient(port or "", baudrate=baudrate, parity=parity, stopbits=stopbits, bytesize=8,
                                  timeout=self.timeout_s, retries=RETRIES)

    def _connect(self) -> None:
        if not self._client.connect():
            self._client.close()
            raise DeviceError(DEVICE, self.port, self._unreachable())
        self._connected = True
        try:
            self._decimals = self._read_decimals()
        except DeviceError:
            self.close()
            raise

    def _unreachable(self) -> str:
        if self.transport == "tcp":
            return ("cannot connect (refused or timed out): check that the transmitter or gateway is powered and on "
                    "the network, and host/tcp_port in the rig file")
        if "://" not in self.port and not os.path.exists(self.port):
            return "no such serial port: check the USB-RS485 adapter is plugged in and port in the rig file"
        wrong = not_a_serial_port(self.port)
        if wrong:
            return f"cannot open the serial port: {wrong}; {WRONG_PORT_HINT}"
        return ("cannot open the serial port: check it is not held by another program and that you may open it "
                "(dialout group)")

    def _ensure_connected(self) -> None:
        if not self._connected:
            self._connect()

    def _lost(self, what: str) -> DeviceError:
        """Drop the connection (reopened on the next call) and describe why."""
        self.close()
        return DeviceError(DEVICE, self.port, what)

    # ---- requests ----
    def _call(self, request: Callable[[], ModbusPDU]) -> ModbusPDU:
        """Run one client request; connection and timeout faults become DeviceError."""
        try:
            return request()
        except ConnectionException:
            raise self._lost("connection lost (device powered off, cable pulled or server shut down); "
                             "check the link; the next call reconnects") from None
        except ModbusIOException as exc:
            raise self._lost(self._io_cause(exc)) from None
        except (ModbusException, OSError) as exc:
            raise self._lost(f"communication error: {exc}") from None

    def _io_cause(self, exc: ModbusIOException) -> str:
        text = str(exc)
        if "device id" in text:
            return f"answered for another device id ({text.split('ERROR: ')[-1]}): check device_id in the rig file"
        line = ("check device_id, baudrate, parity and stopbits in the rig file, the RS-485 wiring (A/B) and power"
                if self.transport == "rtu" else "check device_id (unit id) in the rig file and that the device is up")
        return (f"no response from device id {self.device_id} within {self.timeout_s:g} s "
                f"({RETRIES + 1} tries): {line}")

    def _check(self, response: ModbusPDU, what: str) -> ModbusPDU:
        if isinstance(response, ExceptionResponse) or response.isError():
            code = int(getattr(response, "exception_code", 0))
            hint = EXCEPTION_HINTS.get(code, "check the device manual for this code")
            raise DeviceError(DEVICE, self.port, f"{what} of device id {self.device_id} got Modbus exception "
                                                 f"{code} ({hint})")
        return response

    def _read_registers(self, address: int, count: int, kind: str) -> list[int]:
        read = self._client.read_holding_registers if kind == "holding" else self._client.read_input_registers
        what = f"read of {'HR' if kind == 'holding' else 'IR'} {address}" + (f"-{address + count - 1}" if count > 1
                                                                              else "")
        response = self._check(self._call(lambda: read(address, count=count, device_id=self.device_id)), what)
        registers = list(response.registers)
        if len(registers) != count:
            raise self._lost(f"{what} returned {len(registers)} registers instead of {count}")
        return registers

    def _read_decimals(self) -> int:
        if self.data_type == "float32" or self.decimals_address is None:
            return 0
        (decimals,) = self._read_registers(self.decimals_address, 1, self.register_kind)
        if decimals > MAX_DECIMALS:
            raise DeviceError(DEVICE, self.port, f"decimal-point register {self.decimals_address} holds {decimals}, "
                                                 f"expected 0-{MAX_DECIMALS}: check decimals_address in the rig file")
        return decimals

    def _read_value(self) -> float:
        """The scaled value in the gauge's unit, from one register read."""
        self._ensure_connected()
        registers = self._read_registers(self.address, N_REGISTERS[self.data_type], self.register_kind)
        data_type = getattr(self._client.DATATYPE, self.data_type.upper())
        raw = self._client.convert_from_registers(registers, data_type, word_order=self.word_order)
        value = float(raw)  # type: ignore[arg-type]
        if self.data_type != "float32":
            value /= 10**self._decimals
        return value * self.scale

    def _read_tension_N(self) -> float:
        force_N = tension_N(self._read_value(), self.unit, self.tension_sign) - self._offset_N
        if self._peak_N is None or force_N > self._peak_N:
            self._peak_N = force_N
        return force_N

    def _warn_if_slow(self, rate_hz: float) -> None:
        achieved_hz = self.achieved_rate_hz
        if achieved_hz is not None and achieved_hz < 0.9 * rate_hz:
            log.warning("%s on %s: asked %.0f Hz, the link gave %.0f Hz", DEVICE, self.port, rate_hz, achieved_hz)


def _quiet_pymodbus() -> None:
    """pymodbus logs (and prints tracebacks for) faults this driver reports itself as one DeviceError line.

    Silenced unless someone chose a level for the "pymodbus" logger (e.g. to debug frames).
    """
    logger = logging.getLogger("pymodbus")
    if logger.level == logging.NOTSET:
        logger.setLevel(logging.CRITICAL)
