"""The simulated gauge says so, once, when a pull lies outside the inclines and pull angles it is
calibrated on (Table I: 50-70°, 0-90°), instead of passing a held-at-the-edge force off without a word."""

from __future__ import annotations

import logging
from types import SimpleNamespace

from suregrip.sim.calibration import calibration_note, protocol_calibration_note
from suregrip.sim.devices import SimGauge
from suregrip.sim.world import SimWorld
from tests.conftest import REPO, labrun

PULL = SimpleNamespace(kind="pull")


def test_calibration_note_names_the_level_and_the_range():
    assert calibration_note(60, 30) is None and calibration_note(50, 0) is None and calibration_note(70, 90) is None
    note = calibration_note(80, 30)
    assert "incline 80°" in note and "50-70°" in note and "\n" not in note
    assert "pull angle 120°" in calibration_note(60, 120)
    assert protocol_calibration_note({"surface_incline_deg": [50, 60, 70]}, {"pull_angle_deg": 0}) is None
    assert "incline 45°" in protocol_calibration_note({"surface_incline_deg": [45, 60]}, {})


def test_simulated_gauge_warns_once_outside_its_calibration(caplog):
    world = SimWorld(seed=1)
    gauge = SimGauge(world)
    world.gripper_closed = True
    with caplog.at_level(logging.WARNING, logger="suregrip.sim.world"):
        for trial, incline in enumerate([60, 80, 80, 80, 70], start=1):
            world.stage(trial, {"surface_incline_deg": incline, "pull_angle_deg": 0}, PULL)
            assert max(r.force_N for r in gauge.stream(3.0, 20.0)) > 0.2
    warned = [r.getMessage() for r in caplog.records if "outside" in r.getMessage()]
    assert len(warned) == 1 and "incline 80°" in warned[0]
    assert world.notes == warned and gauge.settings()["notes"] == warned
    assert gauge.settings()["calibrated_inclines_deg"] == [50, 70]


def test_a_run_outside_the_calibration_prints_the_note_once(tmp_path):
    text = (REPO / "protocols" / "pull_cone.yaml").read_text()
    text = text.replace("surface_incline_deg: [50, 60, 70]", "surface_incline_deg: [60, 80]")
    text = text.replace("pull_angle_deg: [0, 30, 60, 90]", "pull_angle_deg: [0]").replace("repetitions: 4",
                                                                                         "repetitions: 2")
    protocol = tmp_path / "pull_cone.yaml"
    protocol.write_text(text)
    r = labrun("run", str(protocol), "--yes", "--seed", "1", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr[-2000:]
    notes = [line for line in r.stderr.splitlines() if "outside the 50-70° of Table I" in line]
    assert len(notes) == 1 and "incline 80°" in notes[0]
