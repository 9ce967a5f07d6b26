"""The --live page: run events in, the run's state and its stream out over real HTTP, and a real run watched in
headless Chromium.

The page is a run event observer (suregrip/report/live_page.py) served by uvicorn on 127.0.0.1. The unit tests go
through the server (urllib, raw sockets): what /state and /events give for the events fed, that a browser that
stops reading or goes away costs the runner nothing, that the page is read-only. The end-to-end test runs a pull
protocol on a Mark-10 peer rig with `--live` on a pty, holds one pull on the gauge peer's load (the test lets go),
and reads the page with `chromium --dump-dom` while that trial runs: the trace grows from one dump to the next and
the finished trials' peaks are on the page. Nothing here measures time; every wait is for an event.
"""

from __future__ import annotations

import html as htmllib
import json
import os
import re
import shutil
import socket
import subprocess
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from suregrip.errors import InputError
from suregrip.report.live_page import LivePage
from suregrip.sim.peers.dynamixel import DynamixelPeer
from suregrip.sim.peers.launch import OBSTACLE_POSITION
from suregrip.sim.peers.mark10 import Mark10Peer
from tests.conftest import REPO
from tests.prompted import PromptedRun, trial_ends
from tests.waiting import wait_until

RECORDING = REPO / "rigs" / "recordings" / "cone60.db3"


def _run_event(source: str = "peer", done: list[dict] | None = None) -> dict:
    return {"event": "run", "name": "pull_cone", "title": "Pull-off <force>", "procedure": "pull", "n_trials": 4,
            "factors": {"pull_angle_deg": [0, 30]}, "folder": "/tmp/run", "source": source, "done": done or []}


def _row(trial: int, peak: float, status: str = "ok") -> dict:
    return {"trial": trial, "rep": 1, "status": status, "error": None, "pull_angle_deg": 0,
            "peak_force_N": peak if status == "ok" else float("nan")}


def _get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=60) as r:
        return r.read()


def _state(page: LivePage) -> dict:
    return json.loads(_get(page.url + "state"))


class _Stream:
    """A reader of the page's /events stream: its messages as (event, data), in order."""

    def __init__(self, url: str) -> None:
        self.response = urllib.request.urlopen(url + "events", timeout=60)

    def next(self) -> tuple[str, dict]:
        kind, data = None, None
        while True:
            line = self.response.readline()
            assert line, "the stream ended"
            line = line.decode().rstrip("\n")
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                data = json.loads(line[6:])
            elif line == "" and kind is not None:
                return kind, data


@pytest.fixture
def page():
    p = LivePage()
    p.start()
    yield p
    p.close()


def test_the_state_holds_the_run_so_far(page):
    assert page.url.startswith("http://127.0.0.1:") and _state(page)["run"] is None
    page(_run_event(done=[_row(1, 9.5)]))          # a resumed run: trial 1 was done before
    page({"event": "trial_start", "trial": 2, "rep": 1, "factors": {"pull_angle_deg": 30}, "n_trials": 4})
    for i in range(30):
        page({"event": "force", "trial": 2, "t_s": i * 0.01, "force_N": 0.4 * i})
    page({"event": "trial_end", "trial": 2, "status": "ok", "rows": [_row(2, 11.6)]})
    page({"event": "trial_start", "trial": 3, "rep": 1, "factors": {"pull_angle_deg": 0}, "n_trials": 4})
    page({"event": "force", "trial": 3, "t_s": 0.0, "force_N": 0.1})
    page({"event": "trial_end", "trial": 3, "status": "failed", "rows": [_row(3, 0, "failed")]})
    page({"event": "note", "text": "trial 3 failed: gauge unplugged"})
    s = _state(page)
    assert s["run"]["source"] == "peer" and s["run"]["n_trials"] == 4
    assert [r["trial"] for r in s["rows"]] == [1, 2, 3]
    assert s["rows"][2]["peak_force_N"] is None                      # NaN is null in JSON
    assert s["result"]["column"] == "peak_force_N"
    assert [(v["trial"], v["value"]) for v in s["result"]["values"]] == [(1, 9.5), (2, 11.6), (3, None)]
    assert s["current"]["trial"] == 3 and s["current"]["n_samples"] == 1
    assert s["last"]["trial"] == 2 and s["last"]["y"][-1] == pytest.approx(11.6)    # shown until trial 3 has samples
    assert s["notes"] == ["trial 3 failed: gauge unplugged"]
    text = _get(page.url).decode()
    assert "PEER" in text and "Pull-off &lt;force&gt;" in text and "<force>" not in text.split('id="state"')[0]
    # the embedded state cannot close its script element
    assert "</script>" not in text.split('id="state"')[1].split("</script>")[0]


def test_grip_state_samples_before_the_baseline_are_gaps(page):
    page({**_run_event(source="simulated"), "procedure": "grip_state"})
    page({"event": "trial_start", "trial": 1, "rep": 1, "factors": {"case": "grasp_success"}, "n_trials": 4})
    for i, w in enumerate([float("nan"), float("nan"), 0.4, 0.95]):
        page({"event": "w", "trial": 1, "t_s": 0.1 * i, "W": w, "decision": "grasp_success" if i == 3 else None})
    s = _state(page)
    assert s["current"]["y"] == [None, None, 0.4, 0.95] and s["current"]["decision"] == "grasp_success"
    assert s["current"]["kind"] == "w" and s["result"]["column"] == "W_min"
    assert "SIMULATED" in _get(page.url).decode()


def test_a_retried_trial_replaces_its_failed_row(page):
    page(_run_event(done=[_row(1, 0, "failed")]))
    page({"event": "trial_end", "trial": 1, "status": "ok", "rows": [_row(1, 12.0)]})
    assert [(r["trial"], r["status"]) for r in _state(page)["rows"]] == [(1, "ok")]


def test_the_stream_starts_with_the_state_then_sends_what_follows(page):
    page(_run_event(source="simulated"))
    page({"event": "trial_start", "trial": 1, "rep": 1, "factors": {}, "n_trials": 4})
    stream = _Stream(page.url)
    kind, snap = stream.next()
    assert kind == "state" and snap["run"]["source"] == "simulated" and snap["current"]["trial"] == 1
    for i in range(5):
        page({"event": "force", "trial": 1, "t_s": i * 0.01, "force_N": float(i)})
    got: list[dict] = []
    while len(got) < 5:
        kind, batch = stream.next()
        assert kind == "events"
        got += batch["events"]
    assert [e["force_N"] for e in got] == [0.0, 1.0, 2.0, 3.0, 4.0]
    page(_run_event(source="peer"))                # a new run event: the client gets the whole state again
    kind, snap = stream.next()
    assert kind == "state" and snap["run"]["source"] == "peer" and snap["current"] is None
    page.close()                                   # closing ends the open stream
    assert stream.response.read() == b""


def test_a_stalled_or_closed_browser_costs_the_run_nothing(page):
    page(_run_event())
    page({"event": "trial_start", "trial": 1, "rep": 1, "factors": {}, "n_trials": 4})
    stalled = socket.create_connection(("127.0.0.1", page.port))     # asks for the stream, never reads it
    stalled.sendall(b"GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
    closed = _Stream(page.url)
    closed.next()
    closed.response.close()
    n = 50_000                                     # beyond every buffer: the state's log, the stalled socket's
    for i in range(n):
        page({"event": "force", "trial": 1, "t_s": i * 0.01, "force_N": 1.0 + (i % 7)})
    s = _state(page)                               # another browser still gets the whole picture
    assert s["current"]["n_samples"] == n and len(s["current"]["t_s"]) <= 20_000
    assert max(s["current"]["y"]) == 7.0
    page.close()                                   # returns with the stalled browser still connected
    stalled.close()


def test_a_broken_event_is_dropped_and_never_raised(page):
    page({"event": "force", "trial": 1})                              # no t_s, no force_N
    page({"event": "trial_end", "trial": "x", "rows": None})
    page({"event": "something new", "x": object()})
    assert page.dropped == 2
    page(_run_event())
    assert _state(page)["run"]["name"] == "pull_cone"


def test_the_page_is_read_only_and_for_this_machine(page):
    for method in ("POST", "PUT", "DELETE"):
        req = urllib.request.Request(page.url, data=b"x", method=method)
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(req, timeout=60)
        assert err.value.code == 405
    req = urllib.request.Request(page.url + "state", headers={"Host": "evil.example"})
    with pytest.raises(urllib.error.HTTPError) as err:          # DNS rebinding: another site's name is refused
        urllib.request.urlopen(req, timeout=60)
    assert err.value.code == 400
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(page.url + "static/../live_page.py", timeout=60)
    assert err.value.code == 404
    with pytest.raises(ConnectionRefusedError):                  # bound to 127.0.0.1, not to every address
        socket.create_connection(("127.0.0.2", page.port), timeout=60)


def test_a_taken_port_is_one_clear_error(page):
    with pytest.raises(InputError, match=f"--live-port {page.port}: cannot listen"):
        LivePage(port=page.port).start()


def test_a_detect_frame_is_drawn_with_its_handholds(page, tmp_path):
    depth = np.full((120, 160), 400, np.uint16)
    cv2.circle(depth, (80, 60), 20, 370, -1)
    np.save(tmp_path / "trial0001_depth00.npy", depth)
    holds = {"handholds": [{"id": 1, "centroid_px": [80, 60], "suitable": True, "table_id": 2,
                            "contour_px": [[60, 60], [80, 40], [100, 60], [80, 80]]}]}
    (tmp_path / "trial0001_depth00.handholds.json").write_text(json.dumps(holds))
    page({**_run_event(), "procedure": "detect"})
    page({"event": "frame", "trial": 1, "depth": str(tmp_path / "trial0001_depth00.npy"),
          "handholds": str(tmp_path / "trial0001_depth00.handholds.json")})
    assert _state(page)["frames"] == [{"index": 0, "trial": 1}]
    png = cv2.imdecode(np.frombuffer(_get(page.url + "frame/0.png"), np.uint8), cv2.IMREAD_COLOR)
    assert png.shape[1] >= 480                                        # enlarged to stay legible
    k = png.shape[1] // 160
    assert tuple(png[40 * k, 80 * k]) == (60, 200, 60)                # the outline, green: suitable
    with pytest.raises(urllib.error.HTTPError) as err:
        _get(page.url + "frame/7.png")
    assert err.value.code == 404


def test_a_map_trial_draws_its_relief_higher_warmer_with_its_handholds(page, tmp_path):
    relief = np.zeros((100, 140), np.float32)
    relief[:, :10] = np.nan                                           # cells no view reached: black
    cv2.circle(relief, (70, 50), 15, 40.0, -1)                        # a hold 40 mm proud of the wall
    np.save(tmp_path / "trial0001_map.npy", relief)
    holds = {"handholds": [{"id": 1, "centroid_px": [70, 50], "suitable": False, "table_id": 1,
                            "contour_px": [[55, 50], [70, 35], [85, 50], [70, 65]]}]}
    (tmp_path / "trial0001_map.handholds.json").write_text(json.dumps(holds))
    page({**_run_event(), "procedure": "map"})
    page({"event": "frame", "trial": 1, "depth": str(tmp_path / "trial0001_map.npy"),
          "handholds": str(tmp_path / "trial0001_map.handholds.json"), "relief": True})
    png = cv2.imdecode(np.frombuffer(_get(page.url + "frame/0.png"), np.uint8), cv2.IMREAD_COLOR).astype(int)
    k = png.shape[1] // 140
    hold, wall, unseen = png[50 * k, 64 * k], png[90 * k, 120 * k], png[50 * k, 5 * k]
    assert hold[2] > hold[0] and wall[0] > wall[2]                    # BGR: the hold red (near), the wall blue
    assert tuple(unseen) == (0, 0, 0)
    assert tuple(png[35 * k, 70 * k]) == (0, 140, 255)                # the outline, orange: not suitable


def test_a_map_wall_run_sends_its_map_and_the_page_draws_the_hold_on_it(tmp_path):
    from suregrip.protocol.loading import load_protocol, load_rig
    from suregrip.report.live.frame import frame_png
    from suregrip.runner.run import RunOptions, start_run

    events: list[dict] = []
    protocol, rig = load_protocol(REPO / "protocols" / "map_wall.yaml"), load_rig(REPO / "rigs" / "sim.yaml")
    result = start_run(protocol, rig, tmp_path / "out", 1, RunOptions(assume_yes=True, observers=[events.append]))
    assert result.status == "complete"
    frames = [e for e in events if e["event"] == "frame"]
    assert frames and all(e.get("relief") is True and e["depth"].endswith("_map.npy") for e in frames)
    for e in frames:
        (hold,) = json.loads(Path(e["handholds"]).read_text())["handholds"]       # the cone: one hold
        png = cv2.imdecode(np.frombuffer(frame_png(e["depth"], e["handholds"], relief=True), np.uint8),
                           cv2.IMREAD_COLOR).astype(int)
        relief = np.load(e["depth"])
        k = png.shape[1] // relief.shape[1]
        u, v = (int(round(x)) for x in hold["centroid_px"])
        top = png[v * k + k // 2, u * k + k // 2 + 10]                         # beside the centroid's cross
        assert top[2] > top[0], (top, hold)                                     # the cone's top drawn near: red


# --- a real run on the Mark-10 peer rig, watched in headless Chromium ------------------------------------------


class HeldPull:
    """A hand pull on the gauge peer that the test can hold: after each zero the tension rises to a new peak
    (8, 10, 12 … N) over rise_s and lets go, unless `hold` is set: then it stays at the peak until cleared."""

    def __init__(self, rise_s: float = 0.3) -> None:
        self.rise_s, self.hold = rise_s, threading.Event()
        self._t0, self._n, self._peak = time.monotonic(), 0, 8.0
        self._lock = threading.Lock()

    def restart(self, now_s: float | None = None) -> None:
        with self._lock:
            self._t0 = time.monotonic() if now_s is None else now_s
            self._peak, self._n = 8.0 + 2.0 * (self._n % 4), self._n + 1

    def force_N(self, now_s: float | None = None) -> float:
        now = time.monotonic() if now_s is None else now_s
        with self._lock:
            t = max(0.0, now - self._t0)
            if t <= self.rise_s:
                return self._peak * (t / self.rise_s) ** 1.3
            return self._peak if self.hold.is_set() else 0.05


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("chromium not installed (make test installs it: apt-get install chromium)")
    return exe


def _chromium_run(exe: str, url: str, profile: Path, *extra: str) -> subprocess.CompletedProcess:
    args = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-default-apps", f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
            "--window-size=1200,800", *extra, url]
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


class _Dumps:
    """The page as headless Chromium has it after its script ran (`--dump-dom`), one fresh profile per dump."""

    def __init__(self, exe: str, url: str, tmp: Path) -> None:
        self.exe, self.url, self.tmp, self.n = exe, url, tmp, 0

    def dom(self) -> str:
        self.n += 1
        r = _chromium_run(self.exe, self.url, self.tmp / f"profile{self.n}", "--dump-dom")
        assert r.returncode == 0, r.stderr[-2000:]
        console = [ln for ln in r.stderr.splitlines() if ":CONSOLE" in ln or "Uncaught" in ln]
        assert console == [], console
        return r.stdout


def _trace(dom: str) -> tuple[int | None, int]:
    """(trial, samples) of the running trial as the page shows them."""
    m = re.search(r'<section id="trial"[^>]*data-trial="(\d*)" data-samples="(\d+)"', dom)
    assert m, dom[:3000]
    return (int(m[1]) if m[1] else None), int(m[2])


def _peaks(dom: str) -> dict[int, float]:
    return {int(t): float(v) for t, v in re.findall(r'<li data-trial="(\d+)" data-value="([-\d.e]+)"', dom)}


def _live_protocol(tmp: Path) -> Path:
    """pull_cone.yaml at one incline, three pull angles, one repetition; a held pull may take its time."""
    text = (REPO / "protocols" / "pull_cone.yaml").read_text()
    for old, new in [("surface_incline_deg: [50, 60, 70]", "surface_incline_deg: [50]"),
                     ("pull_angle_deg: [0, 30, 60, 90]", "pull_angle_deg: [0, 30, 60]"),
                     ("repetitions: 4 ", "repetitions: 1 "), ("timeout_s: 30 ", "timeout_s: 900 ")]:
        assert old in text, old
        text = text.replace(old, new)
    p = tmp / "pull_cone.yaml"
    p.write_text(text)
    return p


def test_a_live_run_on_the_mark10_peer_rig_in_chromium(tmp_path):
    exe = _chromium()
    load = HeldPull()
    with Mark10Peer(load=load, unit="lbF") as gauge, \
            DynamixelPeer({1: "XL330-M288"}, obstacle_position={1: OBSTACLE_POSITION}) as servo:
        rig = tmp_path / "peers.yaml"
        rig.write_text(f"""name: peers
gripper: {REPO / 'rigs' / 'psg10.yaml'}
camera: {{driver: playback, files: [{RECORDING}]}}
gauge: {{driver: mark10, port: {gauge.port}, unit: null}}
servo: {{driver: dynamixel, port: {servo.port}, id: 1, open_position: 2048, close_position: 3072,
        grip_current_mA: 300, grip_detect_mA: 150}}
""")
        out = tmp_path / "out"
        child = PromptedRun([str(_live_protocol(tmp_path)), "--rig", str(rig), "--seed", "3", "--out", str(out),
                             "--live"], cwd=REPO)
        try:
            wait_until(lambda: re.search(r"http://127\.0\.0\.1:\d+/", child.output) or child.child.poll() is not None,
                       "the live page's URL")
            url = re.search(r"http://127\.0\.0\.1:\d+/", child.output)[0]
            child.answer_until(lambda: trial_ends(out) >= 2, "two trials done")     # it waits at trial 3's prompt
            (run,) = out.glob("*/*/journal.jsonl")
            done = {r["row"]["trial"]: r["row"]["peak_force_N"] for r in _journal(run) if r.get("event") == "trial_end"}
            load.hold.set()                                 # trial 3's pull will stay on the gauge until let go
            _answer_one(child)                              # trial 3's prompt: it starts
            dumps = _Dumps(exe, url, tmp_path)
            first: list[tuple[int | None, int]] = []
            wait_until(lambda: _running(first, dumps.dom(), done), "the page showing trial 3's first samples")
            trial, n_first = first[-1]
            later: list[tuple[int | None, int]] = []
            wait_until(lambda: _running(later, dumps.dom(), done) and later[-1][1] > n_first,
                       "a later dump with more samples of trial 3")
            starts = [r["trial"] for r in _journal(run) if r.get("event") == "trial_start"]
            assert later[-1][0] == trial == starts[-1]
            assert trial_ends(out) == 2, "trial 3 ended while the page was read"
            # the banner says what the run's manifest says: PEER for a peer rig, SIMULATED for a simulated one
            source = json.loads(next(out.glob("*/*/manifest.json")).read_text())["source"]
            dom = dumps.dom()
            assert f'data-source="{source}"' in dom
            banner = re.search(r'<div id="banner" class="banner [^"]*"( hidden="")?>([^<]*)</div>', dom)
            assert banner, dom[:2000]
            if source in ("peer", "simulated"):
                assert banner[1] is None and htmllib.unescape(banner[2]).startswith(source.upper())
            else:
                assert banner[1] is not None
            load.hold.clear()                               # let go: the pull detaches, the run ends
            assert child.finish() == 0, child.output[-2000:]
            assert "Traceback" not in child.output and "ERROR" not in child.output, child.output[-3000:]
        finally:
            load.hold.clear()
            if child.child.poll() is None:
                child.kill()
    df = pd.read_csv(next(out.glob("*/*/trials.csv")))
    assert list(df["status"]) == ["ok"] * 3


def _journal(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _answer_one(child: PromptedRun) -> None:
    """Answer the prompt the child waits at without waiting for its next one (a held pull shows none)."""
    os.write(child._master, b"\n")
    child.answered += 1


def _running(seen: list, dom: str, done: dict[int, float]) -> bool:
    """The dump shows a trial other than the finished ones running with samples, and the finished trials' peaks;
    `seen` gets its (trial, samples)."""
    trial, n = _trace(dom)
    seen.append((trial, n))
    if trial not in (None, *done) and n > 0:
        assert _peaks(dom) == pytest.approx(done), (_peaks(dom), done)
        return True
    return False


def test_ctrl_c_ends_the_run_and_the_page(tmp_path):
    out = tmp_path / "out"
    child = PromptedRun([str(_live_protocol(tmp_path)), "--seed", "3", "--out", str(out), "--live"], cwd=REPO)
    try:
        wait_until(lambda: re.search(r"http://127\.0\.0\.1:\d+/", child.output) or child.child.poll() is not None,
                   "the live page's URL")
        url = re.search(r"http://127\.0\.0\.1:\d+/", child.output)[0]
        child.answer_until(lambda: trial_ends(out) >= 1, "one trial done")
        state = json.loads(_get(url + "state"))
        assert state["run"]["source"] == "simulated" and [r["trial"] for r in state["rows"]] == [1]
        assert 'class="banner simulated">SIMULATED' in _get(url).decode()
        stream = _Stream(url)                         # a browser still attached when the run ends
        stream.next()
        assert child.interrupt() == 130, child.output[-2000:]
    finally:
        if child.child.poll() is None:
            child.kill()
    assert stream.response.read() == b""
    port = int(url.rsplit(":", 1)[1].strip("/"))
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=60)
