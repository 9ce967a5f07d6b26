"""What one run folder holds once read back: the store's record, shared by analysis and report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd


@dataclass
class RunData:
    """One run folder as read from disk (suregrip.store.reading.load_runs)."""

    path: Path
    manifest: dict
    trials: pd.DataFrame
    procedure: str               # pull | detect | slope | evaluate | grip_state | map
    protocol: str                # protocol name (pull_cone, finger_combinations, ...)
    simulated: bool
    source: str                  # measured | published | peer (what the manifest's `source` says)
    n_failed: int = 0            # trials with status failed/aborted, left out of every table
    samples_dir: Path | None = None
    messages: list[str] = field(default_factory=list)   # problems found while reading (no trials.csv, ...)
    excluded_trials: dict[int, str] = field(default_factory=dict)   # trial -> reason (labrun exclude --trial)
    excluded: str | None = None                         # reason the whole run is left out (labrun exclude)
    notes: list[dict] = field(default_factory=list)     # {"trial": int | None, "text": str, "time": float}
    peer: bool = False                                  # its devices were protocol peers (labrun peer), not hardware

    @property
    def kind(self) -> str:
        """The source class runs are kept apart by: published, simulated, peer or measured."""
        if self.source == "published":
            return "published"
        if self.simulated:
            return "simulated"
        return "peer" if self.peer or self.source == "peer" else "measured"
