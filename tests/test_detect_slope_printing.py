"""`labrun detect` slopes beside the threshold: two decimals in the JSON, and the table (whole degrees) names
the contacts that fall short of θ_s,min although they are shown rounded to it (issue 17)."""

from __future__ import annotations

import json
import math

from tests.conftest import labrun


def test_slopes_have_two_decimals_and_the_table_marks_the_threshold(tmp_path):
    frame = tmp_path / "cone60.npy"
    assert labrun("render", "cone60", str(frame), "--seed", "3").returncode == 0
    r = labrun("detect", str(frame))
    assert r.returncode == 0, r.stderr
    fingers = [f for h in json.loads(r.stdout)["handholds"] for f in h["fingers"] if f["slope_deg"] is not None]
    assert fingers and all(round(f["slope_deg"], 2) == f["slope_deg"] for f in fingers)
    assert any(round(f["slope_deg"], 1) != f["slope_deg"] for f in fingers)       # more than one decimal
    # a threshold just above an observed slope that the table's whole degrees round up to it
    near = next((f for f in fingers if f["observed"] and 0.5 < f["slope_deg"] % 1 < 0.99), None)
    assert near is not None, fingers
    theta = math.ceil(near["slope_deg"])
    t = labrun("detect", str(frame), "--table", "--theta-min-deg", str(theta))
    assert t.returncode == 0, t.stderr
    line = [x for x in t.stdout.splitlines() if x.startswith("below θ_s,min")]
    assert len(line) == 1 and f"f{near['finger']} {near['slope_deg']:.2f}°" in line[0] and f"{theta}°" in line[0]
    j = labrun("detect", str(frame), "--theta-min-deg", str(theta))
    again = [f for h in json.loads(j.stdout)["handholds"] for f in h["fingers"] if f["finger"] == near["finger"]]
    assert any(f["slope_deg"] == near["slope_deg"] and f["qualifies"] is False for f in again)
