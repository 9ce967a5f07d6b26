"""IMADA driver (DS2 / DST `D`, ZT `XAR` / `XAG`) against its peer on a pty, through real pyserial, with every fault."""

from __future__ import annotations

import pytest
import serial

from suregrip.devices.imada import ImadaGauge, parse_d, parse_xfc, parse_zt
from suregrip.devices.interfaces import DeviceError, Gauge, is_peer_identity
from suregrip.sim.peers.imada import ImadaPeer
from suregrip.sim.peers.load import Constant
from tests.gauge_loads import Counting, Ramp, Scripted, assert_every_line, collect
from tests.waiting import wait_until

TIMEOUT_S = 5.0       # the driver's wait for a reply that must come: only a hang takes this long
LBF_N = 4.4482216152605
REPLY_S = 10.0          # pyserial's wait for a reply that must come: only a hang takes this long


@pytest.fixture
def dst():
    with ImadaPeer("dst", load=Constant(12.34)) as p:
        yield p


@pytest.fixture
def zt():
    with ImadaPeer("zt", load=Constant(12.34)) as p:
        yield p


def ask(port: serial.Serial, command: bytes) -> bytes:
    """Send a command and return its reply, up to the first CR (every command asked this way has one)."""
    port.reset_input_buffer()
    port.write(command)
    return port.read_until(b"\r")


# --- the peers speak the IMADA bytes -------------------------------------------------------------------


def test_dst_and_ds2_peers_byte_exact(dst):
    with serial.Serial(dst.port, 19200, timeout=REPLY_S) as port:
        port.write(b"D\r")
        assert port.read_until(b"\r") == b"Gauge Started. suregrip-peer\r"   # first reply: a peer says so
        assert port.read_until(b"\r") == b"-12.34NTO\r"
        assert ask(port, b"Z\r") == b"R\r"
        assert ask(port, b"O\r") == b"R\r"
        assert ask(port, b"D\r") == b"-2.77OTO\r"
        assert ask(port, b"K\r") == b"R\r"
        assert ask(port, b"D\r") == b"-1.26KTO\r"
        assert ask(port, b"N\rE\r") == b"R\r"
        assert port.read_until(b"\r") == b"E99990000\r"
        assert ask(port, b"XYZ\r") == b"E\r"
    ds2_peer = ImadaPeer("ds2", load=Constant(-3.5), banner=False)
    with ds2_peer as ds2, serial.Serial(ds2.port, 19200, timeout=REPLY_S) as port:
        assert ask(port, b"D\r") == b"+3.50NT\r"                       # compression positive, no judgement


def test_zt_peer_byte_exact(zt):
    """XAG streams whole value lines until XAS: every line the peer streamed arrives, none after the stop."""
    with serial.Serial(zt.port, 19200, timeout=REPLY_S) as port:
        port.write(b"XAR\r")
        assert port.read_until(b"\r") == b"Gauge Started. suregrip-peer\r"   # the peer's banner (assumed)
        assert port.read_until(b"\r") == b"r-12.34,T,O,0000\r"
        assert ask(port, b"XFC\r") == b"XFC020811010710\r"
        assert ask(port, b"D\r") == b"E\r"
        zt.unit = "lbf"
        assert ask(port, b"XAR\r") == b"r-02.77,T,O,0002\r"
        before = zt.lines_streamed
        port.write(b"XAG\r")
        data = collect(port, bytearray(), lambda d: d.count(b"\r") >= 200, "200 lines of XAG")
        port.write(b"XAS\r")
        wait_until(lambda: zt.stream_cmd is None, "the peer to take XAS")
        zt.unit = "N"                           # from here on a reply tells itself apart from the stream
        port.write(b"XAR\r")
        collect(port, data, lambda d: d.endswith(b"r-12.34,T,O,0000\r"), "the reply to XAR after XAS")
        *stream, reply, rest = bytes(data).split(b"\r")
        assert (reply, rest) == (b"r-12.34,T,O,0000", b"")
        assert set(stream) == {b"r-02.77,T,O,0002"}
        assert len(stream) == zt.lines_streamed - before and zt.link.dropped_bytes == 0


def test_zt_peer_line_period_is_1_2000_s_on_xag_and_1_10_s_on_xag_lowercase():
    """Each streamed line is the load sampled on the peer's schedule, so its line period shows in the values
    whatever the machine's speed: under a load rising 20 N/s, XAG lines step 0.01 N (2000 lines/s) and XAg
    lines 2.00 N (10 lines/s). The wall-clock rate is measured in benchmarks/bench_gauge.py."""
    with ImadaPeer("zt", load=Ramp(20.0), sample_hz=0) as zt, serial.Serial(zt.port, 19200, timeout=REPLY_S) as port:
        for cmd, lines_hz, n in ((b"XAG", 2000.0, 400), (b"XAg", 10.0, 4)):
            port.write(b"XFZ\r" + cmd + b"\r")          # zero (restarts the ramp), then stream
            data = collect(port, bytearray(), lambda d, n=n: d.count(b"\r") >= n, f"{n} lines of {cmd!r}")
            port.write(b"XAS\rXFC\r")
            collect(port, data, lambda d: b"XFC020811010710\r" in d, "the reply to XFC after XAS")
            lines = bytes(data).split(b"\r")[:n]
            whole = [len(line) == 16 and line[:1] == b"r" and line.endswith(b",T,O,0000") for line in lines]
            assert all(whole), lines[:3]
            values = [float(line[1:7]) for line in lines]
            steps = [a - b for a, b in zip(values, values[1:], strict=False)]   # tension is shown negative
            assert steps == pytest.approx([20.0 / lines_hz] * (n - 1), abs=0.0101)   # each to the display's 0.01
            assert (values[0] - values[-1]) / (n - 1) == pytest.approx(20.0 / lines_hz, abs=0.0101 / (n - 1))


# --- DS2 / DST driver ----------------------------------------------------------------------------------


def test_dst_connect_discards_banner_and_reads(dst):
    gauge = ImadaGauge(dst.port, series="dst", timeout_s=TIMEOUT_S)
    try:
        assert isinstance(gauge, Gauge)
        assert bytes(dst.received) == b"D\r"
        assert gauge.garbage_lines == 0                       # the banner is not garbage
        reading = gauge.read()
        assert reading.force_N == pytest.approx(12.34)
        assert gauge.identify() == f"IMADA DST gauge on {dst.port} (unit N, track mode; " \
                                   "banner 'Gauge Started. suregrip-peer')"
        assert is_peer_identity(gauge.identify())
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


PULL_N = [0.5, 4.0, 9.5, 16.0, 20.0, 13.0, 2.0, 0.5]        # one value per reading the gauge takes


def test_zero_and_peak_since_zero():
    with ImadaPeer("dst", load=Scripted(PULL_N), sample_hz=0) as peer:
        gauge = ImadaGauge(peer.port, series="dst", timeout_s=TIMEOUT_S)
        gauge.zero()                                           # Z: the pull starts
        assert bytes(peer.received).endswith(b"Z\r")
        readings = []
        for reading in gauge.stream(60.0, 100):                # polls D, one reading per D
            readings.append(reading)
            if len(readings) == len(PULL_N):
                break
        assert [r.force_N for r in readings] == pytest.approx(PULL_N)
        assert gauge.peak() == pytest.approx(20.0)              # the driver's own peak since zero(), not the 0.5 now
        gauge.zero()                                           # a new pull starts from zero
        assert gauge.peak() == pytest.approx(0.5)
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


def test_zt_stream_2000hz_every_line_in_order_and_stop_on_break():
    """XAG's lines all reach the consumer, in order, with increasing t_s; XAS however the stream ends.
    (How many arrive in a given time is the machine's business: benchmarks/bench_gauge.py.)"""
    counting = Counting(0.01, 5000)                          # ZT in N, two decimals: 0 .. 49.99 N
    with ImadaPeer("zt", load=counting, sample_hz=0) as zt:
        gauge = ImadaGauge(zt.port, series="zt", timeout_s=TIMEOUT_S)
        first, before = counting.k, zt.lines_streamed
        readings = list(gauge.stream(0.3, 2000))               # ended by its duration
        wait_until(lambda: bytes(zt.received).endswith(b"XAG\rXAS\r") and zt.stream_cmd is None,
                   "the peer to take XAS")
        assert 1 <= len(readings) <= zt.lines_streamed - before  # nothing the peer did not send
        assert_every_line([r.force_N for r in readings], counting, first, zt.skipped_lines)
        times = [r.t_s for r in readings]
        assert times[0] >= 0 and all(b > a for a, b in zip(times, times[1:], strict=False))
        first = counting.k
        got = []
        for reading in gauge.stream(60.0, 2000):               # broken off by the consumer
            got.append(reading)
            if len(got) == 600:
                break
        wait_until(lambda: bytes(zt.received).endswith(b"XAG\rXAS\r") and zt.stream_cmd is None,
                   "the peer to take XAS after the break")
        assert_every_line([r.force_N for r in got], counting, first, zt.skipped_lines)
        zt.load = Constant(12.34)
        assert gauge.read().force_N == pytest.approx(12.34)     # polls work again after the stream
        gauge.close()


def test_zt_slow_stream_uses_xag_lowercase():
    """rate_hz <= 10 streams with XAg: its lines are 1/10 s apart on the peer's schedule (a 20 N/s ramp
    rises 2.00 N a line), where XAG's would be 0.01 N apart."""
    with ImadaPeer("zt", load=Ramp(20.0), sample_hz=0) as zt:
        gauge = ImadaGauge(zt.port, series="zt", timeout_s=TIMEOUT_S)
        readings = []
        for reading in gauge.stream(60.0, 5):
            readings.append(reading)
            if len(readings) == 3:
                break
        wait_until(lambda: bytes(zt.received).endswith(b"XAg\rXAS\r"), "XAg then XAS")
        forces = [r.force_N for r in readings]
        assert [b - a for a, b in zip(forces, forces[1:], strict=False)] == pytest.approx([2.0, 2.0], abs=0.0101)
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
        wait_until(lambda: bytes(peer.received).endswith(b"XAG\rXAS\r"), "XAS after the overload")
        gauge.close()


def test_zt_unplug_mid_stream_then_replug(zt):
    gauge = ImadaGauge(zt.port, series="zt", timeout_s=TIMEOUT_S)
    got = []
    with pytest.raises(DeviceError) as err:
        for reading in gauge.stream(60.0, 2000):
            got.append(reading)
            if len(got) == 150:
                zt.link.unplug()                               # the cable comes out mid-stream
    message = str(err.value)
    assert "IMADA ZT" in message and zt.port in message and "disconnected" in message
    assert len(got) >= 150 and {r.force_N for r in got} == {12.34}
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
