"""R_n, W_n, velocities and the grip-state decision against hand-computed values; streaming equals batch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from suregrip.errors import InputError
from suregrip.gripstate.classify import (
    W_TH_GRASP_DEFAULT,
    W_TH_GRASP_PUBLISHED_INTERVAL,
    W_TH_RELEASE_DEFAULT,
    W_TH_RELEASE_PUBLISHED_INTERVAL,
    DecisionStream,
    classify,
)
from suregrip.gripstate.evaluation import (
    GripStateMonitor,
    WStream,
    evaluate_trial,
    r_n,
    velocity_from_positions,
    w_n,
)

NAN = math.nan


def _same(a, b, tol: float = 1e-12) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.array_equal(np.isnan(a), np.isnan(b)), (a, b)
    np.testing.assert_allclose(a[~np.isnan(a)], b[~np.isnan(b)], rtol=0, atol=tol)


# R_n --------------------------------------------------------------------------------------------

def test_r_n_by_hand():
    v_des = [[4, 0, 0], [4, 0, 0], [0, 0, 0], [0.5, 0, 0], [4, 0, 0], [2, 0, 0], [1, 0, 0]]
    v_vo = [[4, 0, 0], [1, 0, 0], [3, 0, 0], [0.5, 0, 0], [0, 3, 0], [-2, 0, 0], [0.5, 0, 0]]
    r = r_n(np.array(v_des, float), np.array(v_vo, float), min_speed_mm_s=1.0)
    expected = [
        0.0 / 4,     # velocities agree
        3.0 / 4,     # |(3, 0, 0)| / 4
        NAN,         # V_des = 0: no evidence (never inf)
        NAN,         # |V_des| = 0.5 < 1 mm/s: no evidence, even though they agree
        1.0,         # |(4, -3, 0)| / 4 = 5 / 4 = 1.25, clipped to 1
        1.0,         # |(4, 0, 0)| / 2 = 2 (moved against the command), clipped to 1
        0.5,         # |V_des| = 1.0 is not below min_speed: |0.5| / 1
    ]
    _same(r, expected)


def test_r_n_nan_velocity_is_nan():
    r = r_n(np.array([[NAN, NAN, NAN], [2.0, 0, 0]]), np.array([[NAN, NAN, NAN], [NAN, NAN, NAN]]))
    assert np.isnan(r).all()


# W_n --------------------------------------------------------------------------------------------

def test_w_n_weights_and_window_start_by_hand():
    r = np.array([0.5, 1.0, 0.25])
    s2 = np.array([1.0, 2.0, 4.0])          # weights 1, 1/2, 1/4
    w = w_n(r, s2, window=2)
    expected = [
        (1 * 0.5) / 1,                             # window start: only sample 0 -> 0.5
        (1 * 0.5 + 0.5 * 1.0) / (1 + 0.5),         # = 1.0 / 1.5 = 2/3
        (0.5 * 1.0 + 0.25 * 0.25) / (0.5 + 0.25),  # = 0.5625 / 0.75 = 0.75
    ]
    _same(w, expected, 1e-15)
    np.testing.assert_allclose(expected, [0.5, 2 / 3, 0.75], atol=1e-15)
    w3 = w_n(r, s2, window=3)                      # last: (0.5 + 0.5 + 0.0625) / 1.75 = 17/28
    _same(w3, [0.5, 2 / 3, 17 / 28], 1e-15)
    _same(w_n(r, s2, window=1), r, 0)              # N = 1: W is R


def test_w_n_unweighted_when_variances_equal():
    r = np.array([0.1, 0.3, 0.8, 0.4])
    _same(w_n(r, np.full(4, 7.0), 3), [0.1, 0.2, 0.4, 0.5], 1e-15)   # plain moving means


def test_w_n_skips_nan():
    r = np.array([0.2, NAN, 0.8, NAN])
    s2 = np.array([1.0, 1.0, 0.5, 1.0])     # weights 1, -, 2, -
    _same(w_n(r, s2, 2), [0.2, 0.2, 0.8, 0.8], 1e-15)   # each window holds one valid R
    _same(w_n(r, s2, 3), [0.2, 0.2, (1 * 0.2 + 2 * 0.8) / (1 + 2), 0.8], 1e-15)   # 1.8 / 3 = 0.6
    _same(w_n(np.array([NAN, NAN, 0.4]), np.ones(3), 2), [NAN, NAN, 0.4])      # no valid R: NaN
    _same(w_n(np.array([0.2, 0.9]), np.array([NAN, 1.0]), 2), [NAN, 0.9])       # NaN σ²: skipped


def test_zero_commanded_speed_is_skipped_by_w():
    """A pause in the command (V_des = 0) gives NaN R, and W carries the R before it through the pause."""
    v_des = np.array([[4, 0, 0], [0, 0, 0], [0, 0, 0], [4, 0, 0]], float)
    v_vo = np.array([[1, 0, 0], [0.3, 0, 0], [0, 0, 0], [4, 0, 0]], float)
    r = r_n(v_des, v_vo)
    _same(r, [0.75, NAN, NAN, 0.0])
    _same(w_n(r, np.ones(4), 3), [0.75, 0.75, 0.75, 0.0])   # last window: NaN, NaN, 0.0


# velocities -------------------------------------------------------------------------------------

def test_velocity_ramp_at_30_hz_with_a_0_2_s_baseline():
    k = np.arange(31)
    t = k / 30.0                                   # k/30 - 0.2 falls 3e-17 short of (k-6)/30 for some k
    pos = np.column_stack([3.0 * t, -2.0 * t, np.zeros_like(t)])
    v, v_var = velocity_from_positions(t, pos, 0.2, np.full(31, 0.01))
    assert np.isnan(v[:6]).all() and np.isnan(v_var[:6]).all()        # t < 0.2 s: no full baseline
    np.testing.assert_allclose(v[6:], np.tile([3.0, -2.0, 0.0], (25, 1)), atol=1e-12)
    np.testing.assert_allclose(v_var[6:], (0.01 + 0.01) / 0.2**2, rtol=1e-12)   # = 0.5 mm²/s²
    # x = t²: the 6-frame difference gives (t_k² - t_{k-6}²) / 0.2 = t_k + t_{k-6} = (2k - 6) / 30 at every
    # k (a 7-frame difference, the rounding trap, would give (2k - 7) / 30)
    v2, _ = velocity_from_positions(t, (t**2)[:, None], 0.2)
    np.testing.assert_allclose(v2[6:, 0], (2 * k[6:] - 6) / 30.0, atol=1e-12)
    assert abs(v2[6, 0] - 0.2) < 1e-12            # (0.04 - 0) / 0.2


# evaluate_trial and the live monitor ------------------------------------------------------------

def _trial(rng: np.random.Generator, caught: bool, n: int = 151, jitter: bool = False):
    dt = rng.uniform(0.02, 0.05, n) if jitter else np.full(n, 1 / 30)
    t = np.concatenate([[0.0], np.cumsum(dt[1:])])
    cmd = np.outer(t / t[-1], [0.0, 20.0, 0.0])
    actual = np.minimum(cmd, 0.3) if caught else 0.95 * cmd
    sigma = 0.05 * (1 + rng.uniform(0, 1, n))
    return t, cmd, actual + rng.normal(0, 1, cmd.shape) * sigma[:, None], sigma**2


def test_evaluate_trial_tells_caught_from_free():
    rng = np.random.default_rng(3)
    held = evaluate_trial(*_trial(rng, True), baseline_s=0.2, window=10)
    free = evaluate_trial(*_trial(rng, False), baseline_s=0.2, window=10)
    assert held.W_min > 0.8 and free.W_max < 0.5
    assert set(held.frame()) == {"t_s", "v_des_mm_s", "v_vo_mm_s", "sigma2", "R", "W"}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("jitter", [False, True])
def test_monitor_equals_evaluate_trial(seed, jitter):
    t, cmd, vo, var = _trial(np.random.default_rng(seed), seed == 1, jitter=jitter)
    batch = evaluate_trial(t, cmd, vo, var, 0.2, 10)
    mon = GripStateMonitor(0.2, 10)
    live = [mon.update(*row) for row in zip(t, cmd, vo, var, strict=True)]
    for name in ("v_des_mm_s", "v_vo_mm_s", "sigma2", "R", "W"):
        _same([getattr(s, name) for s in live], getattr(batch, name), 1e-12)


# streaming W == batch W -------------------------------------------------------------------------

_r = st.one_of(st.floats(0.0, 1.0), st.just(NAN))
_s2 = st.one_of(st.floats(1e-6, 1e6), st.just(NAN))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(_r, _s2), min_size=1, max_size=200), st.integers(1, 25))
def test_stream_equals_batch(samples, window):
    r = np.array([a for a, _ in samples])
    s2 = np.array([b for _, b in samples])
    stream = WStream(window)
    _same([stream.update(a, b) for a, b in samples], w_n(r, s2, window), 1e-12)


def test_stream_does_not_drift_after_a_huge_weight():
    """One sample with σ² = 1e-12 (weight 1e12) then 50 000 ordinary ones: after it leaves, W is exact.

    A plain running sum (add new, subtract old) keeps an error of about 1e12 · 2e-16 = 2e-4 in the weight
    sum for ever; the exact partials cancel it.
    """
    rng = np.random.default_rng(5)
    n, window = 50_000, 10
    r = rng.uniform(0, 1, n)
    s2 = rng.uniform(0.5, 2.0, n)
    s2[3] = 1e-12
    stream = WStream(window)
    live = np.array([stream.update(a, b) for a, b in zip(r, s2, strict=True)])
    _same(live, w_n(r, s2, window), 1e-12)
    w = 1 / s2[-window:]
    assert abs(live[-1] - math.fsum(w * r[-window:]) / math.fsum(w)) < 1e-15


# bad input -> InputError naming the field -------------------------------------------------------

def _good(n: int = 20):
    t = np.arange(n) / 30.0
    cmd = np.outer(t, [0.0, 4.0, 0.0])
    return t, cmd, cmd * 0.5, np.full(n, 0.01)


def _with(i: int, fn):
    args = list(_good())
    args[i] = fn(np.array(args[i], float, copy=True))
    return args


def _set(a: np.ndarray, idx, value) -> np.ndarray:
    a[idx] = value
    return a


BAD_TRIALS = {
    "nan desired": (_with(1, lambda a: _set(a, (3, 1), NAN)), r"desired_mm\[3\]"),
    "inf odometry": (_with(2, lambda a: _set(a, (5, 0), np.inf)), r"odometry_mm\[5\]"),
    "zero variance": (_with(3, lambda a: _set(a, 4, 0.0)), r"odometry_var_mm2\[4\].*positive"),
    "negative variance": (_with(3, lambda a: _set(a, 2, -1.0)), r"odometry_var_mm2\[2\].*positive"),
    "nan variance": (_with(3, lambda a: _set(a, 7, NAN)), r"odometry_var_mm2\[7\]"),
    "unsorted t": (_with(0, lambda a: _set(a, 5, 0.01)), r"t_s\[5\].*unsorted"),
    "duplicate t": (_with(0, lambda a: _set(a, 5, a[4])), r"t_s\[5\].*duplicate"),
    "nan t": (_with(0, lambda a: _set(a, 2, NAN)), r"t_s\[2\].*finite"),
    "2-D t": (_with(0, lambda a: a.reshape(4, 5)), r"t_s.*1-D"),
    "short desired": (_with(1, lambda a: a[:-1]), r"desired_mm.*20 positions"),
    "odometry dims": (_with(2, lambda a: a[:, :2]), r"desired_mm.*odometry_mm.*same shape"),
    "variance length": (_with(3, lambda a: np.append(a, 0.01)), r"odometry_var_mm2.*shape"),
}


@pytest.mark.parametrize("case", BAD_TRIALS, ids=list(BAD_TRIALS))
def test_evaluate_trial_rejects(case):
    args, pattern = BAD_TRIALS[case]
    with pytest.raises(InputError, match=pattern):
        evaluate_trial(*args, baseline_s=0.2, window=5)


@pytest.mark.parametrize(("kw", "pattern"), [({"baseline_s": 0.0}, "baseline_s"), ({"baseline_s": NAN}, "baseline_s"),
                                             ({"window": 0}, "window"), ({"window": 2.5}, "window"),
                                             ({"min_speed_mm_s": -1.0}, "min_speed_mm_s")])
def test_evaluate_trial_rejects_parameters(kw, pattern):
    with pytest.raises(InputError, match=pattern):
        evaluate_trial(*_good(), **({"baseline_s": 0.2, "window": 5} | kw))


def test_array_functions_reject():
    t, cmd, _, var = _good()
    with pytest.raises(InputError, match=r"var_mm2\[0\]"):
        velocity_from_positions(t, cmd, 0.2, -var)
    with pytest.raises(InputError, match=r"pos_mm.*20 positions"):
        velocity_from_positions(t, cmd[:5], 0.2)
    with pytest.raises(InputError, match=r"t_s\[3\].*duplicate"):
        velocity_from_positions(np.array([0, 1, 2, 2, 3.0]), np.zeros((5, 3)))
    with pytest.raises(InputError, match=r"v_des.*v_vo.*same shape"):
        r_n(np.ones((3, 3)), np.ones((4, 3)))
    with pytest.raises(InputError, match=r"sigma2\[1\].*positive"):
        w_n(np.ones(3), np.array([1.0, 0.0, 1.0]), 2)
    with pytest.raises(InputError, match=r"sigma2"):
        w_n(np.ones(3), np.ones(4), 2)
    with pytest.raises(InputError, match=r"window"):
        w_n(np.ones(3), np.ones(3), 0)
    with pytest.raises(InputError, match=r"sigma2.*positive"):
        WStream(3).update(0.5, -1.0)
    with pytest.raises(InputError, match=r"window"):
        WStream(0)
    with pytest.raises(InputError, match=r"sigma2\[2\].*overflows"):     # 1/σ² = inf would poison the sums
        w_n(np.ones(3), np.array([1.0, 1.0, 1e-320]), 2)
    with pytest.raises(InputError, match=r"sigma2.*overflows"):
        WStream(3).update(0.5, 1e-320)


def test_monitor_rejects():
    m = GripStateMonitor(0.2, 5)
    m.update(0.0, [0, 0, 0], [0, 0, 0], 0.01)
    with pytest.raises(InputError, match=r"t_s.*duplicate"):
        m.update(0.0, [0, 0, 0], [0, 0, 0], 0.01)
    with pytest.raises(InputError, match=r"t_s.*unsorted"):
        m.update(-1.0, [0, 0, 0], [0, 0, 0], 0.01)
    with pytest.raises(InputError, match=r"odometry_mm.*finite"):
        m.update(0.1, [0, 0, 0], [0, NAN, 0], 0.01)
    with pytest.raises(InputError, match=r"desired_mm.*3 coordinates"):
        m.update(0.1, [0, 0], [0, 0, 0], 0.01)
    with pytest.raises(InputError, match=r"odometry_var_mm2.*positive"):
        m.update(0.1, [0, 0, 0], [0, 0, 0], 0.0)
    with pytest.raises(InputError, match=r"baseline_s"):
        GripStateMonitor(-0.2, 5)
    m.update(0.1, [0, 0, 0], [0, 0, 0], 0.01)     # a rejected sample leaves the monitor usable


# classification ---------------------------------------------------------------------------------

T = np.arange(12) * 0.1                      # t_s = 0.0, 0.1, ..., 1.1


def test_published_defaults_are_midpoints():
    assert W_TH_GRASP_DEFAULT == pytest.approx(sum(W_TH_GRASP_PUBLISHED_INTERVAL) / 2) == 0.735
    assert W_TH_RELEASE_DEFAULT == pytest.approx(sum(W_TH_RELEASE_PUBLISHED_INTERVAL) / 2) == 0.835


def test_grasp_success_settling_after_a_dip():
    #            no R yet  | settle = 3 |  steady: 0.6  0.75 0.8  0.65 0.9  0.95 0.92
    w = np.array([NAN, NAN, 0.2, 0.3, 0.4, 0.6, 0.75, 0.8, 0.65, 0.9, 0.95, 0.92])
    d = classify(T, w, "closed", W_th_grasp=0.7, settle=3)
    assert d.outcome == "grasp_success" and d.success and d.held
    # sides from index 5: below, above, above, below (index 8), above, above, above -> stays from index 9
    assert d.decision_index == 9 and d.decision_time_s == pytest.approx(0.9)
    assert d.statistic == 0.6 and d.margin == pytest.approx(0.6 - 0.7)   # negative: it dipped below first
    assert d.n_steady == 7


def test_grasp_fail_all_below():
    w = np.array([NAN, 0.9, 0.9, 0.9, 0.3, 0.4, 0.35, 0.5, 0.2, 0.3, 0.25, 0.3])
    d = classify(T, w, "closed", W_th_grasp=0.7, settle=3)          # the 0.9s average a part-filled window
    assert d.outcome == "grasp_fail" and not d.success
    assert d.decision_index == 4 and d.decision_time_s == pytest.approx(0.4)   # first steady sample
    assert d.statistic == 0.5 and d.margin == pytest.approx(0.7 - 0.5)         # positive: never above


def test_release_success_all_below():
    w = np.array([NAN, NAN, NAN, 0.5, 0.5, 0.5, 0.1, 0.2, 0.15, 0.3, 0.2, 0.1])
    d = classify(T, w, "open", W_th_release=0.8, settle=3)
    assert d.outcome == "release_success" and d.success and not d.held
    assert d.decision_index == 6 and d.margin == pytest.approx(0.8 - 0.3)


def test_release_fail_crossing_up():
    w = np.array([NAN, 0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 0.9, 0.95, NAN, 0.97, 0.99])
    d = classify(T, w, "open", W_th_release=0.8, settle=3)
    assert d.outcome == "release_fail" and not d.success and d.held
    # steady from index 4: 0.5, 0.7 below; 0.85 (index 6) and everything after above; NaN has no side
    assert d.decision_index == 6 and d.decision_time_s == pytest.approx(0.6)
    assert d.statistic == 0.5 and d.margin == pytest.approx(0.5 - 0.8)


def test_ties_go_to_success():
    w = np.full(12, 0.7)
    assert classify(T, w, "closed", W_th_grasp=0.7, settle=0).outcome == "grasp_success"
    assert classify(T, w, "open", W_th_release=0.7, settle=0).outcome == "release_success"
    assert classify(T, w, "closed", W_th_grasp=0.7, settle=0).margin == 0.0


def test_classify_rejects():
    w = np.linspace(0, 1, 12)
    with pytest.raises(InputError, match="gripper"):
        classify(T, w, "half")
    with pytest.raises(InputError, match=r"t_s.*W"):
        classify(T, w[:-1], "open")
    with pytest.raises(InputError, match="W_th_grasp"):
        classify(T, w, "closed", W_th_grasp=NAN)
    with pytest.raises(InputError, match="settle"):
        classify(T, w, "closed", settle=-1)
    with pytest.raises(InputError, match=r"W: 12 finite samples, none left after the first settle = 12"):
        classify(T, w, "closed", settle=12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(st.floats(0.0, 1.0), st.just(NAN)), min_size=1, max_size=60),
       st.sampled_from(["closed", "open"]), st.floats(0.05, 0.95), st.integers(0, 5))
def test_decision_stream_equals_classify_on_every_prefix(w, gripper, th, settle):
    t = np.arange(len(w)) * 0.05
    ds = DecisionStream(gripper, W_th_grasp=th, W_th_release=th, settle=settle)
    for k, (tk, wk) in enumerate(zip(t, w, strict=True), start=1):
        live = ds.update(tk, wk)
        if np.isfinite(w[:k]).sum() <= settle:
            assert live is None
        else:
            assert live == classify(t[:k], np.array(w[:k]), gripper, th, th, settle)
