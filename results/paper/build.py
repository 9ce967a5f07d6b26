"""Write the papers' published values as run folders (source: published), from literals transcribed by hand.

Run `.venv/bin/python results/paper/build.py [OUT_DIR]` (default: beside this file). The output is deterministic (no
timestamps), so a re-run after editing a literal shows up as a plain diff. Only what the papers print is
stored; everything derived (distances, errors, GR, thresholds) is left to suregrip.analysis, except the
printed derived columns of Tables III and IV, kept under the manifest's "printed" key so that the analysis
can say where they disagree with the paper's own coordinates.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from suregrip.protocol.fingers import format_fingers  # noqa: E402
from suregrip.store.columns import BASE_COLUMNS, COLUMNS  # noqa: E402
from suregrip.store.run_folder import RunFolder  # noqa: E402

SUREGRIP = ("P. Panorel, K. C. Goh, K. Nagaoka: SureGrip: Perceptual Grasping of Natural Handholds for "
            "Free-Climbing Robots (paper 000 of ../shared/seeds)")
GRIPSTATE = ("Uno et al.: Terrain Sensing and Gripping State Determination by a Hand-Eye Camera of a Climbing Robot "
             "for Lunar Skylight Exploration (paper 001 of ../shared/seeds; the source text lists no authors, the "
             "protocol's citation is kept)")
#: what paper 000 says about its gripper (Sec. IV-D, Fig. 4): ten fingers, f1 18° above horizontal, f1..f5 upper.
#: It gives no spine angle or friction coefficient, so θ_s,min(theory) stays null for the published data.
PSG10 = {"name": "PSG-10", "finger_count": 10, "first_finger_deg": 18.0, "upper_fingers": [1, 2, 3, 4, 5]}
#: Sec. V-A: XCLIMBER, 5.5 kg, lunar gravity, at least three supporting limbs (-> "3 N"); no safety factor given
XCLIMBER = {"robot_mass_kg": 5.5, "gravity_m_s2": 1.62, "supporting_limbs": 3}

# Table I: average pulling force [N]; rows θ_s = 50, 60, 70°, columns θ_p = 0, 30, 60, 90°
TABLE_I = {
    50: (5.35, 7.83, 8.40, 10.73),
    60: (11.75, 15.15, 23.20, 17.75),
    70: (20.75, 24.10, 33.13, 47.78),
}
PULL_ANGLES = (0, 30, 60, 90)

# Table II: (No., fingers, n_f, n_u, GR, average pulling force [N]) as printed; 60° cone, 0° pull
TABLE_II = [
    (1, [2, 3, 4], 3, 3, 0.3, 6.43),
    (2, [1, 2, 5, 6], 4, 3, 0.4, 8.10),
    (3, [2, 3, 4, 5], 4, 4, 0.4, 9.75),
    (4, [6, 7, 8, 9, 10], 5, 0, 0.5, 5.58),
    (5, [1, 2, 4, 5, 6], 5, 4, 0.5, 11.35),
    (6, [1, 2, 3, 4, 5], 5, 5, 0.5, 11.40),
    (7, [1, 6, 7, 8, 9, 10], 6, 1, 0.6, 5.90),
    (8, [1, 2, 4, 5, 6, 10], 6, 4, 0.6, 10.73),
    (9, [1, 5, 6, 7, 8, 9, 10], 7, 2, 0.7, 8.48),
    (10, [1, 2, 5, 6, 7, 8, 9, 10], 8, 3, 0.8, 9.20),
    (11, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10], 10, 5, 1.0, 11.75),
]

# Table III: handhold, calculated (X, Y, Z), ground truth (X_W, Y_W, Z_W), then the printed calc. dist.,
# true dist. and error, all in mm, row by row as printed (rows 3 and 4 of the last three are swapped in print)
TABLE_III = [
    (1, (230.9, 474.7, 62.2), (220, 480, 61), 529.66, 531.53, 1.87),
    (2, (411.6, 475.5, 62.2), (400, 480, 61), 630.07, 627.79, 2.28),
    (3, (233.8, 319.1, 62.2), (220, 325, 61), 526.76, 518.99, 7.77),
    (4, (413.8, 321.8, 62.2), (400, 325, 61), 400.72, 397.17, 3.55),
]

# Table IV: plane, calc. (u_l, v_l, u_r, v_r), then printed calc. dist. (L, R), calc. slope (L, R),
# pos. error (L, R), slope error (L, R). CAD values for every plane: u_l = -53.9, u_r = 53.9, v = 40.94 mm;
# true distance 67.69 mm, true slope 60°.
TABLE_IV = [
    (1, (-53.16, 38.29, 58.59, 35.21), (65.51, 68.36), (68.5, 53.0), (2.17, 0.67), (8.5, 7.0)),
    (2, (-53.78, 38.01, 57.04, 36.24), (65.86, 67.58), (65.4, 56.8), (1.83, 0.11), (5.4, 3.2)),
    (3, (-55.34, 37.14, 50.63, 39.30), (66.65, 64.09), (57.6, 82.0), (1.04, 3.59), (2.4, 22.0)),
    (4, (-21.86, 41.25, 17.11, 39.73), (46.68, 43.26), (69.9, 80.3), (21.0, 24.43), (9.9, 20.3)),
    (5, (-47.54, 40.44, 45.36, 41.07), (62.41, 61.19), (64.9, 65.2), (5.27, 6.49), (4.9, 5.2)),
]
CAD_U, CAD_V, TRUE_DIST, TRUE_SLOPE = 53.9, 40.94, 67.69, 60.0
#: Sec. V-C text: "average error of approximately ±6.0°", "average positional error of approximately ±2.7 mm"
TABLE_IV_TEXT = {"mean_slope_error_deg": 6.0, "mean_pos_error_mm": 2.7}

# Sec. V-D: sample, GR, f_u, verdict by the criteria (GR >= 0.4 and f_u >= 2), pulling force at 0° [N]
SAMPLES = [
    ("cone50", 0.2, 2, False, 5.35),
    ("pu_hold", 0.3, 3, False, 6.47),
    ("limestone", 0.5, 4, True, 60.1),
]

# Paper 001, Sec. 4.4: the decisive extreme of W_n per case (Fig. 7 and 8)
GRIP_STATE = [
    ("grasp_success", "closed", "W_min", 0.89),
    ("grasp_fail", "closed", "W_max", 0.58),
    ("release_success", "open", "W_max", 0.76),
    ("release_fail", "open", "W_min", 0.91),
]


def manifest(procedure: str, protocol: str, title: str, citation: str, transcribed: str, note: str,
             n_trials: int, **extra) -> dict:
    return {
        "procedure": procedure,
        "protocol": {"name": protocol, "title": title, "path": None, "text": None, "sha256": None},
        "source": "published", "simulated": False, "citation": citation,
        "transcribed_from": transcribed, "note": note,
        "status": "complete", "seed": None, "start": None, "end": None, "operator": None,
        "software": {"generator": "results/paper/build.py"}, "rig": None,
        "n_trials": n_trials, **extra,
    }


def write(path: Path, m: dict, rows: list[dict]) -> Path:
    if path.exists():
        shutil.rmtree(path)
    path.mkdir()
    folder = RunFolder(path)
    folder.write_manifest(m)
    base = [{"rep": 1, "status": "ok", "error": None, **r} for r in rows]
    folder.write_trials(base, BASE_COLUMNS + COLUMNS[m["procedure"]])
    return path


def table_i(out: Path) -> Path:
    rows = []
    for incline, forces in TABLE_I.items():
        for angle, f in zip(PULL_ANGLES, forces, strict=True):
            rows.append({"trial": len(rows) + 1, "surface": "cone", "surface_incline_deg": incline,
                         "pull_angle_deg": angle, "fingers": "1-10", "n_f": 10, "n_u": 5, "peak_force_N": f})
    m = manifest("pull", "pull_cone", "Pull-off force on a sandpaper cone by surface incline and pull angle (Table I)",
                 SUREGRIP, "Table I", "only the means were published (each configuration pulled four times): one row "
                 "per cell, rep 1, so SD is empty and n = 1", len(rows), gripper=PSG10, analysis=XCLIMBER)
    return write(out / "table_i", m, rows)


def table_ii(out: Path) -> Path:
    rows = []
    upper = set(PSG10["upper_fingers"])
    for no, fingers, n_f, n_u, gr, f in TABLE_II:
        assert len(fingers) == n_f and sum(x in upper for x in fingers) == n_u, f"FC{no}: n_f / n_u misprinted"
        assert abs(n_f / PSG10["finger_count"] - gr) < 1e-9, f"FC{no}: GR is not n_f / n_t"
        rows.append({"trial": no, "surface": "cone", "surface_incline_deg": 60, "pull_angle_deg": 0,
                     "fingers": format_fingers(fingers), "n_f": n_f, "n_u": n_u, "peak_force_N": f})
    m = manifest("pull", "finger_combinations", "Pull-off force on the 60° cone for eleven finger combinations "
                 "(Table II)", SUREGRIP, "Table II", "means only, one row per finger combination (trial = FC No.); "
                 "GR is not stored: it is n_f / n_t with n_t = gripper.finger_count", len(rows),
                 gripper=PSG10, analysis=XCLIMBER,
                 printed={"table_ii": {"text": {"fewest_fingers_F_p_N": 3.0}}})
    return write(out / "table_ii", m, rows)


def table_iii(out: Path) -> Path:
    rows, printed = [], []
    for h, calc, gt, cd, td, err in TABLE_III:
        rows.append({"trial": 1, "handhold": h, "x_mm": calc[0], "y_mm": calc[1], "z_mm": calc[2],
                     "gt_x_mm": gt[0], "gt_y_mm": gt[1], "gt_z_mm": gt[2]})
        printed.append({"handhold": h, "calc_dist_mm": cd, "true_dist_mm": td, "error_mm": err})
    m = manifest("detect", "detect_localize", "Detection and localisation of four handholds on a wall (Table III)",
                 SUREGRIP, "Table III", "one trial with four rows (one per handhold); the printed distance and error "
                 "columns are under printed.table_iii, as printed (rows 3 and 4 swapped)", 1, gripper=PSG10,
                 printed={"table_iii": printed})
    return write(out / "table_iii", m, rows)


def table_iv(out: Path) -> Path:
    rows, printed = [], []
    for plane, (ul, vl, ur, vr), dist, slope, pos_err, slope_err in TABLE_IV:
        for i, (side, u, v, cad_u) in enumerate((("L", ul, vl, -CAD_U), ("R", ur, vr, CAD_U))):
            rows.append({"trial": 1, "plane": plane, "side": side, "u_mm": u, "v_mm": v, "slope_deg": slope[i],
                         "cad_u_mm": cad_u, "cad_v_mm": CAD_V, "true_slope_deg": TRUE_SLOPE})
            printed.append({"plane": plane, "side": side, "dist_mm": dist[i], "cad_dist_mm": TRUE_DIST,
                            "pos_error_mm": pos_err[i], "slope_error_deg": slope_err[i]})
    m = manifest("slope", "slope_cone60", "Contact positions and slopes on the five section planes of the 60° cone "
                 "(Table IV)", SUREGRIP, "Table IV", "one trial, one row per plane and side; printed distances and "
                 "errors, and the averages quoted in Sec. V-C, under printed.table_iv", 1, gripper=PSG10,
                 printed={"table_iv": {"rows": printed, "text": TABLE_IV_TEXT}})
    return write(out / "table_iv", m, rows)


def samples(out: Path) -> Path:
    rows = [{"trial": i + 1, "sample": s, "GR": gr, "f_u": fu, "suitable": ok, "peak_force_N": f, "pull_angle_deg": 0}
            for i, (s, gr, fu, ok, f) in enumerate(SAMPLES)]
    m = manifest("evaluate", "evaluate_samples", "Suitability of a cone, a climbing hold and a rock, predicted and "
                 "pulled (Fig. 8)", SUREGRIP, "Sec. V-D", "one row per sample; 'suitable' is the verdict the text "
                 "states for the criteria GR >= 0.4 and f_u >= 2", len(rows), gripper=PSG10, analysis=XCLIMBER)
    return write(out / "sample_evaluation", m, rows)


def grip_state(out: Path) -> Path:
    rows = []
    for case, gripper, col, w in GRIP_STATE:
        rows.append({"trial": len(rows) + 1, "case": case, "gripper": gripper,
                     "W_min": w if col == "W_min" else None, "W_max": w if col == "W_max" else None})
    m = manifest("grip_state", "grip_state", "Grip-state determination from commanded and observed limb motion "
                 "(W_th grasp and release)", GRIPSTATE, "Sec. 4.4 (Fig. 7, 8)", "one row per case holding only the "
                 "extreme the paper publishes: W_min of successful grasps and failed releases, W_max of failed grasps "
                 "and successful releases; the other column is empty", len(rows), gripper=None)
    return write(out / "grip_state", m, rows)


def main(argv: list[str] | None = None) -> None:
    """Write every folder into results/paper/ (or into the folder given as the only argument)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]).resolve() if args else HERE
    out.mkdir(parents=True, exist_ok=True)
    for build in (table_i, table_ii, table_iii, table_iv, samples, grip_state):
        print(build(out))


if __name__ == "__main__":
    main()
