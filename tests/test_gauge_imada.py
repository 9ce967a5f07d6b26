"""IMADA driver (DS2 / DST `D`, ZT `XAR` / `XAG`) against its peer on a pty, through real pyserial, with every fault."""

from __future__ import annotations

import threading
import time

import pytest
import serial

from suregrip.devices.imada import ImadaGauge, parse_d, parse_xfc, parse_zt
from suregrip.devices.interfaces import DeviceError, Gauge
from suregrip.sim.peers.imada import ImadaPeer
from suregrip.sim.peers.load import Constant, PullCycle

TIMEOUT_S = 0.5
LBF_N = 4.4482216152605


@pytest.fixture
def dst():
    with ImadaPeer("dst", load=Constant(12.34)) as p:
        yield p


@pytest.fixture
def zt():
    with ImadaPeer("zt", load=Constant(12.34)) as p:
        yield p


def ask(port: serial.Serial, command: bytes) -> bytes:
    port.reset_input_buffer()
    port.write(command)
    return port.read_until(b"\r")


# --- the peers speak the IMADA bytes -------------------------------------------------------------------


def test_dst_and_ds2_peers_byte_exact(dst):
    with serial.Serial(dst.port, 19200, timeout=0.5) as port:
        port.write(b"D\r")
        assert port.read_until(b"\r") == b"Gauge Started.\r"         # first reply after connecting
        assert port.read_until(b"\r") == b"-12.34NTO\r"
        assert ask(port, b"Z\r") == b"R\r"
        assert ask(port, b"O\r") == b"R\r"
        assert ask(port, b"D\r") == b"-2.77OTO\r"
        assert ask(port, b"K\r") == b"R\r"
        assert ask(port, b"D\r") == b"-1.26KTO\r"
        assert ask(port, b"N\rE\r") == b"R\r"
        assert port.read_until(b"\r") == b"E99990000\r"
        assert ask(port, b"XYZ\r") == b"E\r"
    with ImadaPeer("ds2", load=Constant(-3.5)) as ds2, serial.Serial(ds2.port, 19200, timeout=0.5) as port:
        assert ask(port, b"D\r") == b"+3.50NT\r"                       # compression positive, no judgement


def test_zt_peer_byte_exact(zt):
    with serial.Serial(zt.port, 19200, timeout=0.5) as port:
        assert ask(port, b"XAR\r") == b"r-12.34,T,O,0000\r"
        assert ask(port, b"XFC\r") == b"XFC020811010710\r"
        assert ask(port, b"D\r") == b"E\r"
        zt.unit = "lbf"
        assert ask(port, b"XAR\r") == b"r-02.77,T,O,0002\r"
        port.write(b"XAG\r")
        t0 = time.monotonic()
        data = bytearray()
        while time.monotonic() - t0 < 0.3:
            data += port.read(max(1, port.in_waiting))
        port.write(b"XAS\r")
        time.sleep(0.05)
        assert data.count(b"\r") == pytest.approx(600, rel=0.2)
        assert set(bytes(data).split(b"\r")[:-1]) == {b"r-02.77,T,O,0002"}


# --- DS2 / DST driver ----------------------------------------------------------------------------------


def test_dst_connect_discards_banner_and_reads(dst):
    gauge = ImadaGauge(dst.port, series="dst", timeout_s=TIMEOUT_S)
    try:
        assert isinstance(gauge, Gauge)
        assert bytes(dst.received) == b"D\r"
        assert gauge.garbage_lines == 0                       # the banner is not garbage
        reading = gauge.read()
        assert reading.force_N == pytest.approx(12.34)
        assert gauge.identify() == f"IMADA DST gauge on {dst.port} (unit N, track mode)"
    finally:
        gauge.close()


@pytest.mark.parametrize(("letter", "factor"), [("O", LBF_N), ("K", 9.80665), ("N", 1.0)])
def test_units_converted_to_positive_tension_N(dst, letter, factor):
    dst.unit = letter
    dst.load = Constant(10.0 * factor)                  # shows -10.00 in the gauge's unit
    gauge = ImadaGauge(dst.port, series="dst", timeout_s=TIMEOUT_S)
    assert gauge.read().force_N == pytest.approx(10.0 * factor)
    gauge.close()


def test_small_units_read_k_as_gf_and_o_as_ozf():
    with ImadaPeer("ds2", load=Constant(0.5 * 0.27801385095378125), unit="O", small_units=True) as peer:
        gauge = ImadaGauge(peer.port, series="ds2", timeout_s=TIMEOUT_S, small_units=True)
        assert gauge.read().force_N == pytest.approx(0.5 * 0.27801385095378125)
        assert gauge.unit == "ozf"
        gauge.close()


def test_ds2_without_judgement_and_tension_sign_plus():
    with ImadaPeer("ds2", load=Constant(-2.0)) as peer:
        gauge = ImadaGauge(peer.port, series="ds2", timeout_s=TIMEOUT_S, tension_sign=1)
        assert gauge.read().force_N == pytest.approx(2.0)      # "+2.00NT" read as tension
        gauge.close()


def test_zero_and_peak_since_zero():
    load = PullCycle(peak_N=20.0, scatter=0.0, rise_s=0.25, rest_N=0.5, noise_N=0.0)
    with ImadaPeer("dst", load=load) as peer:
        gauge = ImadaGauge(peer.port, series="dst", timeout_s=TIMEOUT_S)
        gauge.zero()
        assert bytes(peer.received).endswith(b"Z\r")
        readings = list(gauge.stream(0.4, 100))                # polls D
        top = max(r.force_N for r in readings)
        assert top > 12.0
        assert gauge.peak() == pytest.approx(top)               # the driver's own peak since zero()
        gauge.zero()                                           # a new pull starts from zero
        assert gauge.peak() < 5.0
        gauge.close()


def test_refused_command_is_a_device_error(dst):
    gauge = ImadaGauge(dst.port, series="dst", timeout_s=TIMEOUT_S)
    dst.refuse_reads = True
    with pytest.raises(DeviceError, match="refused D") as err:
        gauge.read()
    assert dst.port in str(err.value) and "IMADA DST" in str(err.value)
    dst.refuse_reads = False
    gauge.close()


def test_overload_judgement_e(dst):
    gauge = ImadaGauge(dst.port, series="dst", timeout_s=TIMEOUT_S)
    dst.overload_above_N = 10.0
    with pytest.raises(DeviceError, match="overload"):
        gauge.read()
    dst.overload_above_N = None
    assert gauge.read().force_N == pytest.approx(12.34)
    gauge.close()


def test_garbage_and_partial_lines():
    with ImadaPeer("dst", load=Constant(1.5), garbage_every=2, split_replies=True) as peer:
        gauge = ImadaGauge(peer.port, series="dst", timeout_s=TIMEOUT_S)
        assert [gauge.read().force_N for _ in range(4)] == pytest.approx([1.5] * 4)
        assert gauge.garbage_lines >= 2
        gauge.close()


def test_silent_gauge_times_out(dst):
    gauge = ImadaGauge(dst.port, series="dst", timeout_s=0.2)
    dst.mute = True
    with pytest.raises(DeviceError, match=r"no reply to D within timeout_s \(0.2 s\)"):
        gauge.read()
    dst.mute = False
    assert gauge.read().force_N == pytest.approx(12.34)
    gauge.close()


def test_missing_port():
    with pytest.raises(DeviceError, match=r"IMADA DST gauge on /tmp/no-such-dir/ttyUSB3: .*ls /dev/serial/by-id"):
        ImadaGauge("/tmp/no-such-dir/ttyUSB3", timeout_s=TIMEOUT_S)


# --- ZT driver -----------------------------------------------------------------------------------------


def test_zt_connect_read_and_units(zt):
    gauge = ImadaGauge(zt.port, series="zt", timeout_s=TIMEOUT_S)
    try:
        assert bytes(zt.received) == b"XAS\rXFC\r"
        assert gauge.zt_units == ["N", "kgf", "lbf", "mN", "gf", "ozf"]
        assert gauge.read().force_N == pytest.approx(12.34)
        zt.unit = "lbf"
        zt.load = Constant(10.0 * LBF_N)
        assert gauge.read().force_N == pytest.approx(10.0 * LBF_N)       # "r-10.00,T,O,0002"
        assert gauge.unit == "lbf"
        gauge.zero()
        assert bytes(zt.received).endswith(b"XFZ\rXAR\r")
    finally:
        gauge.close()


def test_zt_stream_2000hz_and_stop_on_break(zt):
    gauge = ImadaGauge(zt.port, series="zt", timeout_s=TIMEOUT_S)
    readings = list(gauge.stream(0.3, 2000))
    assert bytes(zt.received).endswith(b"XAG\rXAS\r") and zt.stream_cmd is None
    assert len(readings) == pytest.approx(600, rel=0.2)
    times = [r.t_s for r in readings]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert {r.force_N for r in readings} == {12.34}
    for i, _ in enumerate(gauge.stream(10.0, 100)):
        if i == 50:
            break
    assert bytes(zt.received).endswith(b"XAG\rXAS\r") and zt.stream_cmd is None
    assert gauge.read().force_N == pytest.approx(12.34)
    gauge.close()


def test_zt_slow_stream_uses_xag_lowercase(zt):
    gauge = ImadaGauge(zt.port, series="zt", timeout_s=TIMEOUT_S)
    readings = list(gauge.stream(0.25, 5))
    assert bytes(zt.received).endswith(b"XAg\rXAS\r")
    assert len(readings) == pytest.approx(3, abs=1)
    gauge.close()


def test_zt_stream_garbage_and_overload():
    with ImadaPeer("zt", load=Constant(2.0), garbage_every=5) as peer:
        gauge = ImadaGauge(peer.port, series="zt", timeout_s=TIMEOUT_S)
        readings = list(gauge.stream(0.2, 2000))
        assert {r.force_N for r in readings} == {2.0}
        assert gauge.garbage_lines >= len(readings) // 5 - 2
        peer.overload_above_N = 1.0
        with pytest.raises(DeviceError, match="overload"):
            list(gauge.stream(1.0, 2000))
        assert bytes(peer.received).endswith(b"XAG\rXAS\r")
        gauge.close()


def test_zt_unplug_mid_stream_then_replug(zt):
    gauge = ImadaGauge(zt.port, series="zt", timeout_s=TIMEOUT_S)
    got = []
    timer = threading.Timer(0.2, zt.link.unplug)
    timer.start()
    with pytest.raises(DeviceError) as err:
        for reading in gauge.stream(5.0, 2000):
            got.append(reading)
    timer.join()
    message = str(err.value)
    assert "IMADA ZT" in message and zt.port in message and "disconnected" in message
    assert len(got) > 100
    zt.link.replug()
    mark = len(zt.received)
    assert gauge.read().force_N == pytest.approx(12.34)
    assert bytes(zt.received[mark:]) == b"XAS\rXFC\rXAR\r"
    gauge.close()


def test_dst_unplug_then_replug_banner_again(dst):
    gauge = ImadaGauge(dst.port, series="dst", timeout_s=TIMEOUT_S)
    dst.link.unplug()
    with pytest.raises(DeviceError, match="disconnected"):
        gauge.read()
    dst.link.replug()
    assert gauge.read().force_N == pytest.approx(12.34)       # reopened; "Gauge Started." dropped again
    assert gauge.garbage_lines == 0
    gauge.close()


# --- parsers -------------------------------------------------------------------------------------------


def test_parsers():
    assert parse_d("+12.34NTO") == (12.34, "N", "T", "O")
    assert parse_d("-1.234KPE") == (-1.234, "K", "P", "E")
    assert parse_d("+12.34NT") == (12.34, "N", "T", "")
    assert parse_d("Gauge Started.") is None and parse_d("R") is None and parse_d("+12.34XTO") is None
    assert parse_zt("r-12.34,T,O,0002") == (-12.34, 2, False)
    assert parse_zt("r+01.50,T,E,0000") == (1.5, 0, True)
    assert parse_zt("\x00r+1.5") == (1.5, None, False)             # tolerant: short line, junk before r
    assert parse_zt("XFC020811010710") is None and parse_zt("Gauge Started.") is None
    assert parse_xfc("XFC020811010710") == ["N", "kgf", "lbf", "mN", "gf", "ozf"]
    assert parse_xfc("r+01.50,T,O,0000") is None
