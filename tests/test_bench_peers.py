"""The runner on a rig of peers: real drivers, real client libraries, the devices' real bytes.

The pull protocol runs end to end on a Mark-10 (or Modbus) gauge peer, a Dynamixel peer and a
recorded camera, and leaves the same results files as on the simulated rig; a gauge unplugged
mid-pull fails that trial with device, port and cause, the run goes on as `on_error` says, the
driver reconnects, and nothing recorded before is lost.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pandas as pd
import pytest

from suregrip.sim.peers.dynamixel import DynamixelPeer
from suregrip.sim.peers.launch import OBSTACLE_POSITION
from suregrip.sim.peers.load import PullCycle
from suregrip.sim.peers.mark10 import Mark10Peer
from suregrip.sim.peers.modbus import ModbusPeer
from tests.conftest import REPO, labrun
from tests.waiting import wait_until

RECORDING = REPO / "rigs" / "recordings" / "cone60.db3"


def _protocol(tmp_path: Path, on_error: str = "pause") -> Path:
    """pull_cone.yaml with one repetition (12 trials), otherwise unchanged."""
    text = (REPO / "protocols" / "pull_cone.yaml").read_text()
    assert "repetitions: 4" in text and "on_error: pause" in text
    text = text.replace("repetitions: 4", "repetitions: 1").replace("on_error: pause", f"on_error: {on_error}")
    p = tmp_path / "pull_cone.yaml"
    p.write_text(text)
    return p


#: the servo peers answer from a thread of the test process: on this shared 2-core VM, busy with the other test
#: worker, a reply can come later than a real bus's 0.1 s (the driver's default), which would fail a trial on a
#: timeout that no device caused; these rigs give them a second
PEER_REPLY_TIMEOUT_S = 1.0


def _rig(tmp_path: Path, gauge: str, servo_port: str) -> Path:
    p = tmp_path / "peers.yaml"
    p.write_text(f"""name: peers
gripper: {REPO / 'rigs' / 'psg10.yaml'}
camera: {{driver: playback, files: [{RECORDING}]}}
gauge: {gauge}
servo: {{driver: dynamixel, port: {servo_port}, id: 1, open_position: 2048, close_position: 3072,
        grip_current_mA: 300, grip_detect_mA: 150, reply_timeout_s: {PEER_REPLY_TIMEOUT_S}}}
""")
    return p


def _run_dir(out: Path) -> Path:
    (run,) = [p for p in out.glob("*/*") if (p / "manifest.json").exists()]
    return run


def _files(run: Path) -> set[str]:
    return {str(p.relative_to(run)) for p in run.rglob("*") if p.is_file()}


@pytest.fixture
def servo():
    with DynamixelPeer({1: "XL330-M288"}, obstacle_position={1: OBSTACLE_POSITION}) as peer:
        yield peer


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("sim")
    r = labrun("run", str(_protocol(tmp)), "--yes", "--seed", "3", "--out", str(tmp / "out"))
    assert r.returncode == 0, r.stderr[-2000:]
    return _run_dir(tmp / "out")


def _same_results_as_sim(run: Path, sim_run: Path) -> pd.DataFrame:
    assert _files(run) == _files(sim_run)
    df, ref = pd.read_csv(run / "trials.csv"), pd.read_csv(sim_run / "trials.csv")
    assert list(df.columns) == list(ref.columns)
    assert list(df["trial"]) == list(ref["trial"])
    assert (df[["surface_incline_deg", "pull_angle_deg", "fingers"]].values
            == ref[["surface_incline_deg", "pull_angle_deg", "fingers"]].values).all()
    for f in sorted((run / "samples").iterdir()):
        s, r = pd.read_parquet(f), pd.read_parquet(sim_run / "samples" / f.name)
        assert list(s.columns) == list(r.columns) and len(s) > 5
        assert s["t_s"].is_monotonic_increasing
    return df


def test_pull_protocol_on_a_mark10_and_dynamixel_rig(tmp_path, servo, sim_run):
    # no scatter: the peaks a seeded PullCycle draws depend on how many noise samples the peer took before
    # (its thread's timing), so a scattered peak is not reproducible; every pull here peaks at 12 N
    load = PullCycle(peak_N=12.0, scatter=0.0, rise_s=0.3, seed=5)
    with Mark10Peer(load=load, unit="lbF") as gauge:
        rig = _rig(tmp_path, f"{{driver: mark10, port: {gauge.port}, unit: null}}", servo.port)
        check = labrun("rig", "check", str(rig), "--json")
        assert check.returncode == 0, check.stdout + check.stderr
        devices = {d["role"]: d for d in json.loads(check.stdout)["devices"]}
        assert "Mark-10" in devices["gauge"]["identity"] and "XL330" in devices["servo"]["identity"]
        r = labrun("run", str(_protocol(tmp_path)), "--rig", str(rig), "--yes", "--seed", "3",
                   "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr[-2000:]
    run = _run_dir(tmp_path / "out")
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["simulated"] is False
    gauge_id, servo_id = manifest["devices"]["gauge"], manifest["devices"]["servo"]
    assert "Mark-10" in gauge_id["identity"] and "Dynamixel" in servo_id["identity"]
    assert gauge_id["source"] == servo_id["source"] == "peer"
    assert gauge_id["model"] == "M5-100" and gauge_id["unit"] == "lbF" and "rate_hz" in gauge_id
    assert servo_id["ids"] == [1] and servo_id["model"] == "XL330-M288" and servo_id["position_pulses"] is not None
    df = _same_results_as_sim(run, sim_run)
    assert (df["status"] == "ok").all(), df[["trial", "error"]]
    # the gauge spoke lbF with tension negative; the run holds positive newtons at the peer's 12 N peak: at
    # most one AOUT125 line (8 ms of a 0.3 s rise, 3.5 %) short of it, give or take noise and 0.01 lbF
    assert df["peak_force_N"].between(11.4, 12.1).all(), df["peak_force_N"]
    assert b"AOUT" in gauge.received and b"Z\r" in gauge.received
    assert servo.value(1, 116, 4) == 2048                    # goal position: let go after the last pull
    assert "PEER rig" in r.stdout                            # the run's own summary says where its values came from
    # the report banners it as PEER (HTML, PDF header, LaTeX) and never as a measurement or a simulation
    rep = labrun("report", str(run), "--out", str(tmp_path / "report"), "--format", "html,tex")
    assert rep.returncode == 0, rep.stderr
    html = (tmp_path / "report" / "report.html").read_text()
    assert 'id="banner-peer"' in html and ">PEER<" in html and 'id="banner-simulated"' not in html
    assert "PEER DATA" in html                               # weasyprint's page header
    tex = (tmp_path / "report" / "latex" / "report.tex").read_text()
    assert "PEER data from protocol peers" in tex and "SIMULATED" not in tex


def test_pull_protocol_on_a_modbus_rig(tmp_path, servo, sim_run):
    with ModbusPeer("tcp", load=PullCycle(peak_N=20.0, rise_s=0.3, seed=6)) as gauge:
        rig = _rig(tmp_path, f"{{driver: modbus, transport: tcp, host: 127.0.0.1, tcp_port: {gauge.tcp_port}, "
                             "tare_address: 10}", servo.port)
        r = labrun("run", str(_protocol(tmp_path)), "--rig", str(rig), "--yes", "--seed", "3",
                   "--out", str(tmp_path / "out"))
        tares = gauge.tares
    assert r.returncode == 0, r.stderr[-2000:]
    df = _same_results_as_sim(_run_dir(tmp_path / "out"), sim_run)
    assert (df["status"] == "ok").all(), df[["trial", "error"]]
    assert df["peak_force_N"].between(13.0, 30.0).all()
    assert tares >= len(df)                                   # zeroed before every pull


#: AOUT lines into the pull when the cable comes out: the runner streams at 100 Hz (AOUT125), so 25 lines
#: are 0.2 s into a pull whose load rises for 0.6 s, whatever the machine's speed
UNPLUG_AFTER_LINES = 25


def _unplug_during_pull(peer: Mark10Peer, nth_zero: int, out: Path | None) -> threading.Thread | None:
    """Pull the gauge's cable UNPLUG_AFTER_LINES stream lines into the pull that the nth zero starts (the peer
    does it itself, counting its lines); with `out`, plug it back once the run's journal records that trial's
    error (None: the test plugs it back itself)."""
    peer.unplug_mid_pull = (nth_zero, UNPLUG_AFTER_LINES)
    if out is None:
        return None

    def trial_failed() -> bool:
        for journal in out.glob("*/*/journal.jsonl"):
            for line in journal.read_text().splitlines():
                event = json.loads(line)
                if event["event"] == "trial_error" and event["trial"] == nth_zero:
                    return True
        return False

    def act() -> None:
        wait_until(trial_failed, f"trial {nth_zero} to fail with the cable out")
        peer.link.replug()

    t = threading.Thread(target=act, daemon=True)
    t.start()
    return t


@pytest.mark.parametrize("on_error", ["skip", "abort"])
def test_gauge_unplugged_mid_pull(tmp_path, servo, on_error):
    with Mark10Peer(load=PullCycle(peak_N=12.0, rise_s=0.6, seed=7)) as gauge:
        rig = _rig(tmp_path, f"{{driver: mark10, port: {gauge.port}}}", servo.port)
        watcher = _unplug_during_pull(gauge, nth_zero=3, out=tmp_path / "out")
        r = labrun("run", str(_protocol(tmp_path, on_error)), "--rig", str(rig), "--yes", "--seed", "3",
                   "--out", str(tmp_path / "out"))
        watcher.join(60)
        assert gauge.unplug_mid_pull is None and gauge.zeros >= 3      # the cable did come out, in trial 3
    run = _run_dir(tmp_path / "out")
    df = pd.read_csv(run / "trials.csv")
    manifest = json.loads((run / "manifest.json").read_text())
    failed = df[df["status"] == "failed"]
    # trial 3 lost its gauge mid-pull; the trial after it may start before the cable is back: it fails too
    assert list(failed["trial"]) in ([3], [3, 4]), df[["trial", "status", "error"]]
    for error in failed["error"]:
        assert "mark-10" in error.lower() and gauge.port in error and "disconnect" in error.lower()
    assert (df[df["trial"] < 3]["status"] == "ok").all()
    # what the gauge sent before the cable came out is kept
    partial = pd.read_parquet(run / "samples" / "trial0003_force.parquet")
    assert len(partial) > 3 and partial["force_N"].max() > 0.2
    events = [json.loads(line) for line in (run / "journal.jsonl").read_text().splitlines()]
    assert sum(e["event"] == "trial_end" for e in events) == len(df)
    if on_error == "skip":
        assert r.returncode == 1 and "--retry-failed" in r.stderr, r.stderr[-2000:]   # a trial failed: exit 1
        assert manifest["status"] == "complete" and len(df) == 12
        assert (df[df["trial"] > failed["trial"].max()]["status"] == "ok").all()   # the driver reconnected
    else:
        assert manifest["status"] == "aborted" and len(df) == 3
        assert "on_error: abort" in r.stderr


def test_on_error_pause_asks_the_operator_and_retries(tmp_path, servo):
    """At a terminal, `on_error: pause` waits for the operator to fix the gauge, then runs the trial again."""
    import os
    import subprocess
    import sys

    text = _protocol(tmp_path).read_text()
    text = text[: text.index("instructions:")] + text[text.index("# Inputs of the threshold"):]
    proto = tmp_path / "pull_cone.yaml"
    proto.write_text(text)
    with Mark10Peer(load=PullCycle(peak_N=12.0, rise_s=0.6, seed=8)) as gauge:
        rig = _rig(tmp_path, f"{{driver: mark10, port: {gauge.port}}}", servo.port)
        _unplug_during_pull(gauge, nth_zero=2, out=None)     # stays out until the operator fixes it
        master, slave = os.openpty()                 # the operator's terminal
        exe = Path(sys.executable).with_name("labrun")
        proc = subprocess.Popen([str(exe), "run", str(proto), "--rig", str(rig), "--seed", "3",
                                 "--out", str(tmp_path / "out")], stdin=slave, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, env=dict(os.environ, COLUMNS="200"))
        os.close(slave)
        err: list[str] = []

        def read_stderr() -> None:               # raw reads: the prompt ends without a newline
            while chunk := os.read(proc.stderr.fileno(), 4096):
                err.append(chunk.decode(errors="replace"))

        reader = threading.Thread(target=read_stderr, daemon=True)
        reader.start()

        def said() -> str:
            return " ".join("".join(err).split())

        try:
            wait_until(lambda: "press Enter to retry" in said(), "the operator prompt")
        except AssertionError:
            raise AssertionError(said()[-2000:]) from None
        gauge.link.replug()                          # the operator plugs the cable back in
        os.write(master, b"\n")
        out, _ = proc.communicate(timeout=90)
        reader.join(5)
        os.close(master)
    assert proc.returncode == 0, "".join(err)[-2000:]
    run = _run_dir(tmp_path / "out")
    df = pd.read_csv(run / "trials.csv")
    assert len(df) == 12 and (df["status"] == "ok").all(), df[["trial", "status", "error"]]
    events = [json.loads(line) for line in (run / "journal.jsonl").read_text().splitlines()]
    errors = [e for e in events if e["event"] == "trial_error"]
    assert [e["trial"] for e in errors] == [2] and "disconnect" in errors[0]["error"]


def test_a_gauge_that_stays_gone_stops_the_run_and_retry_failed_redoes_its_trials(tmp_path, servo):
    """Three trials in a row failing on the gauge stop the run (exit 1, how to go on); once the gauge is back,
    `resume --retry-failed` redoes exactly those trials and the rest, and the journal keeps the failed attempts."""
    with Mark10Peer(load=PullCycle(peak_N=12.0, rise_s=0.6, seed=9)) as gauge:
        rig = _rig(tmp_path, f"{{driver: mark10, port: {gauge.port}}}", servo.port)
        _unplug_during_pull(gauge, nth_zero=3, out=None)         # the cable stays out until replugged
        r = labrun("run", str(_protocol(tmp_path, "skip")), "--rig", str(rig), "--yes", "--seed", "3",
                   "--out", str(tmp_path / "out"))
        run = _run_dir(tmp_path / "out")
        assert r.returncode == 1, r.stderr[-2000:]
        assert "3 trials in a row failed on a device" in r.stderr and f"labrun resume {run} --retry-failed" in r.stderr
        manifest = json.loads((run / "manifest.json").read_text())
        assert manifest["status"] == "stopped" and manifest["source"] == "peer"
        stopped = pd.read_csv(run / "trials.csv")
        assert list(stopped["trial"]) == [1, 2, 3, 4, 5], stopped[["trial", "status"]]
        assert list(stopped["status"]) == ["ok", "ok", "failed", "failed", "failed"]
        still_out = labrun("resume", str(run), "--yes")      # the gauge is still gone: nothing changes
        assert still_out.returncode == 2 and len(still_out.stderr.strip().splitlines()) == 1, still_out.stderr
        assert "the run is as it was" in still_out.stderr
        gauge.link.replug()
        plain = labrun("resume", str(run), "--yes")          # without --retry-failed the failed trials stay failed
        assert plain.returncode == 1 and "--retry-failed" in plain.stderr, plain.stderr[-2000:]
        assert list(pd.read_csv(run / "trials.csv")["status"]).count("failed") == 3
        r = labrun("resume", str(run), "--yes", "--retry-failed")
    assert r.returncode == 0, r.stderr[-2000:]
    df = pd.read_csv(run / "trials.csv")
    assert list(df["trial"]) == list(range(1, 13)) and (df["status"] == "ok").all(), df[["trial", "status", "error"]]
    events = [json.loads(line) for line in (run / "journal.jsonl").read_text().splitlines()]
    ends = [e for e in events if e["event"] == "trial_end"]
    ok = [e["trial"] for e in ends if e["row"]["status"] == "ok"]
    assert sorted(ok) == list(range(1, 13))                               # each trial ok exactly once
    failed = [e["trial"] for e in ends if e["row"]["status"] == "failed"]
    assert failed[:3] == [3, 4, 5] and set(failed) <= {3, 4, 5}          # the failed attempts are kept
    assert json.loads((run / "manifest.json").read_text())["status"] == "complete"


def test_a_device_error_reaches_the_live_views_as_a_note_in_its_trial(tmp_path, servo):
    """What the operator is told about a failed trial is also a `note` run event, between that trial's start and
    end, so the live page shows it (contracts §4.12)."""
    from suregrip.protocol.loading import load_protocol, load_rig
    from suregrip.runner.run import RunOptions, start_run

    events: list[dict] = []
    with Mark10Peer(load=PullCycle(peak_N=12.0, rise_s=0.6, seed=9)) as gauge:
        rig = _rig(tmp_path, f"{{driver: mark10, port: {gauge.port}}}", servo.port)
        _unplug_during_pull(gauge, nth_zero=3, out=None)
        result = start_run(load_protocol(_protocol(tmp_path, "skip")), load_rig(rig), tmp_path / "out", 3,
                           RunOptions(assume_yes=True, observers=[events.append]))
    assert result.status == "stopped"
    names = [(e["event"], e.get("trial")) for e in events]
    notes = [e["text"] for e in events if e["event"] == "note"]
    assert [n for n in notes if n.startswith("trial 3 failed")], notes
    start, end = names.index(("trial_start", 3)), names.index(("trial_end", 3))
    assert any(names[i][0] == "note" and events[i]["text"].startswith("trial 3 failed") for i in range(start, end))


def test_a_gauge_that_cannot_open_leaves_a_run_that_says_it_never_started(tmp_path):
    rig = _rig(tmp_path, f"{{driver: mark10, port: {tmp_path / 'no-such-port'}}}", str(tmp_path / "no-servo"))
    r = labrun("run", str(_protocol(tmp_path)), "--rig", str(rig), "--yes", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "did not start" in r.stderr, r.stderr
    manifest = json.loads((_run_dir(tmp_path / "out") / "manifest.json").read_text())
    assert manifest["status"] == "failed_to_start" and "no-such-port" in manifest["error"]


def test_a_peer_rig_that_cannot_open_says_peer_in_its_manifest_as_in_the_catalogue(tmp_path):
    """A run whose devices never opened is labelled by its rig file: a port where `labrun peer` serves is
    a peer's, in the manifest as in `labrun runs` (which used to say peer while the manifest said measured)."""
    absent = f"/tmp/suregrip/absent-{tmp_path.name}"
    rig = _rig(tmp_path, f"{{driver: mark10, port: {absent}}}", f"{absent}-servo")
    r = labrun("run", str(_protocol(tmp_path)), "--rig", str(rig), "--yes", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "did not start" in r.stderr, r.stderr
    manifest = json.loads((_run_dir(tmp_path / "out") / "manifest.json").read_text())
    assert manifest["status"] == "failed_to_start" and manifest["source"] == "peer"
    listed = json.loads(labrun("runs", str(tmp_path / "out"), "--json").stdout)
    assert [row["source"] for row in listed] == ["peer"]
    checked = labrun("validate", str(_protocol(tmp_path)), "--rig", str(rig))          # and so does validate
    assert checked.returncode == 0 and checked.stdout.rstrip().endswith("(peer gauge, servo)"), checked.stdout


def _grip_state_on_the_limb_peer(tmp_path: Path, bus_port: str) -> tuple[Path, Path]:
    """grip_state.yaml with 1 s lines instead of 5 s and 3 repetitions (12 trials, past the 9 lines of 20 mm the leg
    has room for from its start), and bench-limb.yaml pointed at the peer."""
    text = (REPO / "protocols" / "grip_state.yaml").read_text()
    assert "duration_s: 5.0" in text and "repetitions: 5" in text and "move_mm: [0.0, 20.0, 0.0]" in text
    protocol = tmp_path / "grip_state.yaml"
    protocol.write_text(text.replace("duration_s: 5.0", "duration_s: 1.0").replace("repetitions: 5", "repetitions: 3"))
    rig_text = (REPO / "rigs" / "bench-limb.yaml").read_text()
    assert rig_text.count("/tmp/suregrip/dynamixel") == 2
    rig = tmp_path / "bench-limb.yaml"
    assert rig_text.count("reply_timeout_s: 0.1") == 1
    rig.write_text(rig_text.replace("/tmp/suregrip/dynamixel", bus_port)
                   .replace("gripper: psg10.yaml", f"gripper: {REPO / 'rigs' / 'psg10.yaml'}")
                   .replace("reply_timeout_s: 0.1", f"reply_timeout_s: {PEER_REPLY_TIMEOUT_S}"))
    return protocol, rig


def test_grip_state_runs_every_trial_on_the_dynamixel_leg(tmp_path):
    """Each trial is one 20 mm line up the wall from the same start pose: the leg goes back after each, so every
    trial ends ok (the leg had room for 9 lines when it never came back) and the leg ends where it began."""
    servos = {1: "XL330-M288", 2: "XM430-W350", 3: "XM430-W350", 4: "XM430-W350"}   # as `labrun peer dynamixel`
    with DynamixelPeer(servos, obstacle_position={1: OBSTACLE_POSITION}) as bus:
        protocol, rig = _grip_state_on_the_limb_peer(tmp_path, bus.port)
        start = [bus.value(i, 132, 4, signed=True) for i in (2, 3, 4)]          # Present Position
        r = labrun("run", str(protocol), "--rig", str(rig), "--yes", "--out", str(tmp_path / "out"))
        end = [bus.value(i, 132, 4, signed=True) for i in (2, 3, 4)]
    assert r.returncode == 0, r.stderr[-3000:]
    run = _run_dir(tmp_path / "out")
    assert json.loads((run / "manifest.json").read_text())["status"] == "complete"
    df = pd.read_csv(run / "trials.csv")
    assert len(df) == 12 and (df["status"] == "ok").all(), df[["trial", "status", "error"]]
    assert sorted(df["case"].value_counts().tolist()) == [3, 3, 3, 3]
    assert all(abs(a - b) <= 2 for a, b in zip(start, end, strict=True)), (start, end)   # back at its start
