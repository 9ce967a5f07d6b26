"""Published means the simulated force gauge is calibrated on (paper 000). Not measurements of ours.

Table I: mean pull force F_p [N] by cone inclination and pull angle (all ten fingers).
Table II: mean F_p [N] per finger set on the 60° cone at a 0° pull.
Sec. V-D: F_p of the three evaluation samples at a 0° pull.
"""

from __future__ import annotations

import numpy as np

TABLE_I_N = {
    50: {0: 5.35, 30: 7.83, 60: 8.40, 90: 10.73},
    60: {0: 11.75, 30: 15.15, 60: 23.20, 90: 17.75},
    70: {0: 20.75, 30: 24.10, 60: 33.13, 90: 47.78},
}

TABLE_II_N = {
    (2, 3, 4): 6.43,
    (1, 2, 5, 6): 8.10,
    (2, 3, 4, 5): 9.75,
    (6, 7, 8, 9, 10): 5.58,
    (1, 2, 4, 5, 6): 11.35,
    (1, 2, 3, 4, 5): 11.40,
    (1, 6, 7, 8, 9, 10): 5.90,
    (1, 2, 4, 5, 6, 10): 10.73,
    (1, 5, 6, 7, 8, 9, 10): 8.48,
    (1, 2, 5, 6, 7, 8, 9, 10): 9.20,
    tuple(range(1, 11)): 11.75,
}

SAMPLES_N = {"cone50": 5.35, "pu_hold": 6.47, "limestone": 60.1}


#: the range of Table I's levels: the only inclines and pull angles the simulated gauge is calibrated on
CALIBRATED_INCLINES_DEG = (min(TABLE_I_N), max(TABLE_I_N))
CALIBRATED_PULL_ANGLES_DEG = (min(TABLE_I_N[50]), max(TABLE_I_N[50]))


def calibration_note(incline_deg: float, pull_angle_deg: float) -> str | None:
    """A one-line note when a pull lies outside Table I's levels (its force is then held at the edge), else None."""
    out = []
    lo, hi = CALIBRATED_INCLINES_DEG
    if not lo <= incline_deg <= hi:
        out.append(f"incline {incline_deg:g}° is outside the {lo:g}-{hi:g}° of Table I")
    lo, hi = CALIBRATED_PULL_ANGLES_DEG
    if not lo <= pull_angle_deg <= hi:
        out.append(f"pull angle {pull_angle_deg:g}° is outside the {lo:g}-{hi:g}° of Table I")
    if not out:
        return None
    return (f"simulated gauge: {' and '.join(out)}, the only levels it is calibrated on; its mean pull force "
            "there is held at the nearest calibrated level, not modelled (treat those forces as placeholders)")


def protocol_calibration_note(factors: dict, fixed: dict) -> str | None:
    """The note for a pull protocol whose levels reach outside Table I (for a run's simulation_note), else None."""
    def levels(name: str, default: float) -> list[float]:
        if name in factors:
            return [float(v) for v in factors[name]]
        return [float(fixed.get(name, default))]

    inclines, angles = levels("surface_incline_deg", 60.0), levels("pull_angle_deg", 0.0)
    outside_i = [i for i in inclines if calibration_note(i, 0.0)]
    outside_a = [a for a in angles if calibration_note(60.0, a)]
    if not outside_i and not outside_a:
        return None
    return calibration_note(outside_i[0] if outside_i else 60.0, outside_a[0] if outside_a else 0.0)


def table_i_mean_N(incline_deg: float, pull_angle_deg: float) -> float:
    """Bilinear in Table I, clamped to its range (the paper tested only these levels; calibration_note says so)."""
    inc = np.array(sorted(TABLE_I_N))
    ang = np.array(sorted(TABLE_I_N[50]))
    grid = np.array([[TABLE_I_N[i][a] for a in ang] for i in inc])
    x = np.clip(incline_deg, inc[0], inc[-1])
    y = np.clip(pull_angle_deg, ang[0], ang[-1])
    per_inc = [np.interp(y, ang, row) for row in grid]
    return float(np.interp(x, inc, per_inc))


def finger_set_share(fingers: tuple[int, ...], upper: tuple[int, ...] = (1, 2, 3, 4, 5)) -> float:
    """Share of the all-finger force a finger set holds: Table II where listed, else a fit to it.

    The fit is least squares of F = a + b n_f + c n_u over Table II's rows; n_u counts upper fingers.
    """
    full = TABLE_II_N[tuple(range(1, 11))]
    if tuple(fingers) in TABLE_II_N:
        return TABLE_II_N[tuple(fingers)] / full
    rows = [(1.0, len(k), sum(f in upper for f in k)) for k in TABLE_II_N]
    coef, *_ = np.linalg.lstsq(np.array(rows), np.array(list(TABLE_II_N.values())), rcond=None)
    n_u = sum(f in upper for f in fingers)
    return float(max(coef @ np.array([1.0, len(fingers), n_u]), 0.3) / full)
