"""The terminal view of a run: it keeps showing the run whatever values its events carry."""

from __future__ import annotations

import io
import math

from rich.console import Console

from suregrip.report.live_terminal import TerminalView


def test_a_grip_state_trial_with_w_not_yet_known_is_shown():
    """W is NaN until its first window fills (a peer rig's first samples): the view shows it, it does not stop."""
    out = io.StringIO()
    view = TerminalView(Console(file=out, width=120, force_terminal=False))
    view({"event": "run", "name": "grip_state", "procedure": "grip_state", "factors": ["case"], "n_trials": 2,
          "done": [], "source": "peer"})
    view({"event": "trial_start", "trial": 1, "rep": 1, "factors": {"case": "A"}, "n_trials": 2})
    view({"event": "w", "trial": 1, "t_s": 0.0, "W": math.nan, "decision": None})
    assert view.now.startswith("trial 1/2") and "W - " in view.now
    for w in (math.nan, 0.2, 0.9, 1.4, -0.1):
        view({"event": "w", "trial": 1, "t_s": 0.1, "W": w, "decision": None})
    assert view.now.startswith("trial 1/2") and "W -0.10" in view.now
    view.close()
