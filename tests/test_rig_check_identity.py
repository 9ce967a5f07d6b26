"""`labrun rig check` checks who answers on a Mark-10 port: a device that streams lines (even lines that
read like Mark-10 readings) is not a Mark-10, and the check fails with one line naming the port and what
answered (issue 19)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from suregrip.devices.interfaces import DeviceError
from suregrip.devices.mark10 import Mark10Gauge
from suregrip.sim.peers.mark10 import Mark10Peer
from suregrip.sim.peers.pty_link import PtyPeer
from tests.conftest import labrun


class Streamer(PtyPeer):
    """Some other serial device: it streams `line` on its own, about every period_s, and ignores what it gets."""

    name = "streamer"

    def __init__(self, line: bytes, period_s: float = 0.01) -> None:
        super().__init__()
        self.line, self.period_s, self._next = line, period_s, 0.0

    def on_bytes(self, data: bytes) -> None:
        pass

    def on_idle(self, now_s: float) -> None:
        if now_s >= self._next:
            self._next = now_s + self.period_s
            self.send(self.line)


def _rig(tmp_path: Path, port: str) -> Path:
    rig = tmp_path / "rig.yaml"
    rig.write_text(f"name: streamer\ngauge: {{driver: mark10, port: {port}, timeout_s: 0.5}}\n")
    return rig


@pytest.mark.parametrize("line", [b"0.42 N\r\n", b"T=21.5C RH=40%\r\n"])
def test_rig_check_fails_a_port_that_streams_other_lines(tmp_path, line):
    with Streamer(line) as other:
        r = labrun("rig", "check", str(_rig(tmp_path, other.port)), "--json")
    assert r.returncode == 1, r.stdout + r.stderr
    gauge = {d["role"]: d for d in json.loads(r.stdout)["devices"]}["gauge"]
    assert gauge["ok"] is False and "not a Mark-10" in gauge["error"]
    errors = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(errors) == 1 and other.port in errors[0] and "not a Mark-10" in errors[0]
    assert line.decode().strip() in errors[0] and "Traceback" not in r.stderr


def test_rig_check_passes_the_mark10_peer(tmp_path):
    with Mark10Peer() as peer:
        r = labrun("rig", "check", str(_rig(tmp_path, peer.port)), "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    gauge = {d["role"]: d for d in json.loads(r.stdout)["devices"]}["gauge"]
    assert gauge["ok"] and gauge["identity"].startswith("Mark-10 M5-100")


def test_rig_check_table_says_where_each_device_reads_from(tmp_path):
    """A rig mixes sources: the table names each device's (a peer gauge beside simulated roles), and its
    title claims no single one for the rig."""
    with Mark10Peer() as peer:
        r = labrun("rig", "check", str(_rig(tmp_path, peer.port)))
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {line.split("│")[1].strip(): [c.strip() for c in line.split("│")[1:-1]]
            for line in r.stdout.splitlines() if line.startswith("│") and line.split("│")[1].strip()}
    header = next(line for line in r.stdout.splitlines() if "role" in line and "source" in line)
    column = [c.strip() for c in header.split("┃")[1:-1]].index("source")
    assert rows["gauge"][column] == "peer"
    assert {rows[role][column] for role in ("camera", "servo", "limb")} == {"simulated"}
    assert "(simulated)" not in r.stdout and "(hardware)" not in r.stdout


def test_identify_refuses_a_model_reply_that_is_not_a_model():
    """A gauge that answers RM with a reading (its output left streaming by something else) is refused."""
    with Mark10Peer() as peer:
        gauge = Mark10Gauge(peer.port, timeout_s=1.0)
        try:
            peer.model = "12.5 N"
            with pytest.raises(DeviceError, match=r"not a Mark-10: RM \(model\) was answered with '12.5 N'") as err:
                gauge.identify()
            assert peer.port in str(err.value) and "\n" not in str(err.value)
            peer.model = "hello"
            with pytest.raises(DeviceError, match="not a Mark-10"):
                gauge.identify()
            for model in ("M7-200", "M5I", "Series 7", "MR01-500"):
                peer.model = model
                assert gauge.identify().startswith(f"Mark-10 {model} ")
        finally:
            gauge.close()




@pytest.mark.parametrize("sig", ["SIGHUP", "SIGTERM"])
def test_peer_killed_by_a_hangup_or_term_removes_its_port_links(tmp_path, sig):
    """`labrun peer` stopped by SIGHUP (terminal closed) or SIGTERM leaves no link to a /dev/pts behind."""
    import os
    import signal
    import subprocess
    import sys

    from tests.waiting import wait_until

    exe = Path(sys.executable).with_name("labrun")
    folder = tmp_path / "ports"
    proc = subprocess.Popen([str(exe), "peer", "mark10", "imada", "--dir", str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ports = dict(proc.stdout.readline().strip().split(": ", 1) for _ in range(2))
        assert all(os.path.lexists(p) for p in ports.values())
        wait_until(lambda: "serving" in proc.stderr.readline(), what="the peer to serve")
        proc.send_signal(getattr(signal, sig))
        proc.wait(20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 128 + getattr(signal, sig)
    assert not any(os.path.lexists(p) for p in ports.values()), sorted(os.listdir(folder))
