"""`labrun derive --json` (docs/contracts.md §4.5): the re-derived thresholds, null where the data is absent or
where a designed cell the threshold needs was never run (then `not_determined` says why, and `incomplete` lists
the runs that did not finish their design)."""

from __future__ import annotations

import math

from suregrip.analysis.model import AnalysisResult


def _num(x: float | None, integral: bool = False) -> float | int | None:
    if x is None or not math.isfinite(x):
        return None
    return int(round(x)) if integral and float(x).is_integer() else round(float(x), 6)


def derive_json(result: AnalysisResult) -> dict:
    """docs/contracts.md §4.5: the re-derived thresholds, null where the data is absent."""
    t = result.thresholds

    def val(name: str, integral: bool = False):
        return _num(t[name].value, integral) if name in t else None

    def interval(name: str):
        if name not in t or t[name].interval is None:
            return None
        return [_num(t[name].interval[0]), _num(t[name].interval[1])]

    target = t.get("target_force_N")
    out = {
        "F_p_min_N": val("F_p_min_N"), "target_force_N": val("target_force_N"),
        "safety_factor": _num(target.inputs.get("safety_factor")) if target else None,
        "theta_s_min_deg": val("theta_s_min_deg"), "theta_s_min_theory_deg": val("theta_s_min_theory_deg"),
        "GR_min": val("GR_min"), "f_u_min": val("f_u_min", integral=True),
        "W_th_grasp": val("W_th_grasp"), "W_th_grasp_interval": interval("W_th_grasp"),
        "W_th_release": val("W_th_release"), "W_th_release_interval": interval("W_th_release"),
        "not_determined": {k: th.undetermined for k, th in t.items() if th.undetermined},
        "incomplete": list(result.incomplete),
    }
    return out
