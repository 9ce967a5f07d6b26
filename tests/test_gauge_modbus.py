"""The Modbus gauge driver against a real pymodbus server (127.0.0.1 and a pty RTU bridge), byte for byte."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from suregrip.devices.interfaces import DeviceError, Gauge
from suregrip.devices.modbus_gauge import ModbusGauge
from suregrip.protocol import rig
from suregrip.sim.peers.load import Constant, PullCycle
from suregrip.sim.peers.modbus import Layout, ModbusPeer
from tests.waiting import wait_until

KGF_N = 9.80665
TIMEOUT_S = 0.2


class CountingLoad(Constant):
    """A dead weight that counts the tares it sees (the peer restarts its load on a tare write)."""

    restarts: int = 0

    def restart(self, now_s: float | None = None) -> None:
        self.restarts += 1


@pytest.fixture
def peers() -> Iterator[Callable[..., ModbusPeer]]:
    started: list[ModbusPeer] = []

    def make(*args: object, **kw: object) -> ModbusPeer:
        peer = ModbusPeer(*args, **kw).start()  # type: ignore[arg-type]
        started.append(peer)
        return peer

    yield make
    for peer in started:
        peer.stop()


@pytest.fixture
def gauges() -> Iterator[Callable[..., ModbusGauge]]:
    opened: list[ModbusGauge] = []

    def make(peer: ModbusPeer, **kw: object) -> ModbusGauge:
        where = {"transport": "rtu", "port": peer.port} if peer.transport == "rtu" else \
            {"transport": "tcp", "host": peer.host, "tcp_port": peer.tcp_port}
        gauge = ModbusGauge(**where, timeout_s=TIMEOUT_S, **kw)  # type: ignore[arg-type]
        opened.append(gauge)
        return gauge

    yield make
    for gauge in opened:
        gauge.close()


def crc16_modbus(frame: bytes) -> bytes:
    """CRC-16/MODBUS written out independently of pymodbus: reflected 0xA001, init 0xFFFF, low byte first."""
    crc = 0xFFFF
    for byte in frame:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc.to_bytes(2, "little")


def test_crc_reproduces_the_reference_frames() -> None:
    assert crc16_modbus(bytes.fromhex("01 03 00 00 00 02")) == bytes.fromhex("C4 0B")
    assert crc16_modbus(bytes.fromhex("07 03 04 42 C5 33 33")) == bytes.fromhex("CC 93")


# ---- values through TCP ----

def test_tcp_float32_big_endian_holding(peers, gauges) -> None:
    peer = peers("tcp", load=Constant(12.5))
    gauge = gauges(peer)
    assert isinstance(gauge, Gauge)
    reading = gauge.read()
    assert reading.force_N == pytest.approx(12.5)
    assert reading.t_s >= 0
    ident = gauge.identify()
    assert "tcp" in ident and peer.port in ident and "id 1" in ident and "HR 0-1 float32 big" in ident


@pytest.mark.parametrize("word_order", ["big", "little"])
def test_tcp_float32_word_order(peers, gauges, word_order) -> None:
    peer = peers("tcp", layout=Layout(word_order=word_order), load=Constant(-3.25))
    assert gauges(peer, word_order=word_order, tension_sign=-1).read().force_N == pytest.approx(3.25)
    other = "little" if word_order == "big" else "big"
    assert gauges(peer, word_order=other, tension_sign=-1).read().force_N != pytest.approx(3.25)


def test_input_registers_and_holding_registers_are_distinct(peers, gauges) -> None:
    peer = peers("tcp", layout=Layout(register_kind="input"), load=Constant(7.0))
    assert gauges(peer, register_kind="input").read().force_N == pytest.approx(7.0)
    with pytest.raises(DeviceError) as err:
        gauges(peer, register_kind="holding").read()
    assert "exception 2" in err.value.cause and "address/register_kind" in err.value.cause
    shared = peers("tcp", layout=Layout(register_kind="both"), load=Constant(7.0))   # one block answers FC03 and FC04
    assert gauges(shared, register_kind="holding").read().force_N == pytest.approx(7.0)
    assert gauges(shared, register_kind="input").read().force_N == pytest.approx(7.0)


def test_int32_counts_with_decimal_register(peers, gauges) -> None:
    peer = peers("tcp", layout=Layout(decimals=2, word_order="little"), load=Constant(123.45))
    gauge = gauges(peer, data_type="int32", address=2, decimals_address=4, word_order="little")
    assert gauge.read().force_N == pytest.approx(123.45)
    assert "decimals HR 4" in gauge.identify()


def test_int16_with_decimal_register(peers, gauges) -> None:
    peer = peers("tcp", layout=Layout(int16_address=5, decimals=1), load=Constant(-42.37))
    gauge = gauges(peer, data_type="int16", address=5, decimals_address=4)
    assert gauge.read().force_N == pytest.approx(-42.4)      # one decimal place, signed


def test_scale_and_kgf_become_newtons(peers, gauges) -> None:
    peer = peers("tcp", layout=Layout(unit="kgF", scale=0.01, tension_sign=-1), load=Constant(2.5 * KGF_N))
    # the transmitter publishes -250.0 (hundredths of a kgF, compression-positive)
    gauge = gauges(peer, unit="kgF", scale=0.01, tension_sign=-1)
    assert gauge.read().force_N == pytest.approx(2.5 * KGF_N, rel=1e-6)


def test_rig_file_fields_are_the_constructor_kwargs(peers) -> None:
    peer = peers("tcp", load=Constant(1.5))
    model = rig.ModbusGauge(driver="modbus", transport="tcp", host=peer.host, tcp_port=peer.tcp_port, timeout_s=0.3)
    with ModbusGauge(**model.model_dump(exclude={"driver"})) as gauge:
        assert gauge.read().force_N == pytest.approx(1.5)


# ---- zero, peak, stream ----

def test_tare_write_restarts_the_pull(peers, gauges) -> None:
    load = PullCycle(peak_N=12.0, rise_s=0.2, seed=3)
    peer = peers("tcp", load=load)
    gauge = gauges(peer, tare_address=10)
    wait_until(lambda: gauge.read().force_N < 1.0, "the power-on pull to be over")
    gauge.zero()
    assert peer.writes == [(10, [0xAA55])] and peer.tares == 1
    assert peer.register(10) == 0xAA55
    readings = list(gauge.stream(0.3, 100))
    assert readings[0].force_N < 2.0 < max(r.force_N for r in readings)   # a new pull began at the tare
    assert gauge.peak() == pytest.approx(max(r.force_N for r in readings))
    assert "tare 0xAA55 -> HR 10" in gauge.identify()


def test_tare_write_counts_in_the_load(peers, gauges) -> None:
    load = CountingLoad(4.0)
    peer = peers("tcp", load=load)
    gauges(peer, tare_address=10).zero()
    assert load.restarts == 1 and peer.register(10) == 0xAA55


def test_software_tare_and_peak(peers, gauges) -> None:
    load = Constant(3.0)
    peer = peers("tcp", load=load)
    gauge = gauges(peer)
    assert gauge.read().force_N == pytest.approx(3.0)
    gauge.zero()
    assert peer.writes == []
    assert gauge.peak() == 0.0
    load.value_N = 5.0
    assert gauge.read().force_N == pytest.approx(2.0)
    load.value_N = 4.0
    gauge.read()
    assert gauge.peak() == pytest.approx(2.0)
    assert "software tare" in gauge.identify()


def test_stream_never_outruns_the_rate_and_reports_what_it_reached(peers, gauges) -> None:
    """The k-th poll is never before k periods; achieved_rate_hz is what arrived (the figure: benchmarks/)."""
    gauge = gauges(peers("tcp", load=Constant(1.0)))
    readings = list(gauge.stream(0.3, 50))
    times = [r.t_s for r in readings]
    assert 1 <= len(readings) <= 0.3 * 50 + 1
    assert all(t >= k / 50 - 1e-9 for k, t in enumerate(times))
    assert times[0] >= 0 and all(b > a for a, b in zip(times, times[1:], strict=False)) and times[-1] <= 0.3
    if len(readings) > 1:
        assert gauge.achieved_rate_hz == pytest.approx((len(times) - 1) / times[-1])
    assert [r.force_N for r in readings] == pytest.approx([1.0] * len(readings))
    list(gauge.stream(0.1, 1e6))                               # far beyond the link: as fast as it goes
    assert gauge.achieved_rate_hz is None or 0 < gauge.achieved_rate_hz < 1e6


# ---- RTU on the pty bridge ----

def test_rtu_request_frame_is_byte_exact(peers, gauges) -> None:
    peer = peers("rtu", load=Constant(12.5))
    gauge = gauges(peer)
    assert gauge.read().force_N == pytest.approx(12.5)
    assert bytes(peer.bridge.from_driver) == bytes.fromhex("01 03 00 00 00 02 C4 0B")
    assert gauge.port == peer.port and "rtu" in gauge.identify()


def test_rtu_reply_frame_id7_is_byte_exact(peers, gauges) -> None:
    peer = peers("rtu", device_id=7, load=Constant(98.6))
    assert gauges(peer, device_id=7).read().force_N == pytest.approx(98.6, rel=1e-6)
    assert bytes(peer.bridge.from_driver) == bytes.fromhex("07 03 00 00 00 02 C4 6D")
    assert bytes(peer.bridge.to_driver) == bytes.fromhex("07 03 04 42 C5 33 33 CC 93")


def test_rtu_tare_frame(peers, gauges) -> None:
    peer = peers("rtu")
    gauges(peer, tare_address=10).zero()
    body = bytes.fromhex("01 06 00 0A AA 55")
    assert bytes(peer.bridge.from_driver) == body + crc16_modbus(body)
    assert peer.tares == 1


def test_rtu_unplug_then_replug(peers, gauges) -> None:
    peer = peers("rtu", load=Constant(2.0))
    gauge = gauges(peer)
    assert gauge.read().force_N == pytest.approx(2.0)
    peer.unplug()
    with pytest.raises(DeviceError) as err:
        gauge.read()
    assert err.value.device == "gauge modbus" and err.value.port == peer.port
    assert "connection lost" in err.value.cause or "no response" in err.value.cause
    peer.replug()
    assert gauge.read().force_N == pytest.approx(2.0)


def test_rtu_wrong_device_id_is_silence(peers, gauges) -> None:
    peer = peers("rtu")
    with pytest.raises(DeviceError) as err:
        gauges(peer, device_id=9).read()
    assert "no response from device id 9" in err.value.cause and "baudrate" in err.value.cause
    assert bytes(peer.bridge.to_driver) == b""                # the slave stayed silent: nothing came back


# ---- faults through TCP ----

def test_exception_2_wrong_address(peers, gauges) -> None:
    peer = peers("tcp")
    with pytest.raises(DeviceError) as err:
        gauges(peer, address=100).read()
    e = err.value
    assert e.device == "gauge modbus" and e.port == peer.port
    assert "exception 2" in e.cause and "illegal data address" in e.cause and "rig file" in e.cause
    assert str(e).startswith(f"gauge modbus on {peer.port}: ")


UNKNOWN_ID_ANSWERS = {        # what a real bus can answer for a device id nobody has, and the driver's line for it
    "silent": "no response from device id 2",
    4: "device id 2 got Modbus exception 4 (device failure",
    10: "device id 2 got Modbus exception 10 (gateway path unavailable",
    11: "device id 2 got Modbus exception 11 (gateway target failed to respond",
}


@pytest.mark.parametrize("transport", ["tcp", "rtu"])
@pytest.mark.parametrize("answer", list(UNKNOWN_ID_ANSWERS))
def test_unknown_device_id_names_the_id_and_the_port(peers, gauges, transport, answer) -> None:
    """Each answer a bus can give to a wrong id (silence, exception 4, gateway 10/11) is one DeviceError."""
    peer = peers(transport, unknown_id=answer)
    with pytest.raises(DeviceError) as err:
        gauges(peer, device_id=2).read()
    e = err.value
    assert e.device == "gauge modbus" and e.port == peer.port
    assert UNKNOWN_ID_ANSWERS[answer] in e.cause and "device_id" in e.cause
    assert str(e).startswith(f"gauge modbus on {peer.port}: ")
    if answer != "silent" and transport == "rtu":     # the exception frame on the wire: id 2, FC 0x83, the code
        body = bytes([2, 0x83, answer])
        assert bytes(peer.bridge.to_driver).endswith(body + crc16_modbus(body))
    assert peer.requests == 0                         # the right device id was never asked


def test_timeout_then_recovery(peers, gauges) -> None:
    peer = peers("tcp", load=Constant(6.0))
    gauge = gauges(peer)
    peer.silent = True
    with pytest.raises(DeviceError) as err:
        gauge.read()
    assert "no response" in err.value.cause and f"{TIMEOUT_S:g} s" in err.value.cause
    peer.silent = False
    assert gauge.read().force_N == pytest.approx(6.0)


def test_server_shut_down_mid_stream_then_reconnect(peers, gauges) -> None:
    peer = peers("tcp", load=Constant(8.0))
    gauge = gauges(peer)
    port = peer.port
    peer.shut_down_after(5)
    got = []
    with pytest.raises(DeviceError) as err:
        for reading in gauge.stream(3.0, 100):
            got.append(reading)
    assert len(got) == 5
    assert err.value.port == port and "connection lost" in err.value.cause
    with pytest.raises(DeviceError) as err:                   # still down: the lazy reconnect fails clearly
        gauge.read()
    assert "cannot connect" in err.value.cause and err.value.port == port
    peer.bring_up()
    assert peer.port == port
    assert gauge.read().force_N == pytest.approx(8.0)


def test_unreachable_at_construction() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    with pytest.raises(DeviceError) as err:
        ModbusGauge(transport="tcp", host="127.0.0.1", tcp_port=free, timeout_s=TIMEOUT_S)
    assert err.value.port == f"127.0.0.1:{free}" and "host/tcp_port" in err.value.cause
    with pytest.raises(DeviceError) as err:
        ModbusGauge(transport="rtu", port="/dev/nonexistent-rs485", timeout_s=TIMEOUT_S)
    assert err.value.port == "/dev/nonexistent-rs485" and "no such serial port" in err.value.cause
    with pytest.raises(DeviceError) as err:
        ModbusGauge(transport="tcp")
    assert "host" in err.value.cause


QUIET_SCRIPT = """
from suregrip.devices.interfaces import DeviceError
from suregrip.devices.modbus_gauge import ModbusGauge
from suregrip.sim.peers.modbus import ModbusPeer
with ModbusPeer("tcp", unknown_id=4) as peer:
    for kw in ({"device_id": 3}, {"address": 100}):
        try:
            ModbusGauge(transport="tcp", host=peer.host, tcp_port=peer.tcp_port, timeout_s=0.2, **kw).read()
        except DeviceError as exc:
            print(exc)
    peer.silent = True
    try:
        ModbusGauge(transport="tcp", host=peer.host, tcp_port=peer.tcp_port, timeout_s=0.1).read()
    except DeviceError as exc:
        print(exc)
"""


def test_pymodbus_stays_quiet() -> None:
    """Outside pytest's log capture: one line per fault on stdout, nothing from pymodbus on stderr."""
    done = subprocess.run([sys.executable, "-c", QUIET_SCRIPT], capture_output=True, text=True, timeout=30,
                          cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    lines = done.stdout.splitlines()
    assert len(lines) == 3 and all(line.startswith("gauge modbus on 127.0.0.1:") for line in lines)
    assert "exception 4" in lines[0] and "exception 2" in lines[1] and "no response" in lines[2]


def test_unknown_unit_is_a_device_error() -> None:
    with pytest.raises(DeviceError) as err:
        ModbusGauge(transport="tcp", host="127.0.0.1", unit="stone")
    assert "check unit in the rig file" in err.value.cause
