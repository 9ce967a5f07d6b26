"""Throughput of the gauge drivers: long streams through the real driver over a pty, and the line parser alone.

    python benchmarks/bench_gauge.py [--seconds 60] [--parse-lines 300000] [--pace-seconds 2]

Each streaming peer (Mark-10 AOUT250, IMADA ZT XAG at 2000 lines/s) reads an Counting load, whose
value is the sample's index times one display step (modulo a range), so a lost line shows as a jump
in the sequence and a mangled one as a value off the sequence. The parse rate is measured twice: the
driver's own split-and-parse over a large buffer in memory, and through the pty with a thread
writing pre-formatted lines as fast as the pty takes them. The peers' own pacing (lines per second of
each output command as they arrive through pyserial: AOUT250, AOUT1 = 50/s, XAG = 2000/s, XAg = 10/s)
is measured here too: the tests assert only what holds at any machine speed (every line arrives, whole,
in order, sampled 1/n s apart on the peer's schedule). This prints figures; it asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from suregrip.devices.imada import ImadaGauge
from suregrip.devices.mark10 import Mark10Gauge
from suregrip.devices.serial_line import split_lines
from suregrip.sim.peers.imada import ImadaPeer
from suregrip.sim.peers.load import Constant, Counting
from suregrip.sim.peers.mark10 import Mark10Peer
from suregrip.sim.peers.pty_link import PtyPeer


@dataclass
class StreamResult:
    name: str
    rate_hz: float
    seconds: float
    received: int
    lost: int
    misparsed: int
    monotonic: bool
    achieved_hz: float
    peer_skipped: int
    pty_dropped_bytes: int

    @property
    def expected(self) -> int:
        return round(self.rate_hz * self.seconds)


def sequence_faults(forces: list[float], step_N: float, modulo: int) -> tuple[int, int]:
    """(lost, mangled) of a ramp of readings: a value off the ramp, or one the next reading skips back over,
    is mangled (extra or in place of a line); a forward jump the next reading confirms is lost lines."""
    ks: list[int | None] = []
    for force in forces:
        index = force / step_N
        ks.append(round(index) if abs(index - round(index)) < 0.01 else None)
    lost = mangled = 0
    expected: int | None = None
    for i, k in enumerate(ks):
        if expected is None:
            expected = None if k is None else (k + 1) % modulo
            continue
        if k == expected:
            expected = (k + 1) % modulo
            continue
        following = ks[i + 1] if i + 1 < len(ks) else None
        if k is None or following in (expected, (expected + 1) % modulo):
            mangled += 1
            if following == (expected + 1) % modulo:
                expected = following            # it took the place of the expected line
            continue
        lost += (k - expected) % modulo
        expected = (k + 1) % modulo
    return lost, mangled


def bench_stream(name: str, peer: PtyPeer, gauge, rate_hz: float, ramp: Counting, seconds: float) -> StreamResult:
    t_first = t_last = None
    previous = -1.0
    monotonic = True
    forces: list[float] = []
    garbage_before = gauge.garbage_lines
    for reading in gauge.stream(seconds, rate_hz):
        forces.append(reading.force_N)
        if reading.t_s <= previous:
            monotonic = False
        previous = reading.t_s
        t_first = reading.t_s if t_first is None else t_first
        t_last = reading.t_s
    lost, mangled = sequence_faults(forces, ramp.step_N, ramp.modulo)
    span = (t_last - t_first) if forces and t_last > t_first else float("nan")
    return StreamResult(name, rate_hz, seconds, len(forces), lost, mangled + gauge.garbage_lines - garbage_before,
                        monotonic, (len(forces) - 1) / span, peer.skipped_lines, peer.link.dropped_bytes)


def parse_rate_buffer(parse: Callable[[str], float | None], lines: list[bytes], chunk: int = 4096) -> float:
    """Lines per second of split_lines + the driver's per-line parse over a buffer, read in pty-sized chunks."""
    data = b"".join(lines)
    buf = bytearray()
    t0 = time.perf_counter()
    n = 0
    for i in range(0, len(data), chunk):
        buf += data[i:i + chunk]
        for line in split_lines(buf):
            if parse(line) is not None:
                n += 1
    elapsed = time.perf_counter() - t0
    assert n == len(lines), (n, len(lines))
    return n / elapsed


def parse_rate_pty(peer: PtyPeer, gauge, lines: list[bytes], rate_hz: float) -> tuple[int, float]:
    """Lines per second through the pty and the driver's stream(): a thread writes the lines as fast as the
    pty takes them, starting just after the driver's start command (the muted peer ignores it)."""
    peer.mute = True
    peer.link.stall_s = 10.0
    data = b"".join(lines)

    def blast() -> None:
        time.sleep(0.1)
        for i in range(0, len(data), 16384):
            peer.link.write(data[i:i + 16384])

    blaster = threading.Thread(target=blast, daemon=True)
    blaster.start()
    stream = gauge.stream(120.0, rate_hz)
    next(stream)                              # the first line: the clock starts here
    t0 = time.perf_counter()
    got = 1
    for _ in stream:
        got += 1
        if got >= len(lines) or time.perf_counter() - t0 > 60.0:
            break
    elapsed = time.perf_counter() - t0
    stream.close()
    blaster.join(timeout=5.0)
    peer.mute = False
    return got, (got - 1) / elapsed


def peer_pace(port_path: str, baudrate: int, start: bytes, stop: bytes, end: bytes,
              seconds: float) -> tuple[int, float]:
    """(lines, lines per second) of a peer's auto output through pyserial, for `seconds` after `start`."""

    with serial.Serial(port_path, baudrate, timeout=0.05) as port:
        port.reset_input_buffer()
        port.write(start)
        t0 = time.perf_counter()
        data = bytearray()
        while time.perf_counter() - t0 < seconds:
            data += port.read(max(1, port.in_waiting))
        elapsed = time.perf_counter() - t0
        port.write(stop)                    # the next count starts with reset_input_buffer()
    lines = data.count(end)
    return lines, lines / elapsed


def mark10_lines(n: int) -> list[bytes]:
    return [f"{-(k % 1000) * 0.1:.1f} N\r\n".encode() if k % 7 else f"{(k % 50) * 0.1:.1f} N\r\n".encode()
            for k in range(n)]


def zt_lines(n: int) -> list[bytes]:
    return [f"r{-(k % 5000) * 0.01:+06.2f},T,O,0000\r".encode() for k in range(n)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each stream (default 60)")
    ap.add_argument("--parse-lines", type=int, default=300_000, help="lines in the parse-rate buffers")
    ap.add_argument("--pace-seconds", type=float, default=2.0, help="length of each peer pacing count (default 2)")
    args = ap.parse_args()

    load1, _, _ = os.getloadavg()
    print(f"host: {os.cpu_count()} cpus, load average {load1:.1f} at start\n")

    pace_rows: list[tuple[str, float, int, float]] = []
    with Mark10Peer(load=Constant(12.3)) as peer:
        for n, nominal in ((250, 250.0), (50, 50.0), (1, 50.0), (10, 10.0)):
            lines, rate = peer_pace(peer.port, 115200, f"AOUT{n}\r".encode(), b"AOUT0\r", b"\r\n", args.pace_seconds)
            pace_rows.append((f"Mark-10 peer AOUT{n}", nominal, lines, rate))
    with ImadaPeer("zt", load=Constant(12.34)) as peer:
        for cmd, nominal in (("XAG", 2000.0), ("XAg", 10.0)):
            lines, rate = peer_pace(peer.port, 19200, f"{cmd}\r".encode(), b"XAS\r", b"\r", args.pace_seconds)
            pace_rows.append((f"IMADA ZT peer {cmd}", nominal, lines, rate))

    results: list[StreamResult] = []
    parse_rows: list[tuple[str, int, float]] = []

    ramp = Counting(0.1, 1000)                       # M5-100 in N: 0.1 N steps, 0 .. 99.9 N
    with Mark10Peer(load=ramp, unit="N") as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=1.0)
        results.append(bench_stream("Mark-10 AOUT250", peer, gauge, 250, ramp, args.seconds))
        lines = mark10_lines(args.parse_lines)
        parse_rows.append(("Mark-10 parser, buffer", len(lines),
                           parse_rate_buffer(lambda line: gauge._force(line, "bench"), lines)))
        n, rate = parse_rate_pty(peer, gauge, lines, 250)
        parse_rows.append(("Mark-10 driver, pty blast", n, rate))
        gauge.close()

    ramp = Counting(0.01, 5000)                      # ZT in N, 2 decimals: 0 .. 49.99 N
    with ImadaPeer("zt", load=ramp) as peer:
        gauge = ImadaGauge(peer.port, series="zt", timeout_s=1.0)
        results.append(bench_stream("IMADA ZT XAG", peer, gauge, 2000, ramp, args.seconds))
        lines = zt_lines(args.parse_lines)
        parse_rows.append(("IMADA ZT parser, buffer", len(lines),
                           parse_rate_buffer(lambda line: gauge._force(line, "bench"), lines)))
        n, rate = parse_rate_pty(peer, gauge, lines, 2000)
        parse_rows.append(("IMADA ZT driver, pty blast", n, rate))
        gauge.close()

    head = (f"{'stream (real driver, pty)':<26}{'rate/s':>8}{'s':>6}{'expected':>10}{'received':>10}{'lost':>6}"
            f"{'misparsed':>11}{'monotonic':>11}{'achieved/s':>12}{'peer skip':>11}{'pty drop B':>12}")
    print(head)
    print("-" * len(head))
    for r in results:
        print(f"{r.name:<26}{r.rate_hz:>8.0f}{r.seconds:>6.0f}{r.expected:>10}{r.received:>10}{r.lost:>6}"
              f"{r.misparsed:>11}{'yes' if r.monotonic else 'no':>11}{r.achieved_hz:>12.1f}{r.peer_skipped:>11}"
              f"{r.pty_dropped_bytes:>12}")
    print()
    head = f"{'peer pacing (pyserial)':<26}{'nominal/s':>10}{'s':>6}{'lines':>8}{'lines/s':>10}{'ratio':>8}"
    print(head)
    print("-" * len(head))
    for name, nominal, lines, rate in pace_rows:
        print(f"{name:<26}{nominal:>10.0f}{args.pace_seconds:>6.1f}{lines:>8}{rate:>10.1f}{rate / nominal:>8.3f}")
    print()
    head = f"{'parse rate':<30}{'lines':>10}{'lines/s':>12}"
    print(head)
    print("-" * len(head))
    for name, n, rate in parse_rows:
        print(f"{name:<30}{n:>10}{rate:>12,.0f}")
    print("\n(goal: >= 20,000 lines/s; the pty blast includes pyserial reads, timestamps and the generator)")


if __name__ == "__main__":
    main()
