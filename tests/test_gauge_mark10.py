"""Mark-10 driver against its GCL2 peer on a pty, through real pyserial: the bytes sent, the parse, every fault."""

from __future__ import annotations

import pytest
import serial

from suregrip.devices.interfaces import DeviceError, Gauge
from suregrip.devices.mark10 import Mark10Gauge, aout_for, parse_reading
from suregrip.devices.serial_line import split_lines
from suregrip.devices.units import newtons_per
from suregrip.sim.peers.load import Constant
from suregrip.sim.peers.mark10 import Mark10Peer
from tests.gauge_loads import Counting, Ramp, assert_every_line, collect
from tests.waiting import wait_until

TIMEOUT_S = 5.0       # the driver's wait for a reply that must come: only a hang takes this long
REPLY_S = 10.0          # pyserial's wait for a reply that must come: only a hang takes this long


@pytest.fixture
def peer():
    with Mark10Peer(load=Constant(12.3)) as p:
        yield p


def ask(port: serial.Serial, command: bytes, wait_s: float = REPLY_S) -> bytes:
    """Send raw bytes to the peer and return its reply up to the first CR LF (every command asked has one)."""
    port.reset_input_buffer()
    port.write(command)
    port.timeout = wait_s
    return port.read_until(b"\r\n")


# --- the peer speaks GCL2 ------------------------------------------------------------------------------


def test_peer_answers_gcl2_byte_exact(peer):
    peer.load = Constant(12.3)
    with serial.Serial(peer.port, 115200, timeout=REPLY_S) as port:
        assert ask(port, b"?C\r") == b"-2.77 lbF\r\n"              # factory unit lbF; tension negative
        assert ask(port, b"N\r\n?C\r\n") == b"-12.3 N\r\n"           # CR LF accepted, LF ignored
        assert ask(port, b"KG\r?\r") == b"-1.25 kgF\r\n"
        assert ask(port, b"N\rNUM\r?C\r") == b"-12.3\r\n"
        assert ask(port, b"FULL\rBOGUS\r") == b"*10\r\n"
        assert ask(port, b"A" * 26 + b"\r") == b"*51\r\n"
        assert ask(port, b"NM\r") == b"*11\r\n"                      # a torque unit on a force gauge
        assert ask(port, b"AOUT3\r") == b"*21\r\n"
        assert ask(port, b"FLTC11\r") == b"*22\r\n"
        assert ask(port, b"RM\r") == b"M5-100\r\n"
        assert ask(port, b"RS\r") == b"suregrip-peer\r\n"        # a peer says so (its serial)
        assert ask(port, b"RV\r") == b"1.07\r\n"
        assert ask(port, b"LIST\r").startswith(b"V1.07;N;CUR;")
        peer.load = Constant(-4.2)                                     # compression: no sign
        assert ask(port, b"?C\r") == b"4.2 N\r\n"
        assert ask(port, b"?PC\r") == b"4.2 N\r\n"
        assert ask(port, b"IPOL1\r?C\r") == b"-4.2 N\r\n"
        assert ask(port, b"IPOL0\rZ\r?PT\r") == b"0.0 N\r\n"             # peaks since Z
    series5 = Mark10Peer(load=Constant(1.0), invalid_specifier="*12").start()
    try:
        with serial.Serial(series5.port, 115200, timeout=REPLY_S) as port:
            assert ask(port, b"AOUT7\r") == b"*12\r\n"
    finally:
        series5.stop()


def test_peer_aout_streams_whole_lines_until_aout0(peer):
    """AOUTn streams reading lines until AOUT0: every line the peer streamed arrives whole, none after the stop."""
    with serial.Serial(peer.port, 115200, timeout=REPLY_S) as port:
        for command in (b"AOUT250\r", b"AOUT1\r"):
            before = peer.lines_streamed
            port.write(command)
            data = collect(port, bytearray(), lambda d: d.count(b"\r\n") >= 20, f"20 lines of {command!r}")
            port.write(b"AOUT0\r")
            wait_until(lambda: peer.aout == 0, "the peer to take AOUT0")
            port.write(b"RM\r")                       # its reply marks the end: nothing streams after AOUT0
            collect(port, data, lambda d: d.endswith(b"M5-100\r\n"), "the reply to RM after AOUT0")
            *stream, reply, rest = bytes(data).split(b"\r\n")
            assert (reply, rest) == (b"M5-100", b"")
            assert set(stream) == {b"-2.77 lbF"}
            assert len(stream) == peer.lines_streamed - before and peer.link.dropped_bytes == 0


def test_peer_aout_line_period_is_1_over_n_s_and_aout1_is_50_per_s():
    """Each streamed line is the load sampled on the peer's schedule, so the line period shows in the values
    at any machine speed: under a load rising 100 N/s, AOUT250 lines step 0.4 N, AOUT1 (legacy: 50 lines/s)
    2.0 N, AOUT10 10.0 N. The wall-clock rate is measured in benchmarks/bench_gauge.py."""
    with Mark10Peer(load=Ramp(100.0), unit="N", sample_hz=0) as peer, \
            serial.Serial(peer.port, 115200, timeout=REPLY_S) as port:
        for command, lines_hz, n in ((b"AOUT250", 250.0, 40), (b"AOUT1", 50.0, 10), (b"AOUT10", 10.0, 3)):
            port.write(b"Z\r" + command + b"\r")       # zero (restarts the ramp), then stream
            data = collect(port, bytearray(), lambda d, n=n: d.count(b"\r\n") >= n, f"{n} lines of {command!r}")
            port.write(b"AOUT0\r")
            wait_until(lambda: peer.aout == 0, "the peer to take AOUT0")
            port.write(b"RM\r")
            collect(port, data, lambda d: d.endswith(b"M5-100\r\n"), "the reply to RM after AOUT0")
            lines = bytes(data).split(b"\r\n")[:n]
            assert all(line.endswith(b" N") for line in lines), lines[:3]
            values = [-float(line[:-2]) for line in lines]          # tension is shown negative
            steps = [b - a for a, b in zip(values, values[1:], strict=False)]
            assert steps == pytest.approx([100.0 / lines_hz] * (n - 1), abs=0.101)   # each to the display's 0.1 N
            assert (values[-1] - values[0]) / (n - 1) == pytest.approx(100.0 / lines_hz, abs=0.101 / (n - 1))


# --- the driver: bytes sent and parse -----------------------------------------------------------------


def test_connect_identify_read_bytes(peer):
    gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
    try:
        assert isinstance(gauge, Gauge)
        assert bytes(peer.received) == b"AOUT0\rFULL\r?C\rN\r?C\r"
        assert gauge.identify() == "Mark-10 M5-100 s/n suregrip-peer fw 1.07"
        reading = gauge.read()
        asked = peer.last_command_s                             # when the ?C reached the gauge (monotonic clock)
        assert reading.force_N == pytest.approx(12.3)
        later = gauge.read()
        # t_s is the monotonic clock when the reply came: after the gauge got ?C, before it got the next one
        assert asked <= reading.t_s <= peer.last_command_s <= later.t_s
        assert bytes(peer.received).endswith(b"RM\rRS\rRV\r?C\r?C\r")
    finally:
        gauge.close()


def test_identify_falls_back_when_gauge_answers_star10():
    with Mark10Peer(load=Constant(1.0), identity=False) as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
        assert "model, serial and firmware not reported" in gauge.identify()
        gauge.close()


@pytest.mark.parametrize("unit", ["LB", "lbF", "KG", "OZ", "G", "KN", "mN", "N"])
def test_units_converted_to_positive_tension_N(peer, unit):
    peer.load = Constant(44.48)
    gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S, unit=unit)
    try:
        cmd = {"lbF": "LB", "mN": "MN"}.get(unit, unit)
        assert f"\r{cmd}\r?C\r".encode() in bytes(peer.received)
        shown = peer.unit
        # the gauge rounds to its resolution in its own unit; tension comes back positive, in N
        assert gauge.read().force_N == pytest.approx(44.48, abs=newtons_per(shown) * 10 ** -peer.decimals_for(shown))
        assert gauge.unit == shown
    finally:
        gauge.close()


def test_gauge_unit_kept_when_unit_is_none():
    with Mark10Peer(load=Constant(44.482216152605), unit="lbF") as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S, unit=None)
        assert bytes(peer.received) == b"AOUT0\rFULL\r?C\r"              # no unit command
        assert gauge.read().force_N == pytest.approx(10.00 * 4.4482216152605)     # "-10.00 lbF"
        assert gauge.unit == "lbF"
        gauge.close()


def test_compression_is_negative_tension_and_tension_sign_plus():
    with Mark10Peer(load=Constant(-4.2), unit="N") as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
        assert gauge.read().force_N == pytest.approx(-4.2)
        gauge.close()
        inverted = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S, tension_sign=1)
        peer.ipol = True                     # IPOL1: the gauge shows tension positive
        peer.load = Constant(7.5)
        assert inverted.read().force_N == pytest.approx(7.5)
        inverted.close()


def test_unknown_unit_is_a_device_error(peer):
    with pytest.raises(DeviceError, match="not a Mark-10 force unit"):
        Mark10Gauge(peer.port, unit="furlongs")


def test_zero_and_peak():
    with Mark10Peer(load=Constant(0.5), unit="N") as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
        gauge.zero()
        assert bytes(peer.received).endswith(b"Z\r?C\rCLR\r?C\r")
        peer.load = Constant(20.0)                          # a pull the driver does not poll during
        wait_until(lambda: peer.peak_tension_N == 20.0, "the gauge to capture the pull (its ~1 kHz sampling)")
        peer.load = Constant(0.5)                           # let go
        assert gauge.peak() == pytest.approx(20.0)           # ?PT: the gauge held it
        assert bytes(peer.received).endswith(b"?PT\r")
        assert gauge.read().force_N == pytest.approx(0.5)
        gauge.zero()                                        # Z and CLR: the peak starts again
        assert gauge.peak() == pytest.approx(0.5)
        gauge.close()


# --- faults --------------------------------------------------------------------------------------------


def test_missing_port_names_port_and_what_to_check():
    with pytest.raises(DeviceError) as err:
        Mark10Gauge("/tmp/no-such-dir/ttyUSB7", timeout_s=TIMEOUT_S)
    message = str(err.value)
    assert "Mark-10" in message and "/tmp/no-such-dir/ttyUSB7" in message and "ls /dev/serial/by-id" in message


def test_partial_lines_split_across_writes():
    with Mark10Peer(load=Constant(3.3), unit="N", split_replies=True) as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
        assert [gauge.read().force_N for _ in range(3)] == pytest.approx([3.3] * 3)
        assert gauge.garbage_lines == 0
        gauge.close()


def test_garbage_lines_skipped_and_counted():
    with Mark10Peer(load=Constant(2.5), unit="N", garbage_every=2) as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
        assert [gauge.read().force_N for _ in range(4)] == pytest.approx([2.5] * 4)
        before = gauge.garbage_lines
        assert before >= 2
        readings = []
        for reading in gauge.stream(60.0, 250):
            readings.append(reading)
            if len(readings) == 40:
                break
        assert {r.force_N for r in readings} == {2.5}
        assert gauge.garbage_lines - before >= len(readings) // 2 - 1
        gauge.close()


@pytest.mark.parametrize(("code", "meaning"), [("*10", "illegal command"), ("*11", "not applicable"),
                                               ("*12", "invalid specifier"), ("*21", "invalid specifier"),
                                               ("*22", "value too large"), ("*51", "too long")])
def test_error_codes_are_device_errors(peer, code, meaning):
    gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
    peer.fail_with = code
    with pytest.raises(DeviceError) as err:
        gauge.read()
    assert code in str(err.value) and meaning in str(err.value) and peer.port in str(err.value)
    peer.fail_with = None
    assert gauge.read().force_N == pytest.approx(12.3)
    gauge.close()


def test_overload_in_poll_and_stream(peer):
    gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
    peer.overload_above_N = 10.0
    with pytest.raises(DeviceError, match="overload"):
        gauge.read()
    with pytest.raises(DeviceError, match="overload"):
        list(gauge.stream(1.0, 250))
    wait_until(lambda: bytes(peer.received).endswith(b"AOUT250\rAOUT0\r"), "AOUT0 after the overload")
    peer.overload_above_N = None
    assert gauge.read().force_N == pytest.approx(12.3)
    gauge.close()


def test_silent_gauge_times_out_then_recovers(peer):
    gauge = Mark10Gauge(peer.port, timeout_s=0.2)
    peer.mute = True
    with pytest.raises(DeviceError, match=r"no reply to \?C within timeout_s \(0.2 s\)"):
        gauge.read()
    assert bytes(peer.received).endswith(b"?C\r")         # asked, and the gauge said nothing
    with pytest.raises(DeviceError, match="no reply within timeout_s"):
        list(gauge.stream(2.0, 250))
    peer.mute = False
    assert gauge.read().force_N == pytest.approx(12.3)
    gauge.close()


def test_unplug_mid_stream_then_replug_same_driver(peer):
    gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
    got = []
    with pytest.raises(DeviceError) as err:
        for reading in gauge.stream(60.0, 250):
            got.append(reading)
            if len(got) == 40:
                peer.link.unplug()                           # the cable comes out mid-stream
    message = str(err.value)
    assert "Mark-10" in message and peer.port in message and "disconnected" in message
    assert len(got) >= 40 and {r.force_N for r in got} == {12.3}
    with pytest.raises(DeviceError, match="reopening the port failed"):     # still unplugged
        gauge.read()
    peer.link.replug()
    mark = len(peer.received)
    assert gauge.read().force_N == pytest.approx(12.3)                      # same object, reopened lazily
    assert bytes(peer.received[mark:]).startswith(b"AOUT0\rFULL\r?C\rN\r?C\r")
    gauge.close()


# --- streaming -----------------------------------------------------------------------------------------


def test_aout_rate_choice():
    assert aout_for(1) == (2, 2.0)
    assert aout_for(30) == (50, 50.0)
    assert aout_for(100) == (125, 125.0)
    assert aout_for(250) == (250, 250.0)
    assert aout_for(1000) == (250, 250.0)


def test_stream_every_line_in_order_timestamps_and_stop():
    """AOUT250 for rate 200: every line the peer streamed reaches the consumer in order (none lost, doubled or
    mangled), t_s increasing from 0, AOUT0 at the end. (The rate reached: benchmarks/bench_gauge.py.)"""
    counting = Counting(0.1, 1000)                           # M5-100 in N: 0.1 N steps, 0 .. 99.9 N
    with Mark10Peer(load=counting, unit="N", sample_hz=0) as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
        first, before = counting.k, peer.lines_streamed
        readings = list(gauge.stream(0.4, 200))
        wait_until(lambda: bytes(peer.received).endswith(b"AOUT250\rAOUT0\r") and peer.aout == 0,
                   "the peer to take AOUT0")
        assert 1 <= len(readings) <= peer.lines_streamed - before     # nothing the peer did not send
        assert_every_line([r.force_N for r in readings], counting, first, peer.skipped_lines)
        times = [r.t_s for r in readings]
        assert all(b > a for a, b in zip(times, times[1:], strict=False))
        assert 0.0 <= times[0]
        peer.load = Constant(12.3)
        assert gauge.read().force_N == pytest.approx(12.3)                 # input flushed, polls still work
        gauge.close()


def test_stream_stops_when_consumer_breaks_early(peer):
    gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S)
    for i, _ in enumerate(gauge.stream(10.0, 100)):
        if i == 10:
            break
    wait_until(lambda: bytes(peer.received).endswith(b"AOUT125\rAOUT0\r") and peer.aout == 0,
               "the peer to take AOUT0 after the break")
    assert gauge.read().force_N == pytest.approx(12.3)
    gauge.close()


def test_stream_false_polls(peer):
    gauge = Mark10Gauge(peer.port, timeout_s=TIMEOUT_S, stream=False)
    mark = len(peer.received)
    readings = list(gauge.stream(0.3, 50))
    times = [r.t_s for r in readings]
    # never ahead of the 50 Hz grid: the k-th poll not before k periods, so at most 0.3 x 50 + 1 of them;
    # late polls are skipped, not bunched up
    assert 1 <= len(readings) <= 0.3 * 50 + 1
    assert all(t >= k / 50 - 1e-9 for k, t in enumerate(times))
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert {r.force_N for r in readings} == {12.3}
    assert set(bytes(peer.received[mark:]).split(b"\r")[:-1]) == {b"?C"}
    assert bytes(peer.received[mark:]).count(b"?C\r") == len(readings)    # one query per reading
    gauge.close()


# --- the parser ----------------------------------------------------------------------------------------


def test_parse_reading_and_split_lines():
    assert parse_reading("-18.78 lbF") == (-18.78, "lbF")
    assert parse_reading("4.285 N") == (4.285, "N")
    assert parse_reading("-18.78") == (-18.78, None)
    for bad in ("", "OVERLOAD", "*10", "1.2.3 N", "12 furlongs", "nan N", "\x00\xfe#"):
        assert parse_reading(bad) is None
    buf = bytearray(b"-1.5 N\r\n2.0 N\r\n-3.")
    assert split_lines(buf) == ["-1.5 N", "2.0 N"]
    buf += b"25 N\r"
    assert split_lines(buf) == ["-3.25 N"]
    buf += b"\n"
    assert split_lines(buf) == [] and not buf
