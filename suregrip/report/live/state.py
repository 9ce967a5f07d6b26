"""What the live page knows of a run: everything so far, kept server-side so a page opened mid-run shows it.

The runner hands each run event (suregrip/runner/events.py) to `RunState.apply` from its own thread; the page's
server reads `snapshot()` (the whole picture) and `since(seq)` (the events after a point, for the stream). The
state is bounded whatever the run's length: the running trial keeps at most MAX_SAMPLES samples (thinned by two
when full; the count of samples received stays exact), the event log for the stream holds the last LOG_EVENTS
events (a client further behind gets a fresh snapshot instead), notes and frames the last few. Finished trials
keep every row: a run's table is what the page is for, and a protocol is bounded (contracts §4.8).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import Any

# one definition of "the result of a trial" for both live views (the terminal's running table and this page):
# per procedure kind the trials.csv column, its short name and unit; detect's is the centroid error in mm
from suregrip.report.live_terminal import RESPONSE as RESULT
from suregrip.report.live_terminal import trial_result as result_of

MAX_SAMPLES = 20_000          # of the running trial; a 30 s pull at 100 Hz is 3,000
LOG_EVENTS = 4_096            # events kept for clients that are a little behind
MAX_NOTES = 20
MAX_FRAMES = 64


def clean(value: Any) -> Any:
    """A JSON-safe copy: non-finite floats become null (a browser's JSON.parse refuses NaN), unknown types text."""
    if isinstance(value, bool) or value is None or isinstance(value, int | str):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    try:                                   # numpy scalars and the like
        return clean(value.item())
    except (AttributeError, ValueError, TypeError):
        return str(value)


def results(kind: str, rows: list[dict]) -> list[dict]:
    """Each row's result for the page's chart and list, with the row's handhold or plane side where it has one."""
    out = []
    for r in rows:
        part = f"h{r['handhold']}" if r.get("handhold") is not None else f"{r.get('plane') or ''}{r.get('side') or ''}"
        out.append({"trial": r.get("trial"), "value": result_of(kind, r), "status": r.get("status"),
                    "part": None if part in ("", None) else str(part)})
    return out


class RunState:
    """The run as far as it has gone; every method is safe to call from any thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._seq = 0
        self._log: deque[tuple[int, dict]] = deque(maxlen=LOG_EVENTS)
        self._run: dict | None = None
        self._rows: dict[int, list[dict]] = {}       # trial -> its rows, in the order trials finished
        self._current: dict | None = None
        self._last: dict | None = None            # the last trial that had samples
        self._frames: deque[dict] = deque(maxlen=MAX_FRAMES)
        self._frame_index = 0
        self._notes: deque[str] = deque(maxlen=MAX_NOTES)
        self._end: dict | None = None

    # events in -------------------------------------------------------------------------------------------------
    def apply(self, event: dict) -> None:
        """Fold one run event into the state and log it for the stream."""
        kind = event.get("event")
        with self._lock:
            logged = getattr(self, "_on_" + str(kind), self._on_other)(event)
            if logged is not None:
                self._seq += 1
                self._log.append((self._seq, logged))

    def _on_run(self, ev: dict) -> dict:
        self._run = clean({k: v for k, v in ev.items() if k != "done"})
        self._rows, self._current, self._last, self._end = {}, None, None, None
        for row in ev.get("done") or []:
            self._rows.setdefault(int(row.get("trial", 0)), []).append(clean(row))
        return {"event": "reset"}            # the stream sends a whole snapshot for this one

    def _on_trial_start(self, ev: dict) -> dict:
        if self._current is not None and self._current["kind"] is not None:
            self._last = self._current           # shown until the new trial's first sample
        self._current = {"trial": ev.get("trial"), "rep": ev.get("rep"), "factors": clean(ev.get("factors") or {}),
                         "kind": None, "t_s": [], "y": [], "n_samples": 0, "decision": None, "text": ""}
        return clean(ev)

    def _sample(self, ev: dict, kind: str, value: float) -> dict | None:
        cur = self._current
        if cur is None or cur["trial"] != ev.get("trial"):
            self._on_trial_start({"trial": ev.get("trial"), "rep": None, "factors": {}})
            cur = self._current
        cur["kind"] = kind
        t_s, y = float(ev["t_s"]), float(value)
        cur["t_s"].append(t_s if math.isfinite(t_s) else None)
        cur["y"].append(y if math.isfinite(y) else None)      # W_n is NaN until its baseline is in: a gap
        cur["n_samples"] += 1
        if len(cur["t_s"]) > MAX_SAMPLES:       # thin the kept trace by two; the count stays exact
            cur["t_s"], cur["y"] = cur["t_s"][::2], cur["y"][::2]
        return clean(ev)

    def _on_force(self, ev: dict) -> dict | None:
        return self._sample(ev, "force", ev["force_N"])

    def _on_w(self, ev: dict) -> dict | None:
        logged = self._sample(ev, "w", ev["W"])
        if self._current is not None and ev.get("decision"):
            self._current["decision"] = ev["decision"]
        return logged

    def _on_live(self, ev: dict) -> dict:
        if self._current is not None:
            self._current["text"] = str(ev.get("text", ""))
        return clean(ev)

    def _on_frame(self, ev: dict) -> dict:
        frame = {"index": self._frame_index, "trial": ev.get("trial"), "depth": str(ev.get("depth")),
                 "handholds": str(ev.get("handholds")), "relief": ev.get("relief") is True}
        self._frame_index += 1
        self._frames.append(frame)
        return {"event": "frame", "index": frame["index"], "trial": frame["trial"]}

    def _on_trial_end(self, ev: dict) -> dict:
        rows = clean(ev.get("rows") or [])
        self._rows.pop(int(ev.get("trial", 0)), None)            # a retried trial replaces its failed attempt
        self._rows[int(ev.get("trial", 0))] = rows
        kind = (self._run or {}).get("procedure", "pull")
        return {"event": "trial_end", "trial": ev.get("trial"), "status": ev.get("status"), "rows": rows,
                "results": results(kind, rows)}

    def _on_note(self, ev: dict) -> dict:
        self._notes.append(str(ev.get("text", "")))
        return clean(ev)

    def _on_run_end(self, ev: dict) -> dict:
        self._end = clean(ev)
        return self._end

    def _on_other(self, ev: dict) -> None:
        return None                            # an event this page does not know: nothing to show

    # state out -------------------------------------------------------------------------------------------------
    def snapshot(self) -> dict:
        """The whole picture, JSON-able, with the sequence number of the last event it includes."""
        with self._lock:
            cur, last = (None if c is None else {**c, "t_s": list(c["t_s"]), "y": list(c["y"])}
                         for c in (self._current, self._last))
            run = dict(self._run) if self._run else None
            rows = [r for rs in self._rows.values() for r in rs]
            snap = {"seq": self._seq, "run": run, "rows": rows, "current": cur, "last": last,
                    "frames": [{"index": f["index"], "trial": f["trial"]} for f in self._frames],
                    "notes": list(self._notes), "end": self._end}
        kind = (run or {}).get("procedure", "pull")
        name, short, unit = RESULT.get(kind, ("", "result", ""))
        snap["result"] = {"column": name, "name": short, "unit": unit, "values": results(kind, rows)}
        return snap

    def since(self, seq: int) -> tuple[int, list[dict]] | None:
        """The events after `seq` and the newest sequence number; None when the client must take a snapshot
        (it is further behind than the log reaches, or a run event reset the picture)."""
        with self._lock:
            if seq == self._seq:
                return seq, []
            if not self._log or seq < self._log[0][0] - 1 or seq > self._seq:
                return None
            events = [e for s, e in self._log if s > seq]
            last = self._seq
        if any(e.get("event") == "reset" for e in events):
            return None
        return last, events

    def frame_paths(self, index: int) -> tuple[str, str, bool] | None:
        """The stored depth frame (or map relief, the bool) and handholds JSON of frame `index`, if the page still
        knows it."""
        with self._lock:
            for f in self._frames:
                if f["index"] == index:
                    return f["depth"], f["handholds"], f["relief"]
        return None
