"""Grip-state decision of paper 001 (Fig. 4): W_n against W_th^grasp (gripper closed) or W_th^release (open).

W near 1 means the limb was held (docs/contracts.md §5): closed, W ≥ W_th^grasp is a successful grasp; open,
W ≤ W_th^release is a successful release. Batch `classify` for a stored trial, `DecisionStream` for live use.

Definitions (the paper decides "by eye" on Figs. 7-8):

- steady samples: the finite W values after the first `settle` of them (those average a part-filled window;
  evaluate_trial leaves the same ones out of W_min / W_max, which the thresholds are derived from).
- side of a steady sample: "held" if W ≥ W_th (closed) or W > W_th (open), else "free"; ties go to success.
- decision: the side of the last steady sample, i.e. where W settled.
- decision time: t of the first steady sample from which every later steady sample lies on the decided side
  (the sample after the last one on the other side; the first steady sample if W never was on it).
- margin: signed distance from the threshold of the decisive statistic, positive towards the decided side:
  min(W) - W_th for a "held" decision, W_th - max(W) for a "free" one, over all steady samples. These are
  the statistics thresholds are derived from (W_min of successful grasps and failed releases, W_max of the
  others); margin > 0 means every steady sample was on the decided side, margin < 0 that W was |margin|
  on the other side before it settled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from suregrip.errors import InputError

# Paper 001, Sec. 4.4: W_n,failed^grasp = 0.58 < W_th^grasp < W_n,successful^grasp = 0.89 and
# W_n,successful^release = 0.76 < W_th^release < W_n,failed^release = 0.91. The paper gives no single value;
# the defaults are the midpoints of those intervals. Derive the rig's own with `labrun derive`.
W_TH_GRASP_PUBLISHED_INTERVAL = (0.58, 0.89)
W_TH_RELEASE_PUBLISHED_INTERVAL = (0.76, 0.91)
W_TH_GRASP_DEFAULT = 0.735
W_TH_RELEASE_DEFAULT = 0.835
#: finite W values to skip: the protocol's window (N = 10), as evaluate_trial does for W_min / W_max
SETTLE_DEFAULT = 10

Gripper = Literal["closed", "open"]
OUTCOMES = {("closed", True): "grasp_success", ("closed", False): "grasp_fail",
            ("open", False): "release_success", ("open", True): "release_fail"}


@dataclass(frozen=True)
class Decision:
    """The grip state of one trial (or of a live trial so far) and how clear it is."""

    outcome: str                 # grasp_success | grasp_fail | release_success | release_fail
    gripper: str                 # closed | open
    held: bool                   # W settled on the "limb held" side (near 1)
    threshold: float             # the W_th used
    decision_index: int          # sample index (into t_s / W) of the decision time
    decision_time_s: float
    statistic: float             # min(W) for a held decision, max(W) for a free one, over the steady samples
    margin: float                # signed: > 0 every steady sample was on the decided side by at least this
    n_steady: int

    @property
    def success(self) -> bool:
        return self.outcome.endswith("_success")


def _check_gripper(gripper: str) -> str:
    g = str(gripper)
    if g not in ("closed", "open"):
        raise InputError(f"gripper = {gripper!r}: must be 'closed' (grasp) or 'open' (release)")
    return g


def _check_threshold(value: float, field: str) -> float:
    x = float(value)
    if not math.isfinite(x):
        raise InputError(f"{field} = {value!r}: threshold must be a finite number")
    return x


def _check_settle(settle: int) -> int:
    if isinstance(settle, bool) or int(settle) != settle or settle < 0:
        raise InputError(f"settle = {settle!r}: must be a whole number of samples ≥ 0")
    return int(settle)


def _held(w: np.ndarray | float, gripper: str, th: float) -> np.ndarray | bool:
    """W on the side of a held limb; ties count as success (closed: W ≥ W_th held; open: W ≤ W_th free)."""
    return w >= th if gripper == "closed" else w > th


def _decision(gripper: str, th: float, held: bool, index: int, time_s: float, w_min: float, w_max: float,
              n: int) -> Decision:
    stat = w_min if held else w_max
    margin = stat - th if held else th - stat
    return Decision(OUTCOMES[(gripper, held)], gripper, held, th, index, time_s, stat, margin, n)


def classify(t_s: np.ndarray, W: np.ndarray, gripper: Gripper, W_th_grasp: float = W_TH_GRASP_DEFAULT,
             W_th_release: float = W_TH_RELEASE_DEFAULT, settle: int = SETTLE_DEFAULT) -> Decision:
    """Decide one trial from its W series (module docstring: steady samples, decision, time, margin)."""
    t = np.asarray(t_s, float)
    w = np.asarray(W, float)
    if t.ndim != 1 or w.shape != t.shape:
        raise InputError(f"t_s {t.shape} and W {w.shape}: expected two 1-D arrays of the same length")
    g = _check_gripper(gripper)
    th = _check_threshold(W_th_grasp, "W_th_grasp") if g == "closed" else _check_threshold(W_th_release,
                                                                                           "W_th_release")
    k = _check_settle(settle)
    idx = np.flatnonzero(np.isfinite(w))[k:]
    if not len(idx):
        raise InputError(f"W: {int(np.isfinite(w).sum())} finite samples, none left after the first settle = {k}; "
                         f"the trial is too short or had no commanded motion")
    ws = w[idx]
    held = np.asarray(_held(ws, g, th))
    last = bool(held[-1])
    other = np.flatnonzero(held != last)
    first = int(other[-1]) + 1 if len(other) else 0
    i = int(idx[first])
    return _decision(g, th, last, i, float(t[i]), float(ws.min()), float(ws.max()), len(ws))


class DecisionStream:
    """`classify` one sample at a time: after each W, the decision so far (None while settling).

    Constant work per sample; the decision after the last sample equals classify over the whole series.
    """

    def __init__(self, gripper: Gripper, W_th_grasp: float = W_TH_GRASP_DEFAULT,
                 W_th_release: float = W_TH_RELEASE_DEFAULT, settle: int = SETTLE_DEFAULT) -> None:
        self.gripper = _check_gripper(gripper)
        self.threshold = (_check_threshold(W_th_grasp, "W_th_grasp") if self.gripper == "closed"
                          else _check_threshold(W_th_release, "W_th_release"))
        self.settle = _check_settle(settle)
        self._finite = 0
        self._n = 0
        self._held: bool | None = None
        self._since: tuple[int, float] = (-1, math.nan)
        self._min, self._max = math.inf, -math.inf
        self.decision: Decision | None = None

    def update(self, t_s: float, W: float) -> Decision | None:
        """Push (t, W_n) of the next sample; NaN W (no evidence) changes nothing but the sample count."""
        i = self._n
        self._n += 1
        w = float(W)
        if not math.isfinite(w):
            return self.decision
        self._finite += 1
        if self._finite <= self.settle:
            return None
        held = bool(_held(w, self.gripper, self.threshold))
        if held != self._held:
            self._held, self._since = held, (i, float(t_s))
        self._min, self._max = min(self._min, w), max(self._max, w)
        self.decision = _decision(self.gripper, self.threshold, held, self._since[0], self._since[1], self._min,
                                  self._max, self._finite - self.settle)
        return self.decision
