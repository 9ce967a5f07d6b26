"""What the analysis hands to the reporter: tables, thresholds with their rules, and the runs behind them.

The reporter renders these and nothing else, so every number in a report is computed here from run
folders (measured, simulated or the papers' published values).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from suregrip.store.record import RunData

__all__ = ["AnalysisResult", "RunData", "TableResult", "Threshold"]


@dataclass
class Threshold:
    """A re-derived threshold and how it was obtained, for the report to print beside the value."""

    name: str                    # key of docs/contracts.md §4.5, e.g. "theta_s_min_deg"
    value: float | None          # None: the data it needs is absent
    rule: str                    # the rule in words, e.g. "smallest inclination whose weakest pull angle ..."
    inputs: dict = field(default_factory=dict)
    interval: tuple[float, float] | None = None   # for W_th: the gap it lies in
    margin: float | None = None
    note: str | None = None      # e.g. "no rule separates the sets; the rule with fewest errors"
    overlap: bool = False
    sf_range: tuple[float, float] | None = None   # safety factors that leave the value unchanged
    published: float | None = None                # the paper's value, for comparison
    published_note: str | None = None             # where the published value comes from, if not printed as is
    undetermined: str | None = None               # why there is no value although there is data: a designed cell
                                                  # it needs was never run ("not determined", not a number)


@dataclass
class TableResult:
    key: str                     # table_i, table_ii, table_iii, table_iv, samples, grip_state
    title: str
    frame: pd.DataFrame          # the table as it should be printed (columns named for people, units in names)
    notes: list[str] = field(default_factory=list)   # e.g. where the paper's printed columns disagree
    runs: list[Path] = field(default_factory=list)   # run folders it came from
    summary: dict[str, float] = field(default_factory=dict)  # e.g. mean and max errors, for the text around it
    wide: pd.DataFrame | None = None  # the paper's layout where it differs from `frame` (Table I: θ_s × θ_p)
    keys: list[str] = field(default_factory=list)     # columns of `frame` that identify a row (joins compare on them)
    measured: list[str] | None = None                  # columns of measured quantities (differences are shown)


@dataclass
class AnalysisResult:
    runs: list[RunData]
    tables: dict[str, TableResult]
    thresholds: dict[str, Threshold]
    messages: list[str] = field(default_factory=list)  # data problems (failed trials left out, ...)
    pooling: list[str] = field(default_factory=list)   # what was pooled that a reader must know (same data twice, ...)
    excluded: list[str] = field(default_factory=list)  # runs and trials left out by labrun exclude / --exclude
    incomplete: list[str] = field(default_factory=list)  # runs that did not finish their design, levels never run

    @property
    def simulated(self) -> bool:
        return any(r.simulated for r in self.runs)

    @property
    def peer(self) -> bool:
        """Some runs were made on protocol peers (labrun peer): real bytes, but no instrument measured anything."""
        return any(r.kind == "peer" for r in self.runs)

    @property
    def published(self) -> bool:
        return any(r.source == "published" for r in self.runs)
