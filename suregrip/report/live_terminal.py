"""The run as the operator sees it in the terminal: progress, the measurement as it happens, a running table.

A run event observer (suregrip/runner/events.py). The live region at the bottom holds the progress bar, the
running trial (force now and peak so far during a pull, W_n and its sparkline in grip state) and the factor
cells so far (n, mean ± SD). Each finished trial leaves one permanent line above it. While the operator reads
and answers a prompt the region steps aside (`step_aside`), so nothing redraws over an instruction.
"""

from __future__ import annotations

import contextlib
import math
import statistics
from collections.abc import Iterator

from rich.console import Console, Group
from rich.live import Live
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

#: per procedure kind: the column each trial's result is read from, its short name and its unit
RESPONSE: dict[str, tuple[str, str, str]] = {
    "pull": ("peak_force_N", "F_p", "N"),
    "evaluate": ("peak_force_N", "F_p", "N"),
    "slope": ("slope_deg", "slope", "°"),
    "detect": ("error_mm", "error", "mm"),
    "grip_state": ("W_min", "W_min", ""),
    "map": ("GR", "GR", ""),
}
SPARK = "▁▂▃▄▅▆▇█"
MAX_CELL_ROWS = 12            # the running table shows the cells seen last, at most this many


def trial_result(kind: str, row: dict) -> float | None:
    """The trial's result as one number (detect: distance of the found centroid from the true one)."""
    if kind == "detect":
        try:
            return math.dist([row["x_mm"], row["y_mm"], row["z_mm"]], [row["gt_x_mm"], row["gt_y_mm"], row["gt_z_mm"]])
        except (KeyError, TypeError):
            return None
    v = row.get(RESPONSE.get(kind, ("", "", ""))[0])
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) else None


def _spark(values: list[float], width: int = 24) -> str:
    """The last `width` values in [0, 1] as bars; a value not yet known (NaN: W before its window fills) is a gap."""
    tail = values[-width:]
    return "".join(SPARK[min(7, max(0, int(v * 8)))] if math.isfinite(v) else " " for v in tail)


class TerminalView:
    """Observer of run events that draws the live region on a rich console."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeRemainingColumn(), console=console)
        self.task = None
        self.kind = "pull"
        self.factors: list[str] = []
        self.now = ""                       # the running trial's line
        self.cells: dict[tuple, list[float]] = {}
        self.n_trials = 0
        self._trial_label = ""
        self._peak = 0.0
        self._w: list[float] = []
        self._live: Live | None = None

    # the region ------------------------------------------------------------------------------------
    def _cells_table(self) -> Table:
        name, unit = RESPONSE.get(self.kind, ("", "result", ""))[1:]
        table = Table(box=None, pad_edge=False, show_edge=False, header_style="dim")
        for f in self.factors:
            table.add_column(f, justify="right")
        table.add_column("n", justify="right")
        table.add_column(f"{name} mean ± SD" + (f" ({unit})" if unit else ""), justify="right")
        for key, vals in list(self.cells.items())[-MAX_CELL_ROWS:]:
            sd = f" ± {statistics.stdev(vals):.2f}" if len(vals) > 1 else ""
            table.add_row(*[str(k) for k in key], str(len(vals)), f"{statistics.fmean(vals):.2f}{sd}" if vals else "-")
        return table

    def __rich__(self) -> Group:
        parts = [self.progress, self.now]
        if self.cells:
            parts.append(self._cells_table())
        return Group(*parts)

    def _start(self) -> None:
        if self._live is None:
            self._live = Live(self, console=self.console, transient=True, refresh_per_second=8,
                              redirect_stdout=False, redirect_stderr=False)
            self._live.start()

    @contextlib.contextmanager
    def step_aside(self) -> Iterator[None]:
        """The region leaves the screen while the operator reads and answers; it comes back after."""
        live = self._live
        if live is not None:
            live.stop()
            self._live = None
        yield                     # an interrupted prompt (Ctrl-C, Ctrl-D) leaves it off: nothing draws after it
        if live is not None:
            self._start()

    def close(self) -> None:
        if self._live is not None:
            self._live.stop()
            self._live = None

    # events ----------------------------------------------------------------------------------------
    def __call__(self, event: dict) -> None:
        handler = getattr(self, "_on_" + str(event.get("event")), None)
        if handler is not None:
            handler(event)

    def _on_run(self, ev: dict) -> None:
        self.kind, self.factors, self.n_trials = ev["procedure"], list(ev["factors"]), ev["n_trials"]
        done = {r.get("trial") for r in ev["done"]}
        source = str(ev.get("source") or "measured")
        label = escape(ev["name"]) + ("" if source == "measured" else f" [reverse] {source.upper()} [/]")
        self.task = self.progress.add_task(label, total=ev["n_trials"], completed=len(done))
        for row in ev["done"]:
            self._add(row)
        self._start()

    def _on_trial_start(self, ev: dict) -> None:
        self._trial_label = " ".join(f"{k}={v}" for k, v in ev["factors"].items())
        self._peak, self._w = 0.0, []
        self.now = f"trial {ev['trial']}/{ev['n_trials']} rep {ev['rep']} {escape(self._trial_label)}"

    def _on_force(self, ev: dict) -> None:
        self._peak = max(self._peak, ev["force_N"])
        self.now = (f"trial {ev['trial']}/{self.n_trials} {escape(self._trial_label)}  "
                    f"F = [bold]{ev['force_N']:7.2f} N[/]  peak [bold]{self._peak:7.2f} N[/]")

    def _on_w(self, ev: dict) -> None:
        self._w.append(ev["W"])
        said = f" → {ev['decision']}" if ev.get("decision") else ""
        self.now = (f"trial {ev['trial']}/{self.n_trials} {escape(self._trial_label)}  "
                    f"W {ev['W']:.2f} {_spark(self._w)}{said}".replace("W nan", "W -"))   # not yet known

    def _on_live(self, ev: dict) -> None:
        self.now = f"trial {ev['trial']}/{self.n_trials} {escape(self._trial_label)}  {escape(ev['text'])}"

    def _on_trial_end(self, ev: dict) -> None:
        rows = ev["rows"]
        for row in rows:
            self._add(row)
        if self.task is not None:
            self.progress.advance(self.task)
        self.now = ""
        self.console.print(self._result_line(ev["trial"], ev["status"], rows))

    def _on_run_end(self, ev: dict) -> None:
        self.close()

    def _add(self, row: dict) -> None:
        if row.get("status") != "ok":
            return
        value = trial_result(self.kind, row)
        key = tuple(row.get(f) for f in self.factors)
        self.cells.setdefault(key, [])
        if value is not None:
            self.cells[key].append(value)

    def _result_line(self, trial: int, status: str, rows: list[dict]) -> str:
        head = f"trial {trial}/{self.n_trials} {escape(self._trial_label)}"
        if status != "ok":
            return f"{head}  [red]failed[/]: {escape(str(rows[0].get('error')))}"
        name, unit = RESPONSE.get(self.kind, ("", "result", ""))[1:]
        values = [v for v in (trial_result(self.kind, r) for r in rows) if v is not None]
        if not values:
            return f"{head}  [green]ok[/]"
        shown = f"{values[0]:.2f}" if len(values) == 1 else f"{min(values):.2f}–{max(values):.2f} ({len(values)} rows)"
        return f"{head}  [green]ok[/]  {name} = [bold]{shown}{(' ' + unit) if unit else ''}[/]"
