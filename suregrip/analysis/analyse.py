"""Run folders (as RunData) → Tables I–IV, sample evaluation, grip state and the re-derived thresholds.

Pure: the runs are already read (suregrip.store.reading.load_runs); nothing here touches files. Bad data is
an InputError naming the run folder; what can be worked around (failed trials, an empty run, a unit that
converts) becomes a line in AnalysisResult.messages.
"""

from __future__ import annotations

__all__ = ["KINDS", "analyse", "by_kind", "derive_json"]

import math

import numpy as np
import pandas as pd

from suregrip.analysis import completeness as C
from suregrip.analysis import tables as T
from suregrip.analysis import thresholds as TH
from suregrip.analysis.cleaning import REQUIRED, clean_trials, concat, drop_incomplete, gripper_of, varying
from suregrip.analysis.derive import derive_json
from suregrip.analysis.inputs import threshold_inputs
from suregrip.analysis.model import AnalysisResult, RunData, TableResult, Threshold
from suregrip.analysis.pooling import KINDS, by_kind, select_runs
from suregrip.errors import InputError
from suregrip.gripper.model import GripperModel

N_T_DEFAULT = 10
PUBLISHED = {"F_p_min_N": 3.0, "theta_s_min_deg": 60.0, "GR_min": 0.4, "f_u_min": 2.0}
#: paper 001 Sec. 4.4 prints the extremes of W_n per case, not a threshold: the published gap and its midpoint
PUBLISHED_GAPS = {"W_th_grasp": (0.58, 0.89), "W_th_release": (0.76, 0.91)}
DERIVE_KEYS = ("F_p_min_N", "target_force_N", "safety_factor", "theta_s_min_deg", "theta_s_min_theory_deg",
               "GR_min", "f_u_min", "W_th_grasp", "W_th_grasp_interval", "W_th_release", "W_th_release_interval",
               "not_determined", "incomplete")
ALWAYS = (0.0, math.inf)


def analyse(runs: list[RunData], safety_factor: float | None = None, pool: bool = False) -> AnalysisResult:
    """Every table and threshold the given runs support; the rest come out empty or None, with a reason.

    Runs of different sources (measured, peer, simulated) raise InputError unless `pool`; see by_kind.
    """
    messages: list[str] = []
    pooling: list[str] = []
    excluded: list[str] = []
    runs = list(runs)
    for r in runs:
        messages.extend(r.messages)
    used = select_runs(runs, pool, messages, pooling, excluded)
    parts: dict[str, list[tuple[RunData, pd.DataFrame]]] = {p: [] for p in REQUIRED}
    incomplete = C.incomplete_runs(used)
    for r in used:
        df = clean_trials(r, messages, excluded)
        incomplete += C.missing_levels(r, df)
        if df is not None:
            parts[r.procedure].append((r, df))
    messages[:0] = incomplete
    inputs = threshold_inputs(used, safety_factor, messages)
    fpmin = TH.f_p_min_N(inputs["robot_mass_kg"], inputs["gravity_m_s2"], inputs["supporting_limbs"])
    sf = inputs["safety_factor"]
    target = sf * fpmin

    tables: dict[str, TableResult] = {}
    th: dict[str, Threshold] = {}
    th["F_p_min_N"] = Threshold(
        "F_p_min_N", fpmin, "F_p,min = m·g / n_support: the body weight shared by the limbs that hold it",
        inputs={k: inputs[k] for k in ("robot_mass_kg", "gravity_m_s2", "supporting_limbs", "source")},
        sf_range=ALWAYS, published=PUBLISHED["F_p_min_N"],
        note=(f"the paper rounds {inputs['robot_mass_kg']:g} × {inputs['gravity_m_s2']:g} / "
              f"{inputs['supporting_limbs']:g} = {fpmin:.2f} N to 3 N") if abs(fpmin - 3.0) < 0.05 else None)
    th["target_force_N"] = Threshold(
        "target_force_N", target, "F* = SF · F_p,min: the force a hold must give on average to count",
        inputs={"F_p_min_N": fpmin, "safety_factor": sf, "source": inputs["source"]}, sf_range=(sf, sf))

    pull_i, pull_ii = [], []
    for r, df in parts["pull"]:
        (pull_ii if df["fingers"].nunique() > 1 else pull_i).append((r, df))
    _table_i(pull_i, target, fpmin, tables, th, messages)
    _gripper_theory(used, th, messages)
    _table_ii(pull_ii, target, fpmin, tables, th, messages)
    _table_iii(parts["detect"], tables, messages)
    _table_iv(parts["slope"], tables, messages)
    _samples(parts["evaluate"], target, th, tables, messages)
    _grip_state(parts["grip_state"], tables, th, messages)
    _map(parts["map"], tables, messages)
    runs = [r for r in runs if r.excluded is None]
    return AnalysisResult(runs=runs, tables=tables, thresholds=th, messages=messages, pooling=pooling,
                          excluded=excluded, incomplete=incomplete)


def _table_i(src, target: float, fpmin: float, tables: dict, th: dict, messages: list[str]) -> None:
    rule = ("θ_s,min = the smallest tested inclination whose weakest pull angle still gives mean F_p ≥ F* "
            "(Table I, paper 000 Sec. V-A)")
    df = concat([d for _, d in src])
    if df.empty:
        th["theta_s_min_deg"] = Threshold("theta_s_min_deg", None, rule, published=PUBLISHED["theta_s_min_deg"],
                                          note="no Table I data (pull runs with one finger set)")
        return
    df = drop_incomplete(df, ["surface_incline_deg", "pull_angle_deg", "peak_force_N"], "Table I", messages)
    extra = varying(df, ["surface", "fingers"])
    cells = T.table_i_cells(df, extra)
    frame, wide = T.table_i_frame(cells, extra)
    notes = []
    if extra:
        notes.append(f"the runs differ in {' and '.join(extra)}: one row per combination")
    basis = df
    if extra:
        best = df.groupby(extra, dropna=False).agg(n_f=("n_f", "max"), rows=("n_f", "size")).reset_index()
        pick = best.sort_values(["n_f", "rows"], ascending=False).iloc[0]
        mask = np.ones(len(df), bool)
        for k in extra:
            mask &= (df[k] == pick[k]).to_numpy()
        basis = df[mask]
        notes.append("θ_s,min uses " + ", ".join(f"{k} {pick[k]}" for k in extra) + " (the most fingers)")
    weakest = TH.weakest_by_incline(T.table_i_cells(basis))
    value = TH.theta_s_min_deg(weakest, target)
    w = weakest["weakest_mean_N"].to_numpy(float)
    th_note = []
    if value is not None:
        after = weakest[weakest["surface_incline_deg"] > value]
        fails = after[after["weakest_mean_N"] < target - TH.EPS]
        if len(fails):
            th_note.append("steeper inclinations " + ", ".join(f"{x:g}°" for x in fails["surface_incline_deg"])
                           + " fall below F* again")
        if value == weakest["surface_incline_deg"].min():
            th_note.append("the smallest tested inclination already holds F*: θ_s,min may lie lower (untested)")
    else:
        th_note.append(f"no tested inclination holds F* = {target:.2f} N at every pull angle")
    rng = TH.sf_range(w, lambda f: TH.theta_s_min_deg(weakest, f), target, fpmin)
    basis_runs = [r for r, _ in src if str(r.path) in set(basis["_run"])]
    gone = C.missing_cells(basis_runs, basis, ["surface_incline_deg", "pull_angle_deg"])
    undetermined = None
    if gone:
        would = f"{value:g}°" if value is not None else "none"
        undetermined = (f"not determined: designed cell(s) {C.describe_cells(gone, ['θ_s = ', 'θ_p = '])} have no "
                        f"ok trial, and θ_s,min needs every cell (from the cells that were run it would be {would})")
        th_note.insert(0, undetermined)
        notes.append(f"NOT RUN: designed cell(s) {C.describe_cells(gone, ['θ_s = ', 'θ_p = '], 20)} have no ok trial")
        value, rng = None, None
    th["theta_s_min_deg"] = Threshold(
        "theta_s_min_deg", value, rule,
        inputs={"target_force_N": target,
                "weakest_by_incline": {float(r.surface_incline_deg): {"pull_angle_deg": float(r.weakest_pull_angle_deg),
                                                                       "mean_N": float(r.weakest_mean_N)}
                                       for r in weakest.itertuples()}},
        sf_range=rng, published=PUBLISHED["theta_s_min_deg"], note="; ".join(th_note) or None,
        undetermined=undetermined)
    if value is not None:
        row = weakest[weakest["surface_incline_deg"] == value].iloc[0]
        notes.append(f"θ_s,min = {value:g}°: its weakest pull angle {row.weakest_pull_angle_deg:g}° gives "
                     f"{row.weakest_mean_N:.2f} N = {row.weakest_mean_N / fpmin:.2f} × F_p,min")
    runs = sorted({r.path for r, _ in src})
    if (cells["n"] == 1).all() and any(r.source == "published" for r, _ in src):
        notes.append("published means only (one row per cell; the paper pulled each configuration four times)")
    tables["table_i"] = TableResult("table_i", "Pull-off force F_p by surface inclination θ_s and pull angle θ_p "
                                    "(Table I)", frame, notes, runs, wide=wide,
                                    keys=[*(T.NAMES[k] for k in extra), "θ_s [°]", "θ_p [°]"],
                                    measured=["F_p mean [N]", "F_p SD [N]"])


def _gripper_theory(runs: list[RunData], th: dict, messages: list[str]) -> None:
    rule = ("θ_s,min(theory) = α + atan(1/μ_s): eqs. (2)–(4) of paper 000 solved for the slope that holds "
            "(docs/contracts.md §5)")
    model, where, seen = None, None, set()
    for r in sorted(runs, key=lambda r: str(r.path)):
        g = gripper_of(r)
        if not ("spine_angle_deg" in g and "friction_coefficient" in g):
            continue
        try:
            m = GripperModel(**g)
        except (TypeError, ValueError) as exc:
            messages.append(f"{r.path}: manifest gripper is not a gripper model ({str(exc).splitlines()[0]})")
            continue
        seen.add((m.spine_angle_deg, m.friction_coefficient))
        if model is None:
            model, where = m, r.path
    if len(seen) > 1:
        messages.append(f"runs use grippers with different spine angle / friction; θ_s,min(theory) from {where}")
    if model is None:
        th["theta_s_min_theory_deg"] = Threshold(
            "theta_s_min_theory_deg", None, rule, sf_range=ALWAYS,
            note="no run's manifest gives the gripper's spine angle α and friction coefficient μ_s")
        return
    value = model.theta_s_min_theory_deg
    emp = th.get("theta_s_min_deg")
    note = (f"empirical θ_s,min {emp.value:g}° is {emp.value - value:+.1f}° from theory"
            if emp is not None and emp.value is not None else None)
    th["theta_s_min_theory_deg"] = Threshold(
        "theta_s_min_theory_deg", value, rule,
        inputs={"gripper": model.name, "spine_angle_deg": model.spine_angle_deg,
                "friction_coefficient": model.friction_coefficient, "run": str(where)},
        sf_range=ALWAYS, note=note)


def _table_ii(src, target: float, fpmin: float, tables: dict, th: dict, messages: list[str]) -> None:
    rule_gr = ("GR_min, f_u,min = the tightest rule 'GR ≥ g and f_u ≥ u' that accepts every finger set with mean "
               "F_p ≥ F* and rejects every other (Table II, GR = n_f / n_t, f_u = n_u)")
    parts = []
    for r, d in src:
        n_t = gripper_of(r).get("finger_count")
        if not isinstance(n_t, int) or n_t < 1:
            messages.append(f"{r.path}: manifest has no gripper finger_count; GR assumes n_t = {N_T_DEFAULT}")
            n_t = N_T_DEFAULT
        parts.append(d.assign(n_t=n_t))
    df = concat(parts)
    if df.empty:
        for name in ("GR_min", "f_u_min"):
            th[name] = Threshold(name, None, rule_gr, published=PUBLISHED[name],
                                 note="no Table II data (pull runs with several finger sets)")
        return
    df = drop_incomplete(df, ["fingers", "n_f", "n_u", "peak_force_N"], "Table II", messages)
    extra = varying(df, ["surface", "surface_incline_deg", "pull_angle_deg"])
    sets = T.table_ii_sets(df, extra)
    for f in sets.loc[(sets["n_f_varies"] > 1) | (sets["n_t_varies"] > 1), "fingers"]:
        messages.append(f"finger set {f}: runs disagree on n_f or n_t; the first is used")
    frame = T.table_ii_frame(sets, extra, target)
    notes = ["GR = n_f / n_t is the share of fingers fitted (Table II); in perception GR is the share of fingers "
             "whose contact meets θ_s,min (docs/contracts.md §5)"]
    notes_ii: list[str] = []
    if extra:
        notes.append(f"the runs differ in {', '.join(extra)}: one row per combination, and the rule is derived over "
                     f"all of them")
    gr, fu, mean = (sets[c].to_numpy(float) for c in ("GR", "n_u", "mean_N"))
    rule = TH.gr_fu_rule(gr, fu, mean, target)
    note = None
    if rule.gr_min is None:
        note = f"no finger set reaches F* = {target:.2f} N"
    elif not rule.separates:
        note = (f"no rule separates the sets: the rule with fewest errors ({rule.false_accepts} set(s) accepted "
                f"below F*, {rule.false_rejects} rejected at or above it)")
    elif rule.n_holding == rule.n_sets:
        note = "every finger set reaches F*: the rule is only bounded by the weakest set"
    set_list = [{"fingers": str(s.fingers), "GR": float(s.GR), "f_u": float(s.n_u), "mean_N": float(s.mean_N),
                 "holds": bool(s.mean_N >= target - TH.EPS)} for s in sets.itertuples()]
    common = {"target_force_N": target, "false_accepts": rule.false_accepts, "false_rejects": rule.false_rejects,
              "separates": rule.separates, "sets": set_list}

    def at(f: float, which: str):
        r = TH.gr_fu_rule(gr, fu, mean, f)
        return (r.gr_min if which == "GR" else r.f_u_min), r.separates

    gone = C.missing_cells([r for r, _ in src], df, ["fingers"])
    undetermined = None
    if gone:
        undetermined = (f"not determined: designed finger set(s) {', '.join(str(c[0]) for c in gone)} have no ok "
                        f"trial, and the rule must sort every set (from the sets that were run it would be GR ≥ "
                        f"{C.show(rule.gr_min)}, f_u ≥ {C.show(rule.f_u_min)})")
        note = undetermined + ("; " + note if note else "")
        notes_ii = [f"NOT RUN: designed finger set(s) {', '.join(str(c[0]) for c in gone)} have no ok trial"]
    else:
        notes_ii = []
    for name, value, which in (("GR_min", rule.gr_min, "GR"), ("f_u_min", rule.f_u_min, "f_u")):
        th[name] = Threshold(name, None if gone else value, rule_gr, inputs=common, note=note,
                             published=PUBLISHED[name], undetermined=undetermined,
                             sf_range=None if gone else TH.sf_range(mean, lambda f, w=which: at(f, w), target, fpmin))
    for r, _ in src:
        text = (_printed(r, "table_ii") or {}).get("text", {})
        claim = text.get("fewest_fingers_F_p_N")
        if claim is not None and len(sets):
            few = sets.loc[sets["n_f"] == sets["n_f"].min()]
            got = ", ".join(f"{f} {m:.2f} N" for f, m in zip(few["fingers"], few["mean_N"], strict=True))
            if (few["mean_N"] - float(claim)).abs().min() > T.PRINT_TOL:
                notes.append(f"{'paper' if r.source == 'published' else r.path}: the text says F_p drops to "
                             f"{float(claim):g} N with the fewest fingers, but the table gives {got}")
    notes += notes_ii
    if rule.gr_min is not None:
        notes.append(f"rule: GR ≥ {rule.gr_min:g} and f_u ≥ {rule.f_u_min:g}" + ("" if rule.separates else
                                                                                 " (" + note + ")"))
    tables["table_ii"] = TableResult("table_ii", "Pull-off force F_p per finger combination (Table II)", frame, notes,
                                     sorted({r.path for r, _ in src}),
                                     keys=[*(T.NAMES[k] for k in extra), "Fingers"],
                                     measured=["F_p mean [N]", "F_p SD [N]"])


def _printed(run: RunData, key: str):
    p = run.manifest.get("printed")
    return p.get(key) if isinstance(p, dict) else None


def _table_iii(src, tables: dict, messages: list[str]) -> None:
    df = concat([d for _, d in src])
    if df.empty:
        return
    df = drop_incomplete(df, ["handhold", "gt_x_mm", "gt_y_mm", "gt_z_mm"], "Table III", messages)
    pos = T.table_iii_positions(df)
    frame, summary = T.table_iii_frame(pos)
    notes = ["Range error = |‖calculated‖ − ‖ground truth‖| (the paper's error, a difference of ranges from the "
             "world origin); 3-D error = ‖calculated − ground truth‖"]
    for h in pos.loc[pos["n"] < pos["n_trials"], "handhold"]:
        r = pos[pos["handhold"] == h].iloc[0]
        notes.append(f"handhold {h:g} found in {int(r.n)} of {int(r.n_trials)} trial(s)")
    for h in pos.loc[pos["gt_varies"].astype(bool), "handhold"]:
        notes.append(f"handhold {h:g}: the runs give different ground truths; their mean is used")
    for r, d in src:
        printed = _printed(r, "table_iii")
        if printed:
            notes += T.table_iii_printed_notes(T.table_iii_positions(d), printed, "paper" if r.source == "published"
                                               else str(r.path))
    tables["table_iii"] = TableResult("table_iii", "Handhold positions: calculated vs ground truth (Table III)",
                                      frame, notes, sorted({r.path for r, _ in src}), summary=summary,
                                      keys=["Handhold"], measured=T.TABLE_III_MEASURED)


def _table_iv(src, tables: dict, messages: list[str]) -> None:
    df = concat([d for _, d in src])
    if df.empty:
        return
    df = drop_incomplete(df, ["plane", "side"], "Table IV", messages)
    df = df.assign(side=df["side"].astype(str).str.strip().str.upper())
    odd = sorted(set(df["side"]) - {"L", "R"})
    if odd:
        raise InputError(f"{src[0][0].path}: side {odd[0]!r} in Table IV data; expected L or R")
    contacts = T.table_iv_contacts(df)
    frame, summary = T.table_iv_frame(contacts)
    notes = ["Pos. error = |‖(u, v)‖ − ‖CAD (u, v)‖| (the paper's, a difference of distances from O); "
             "2-D error = ‖(u, v) − CAD (u, v)‖; slope error = |θ_s − true θ_s|"]
    missing = contacts[contacts["u_mm"].isna()]
    for r in missing.itertuples():
        notes.append(f"plane {r.plane:g} {r.side}: no contact found")
    for r, d in src:
        printed = _printed(r, "table_iv")
        if printed:
            c = T.table_iv_contacts(d.assign(side=d["side"].astype(str).str.strip().str.upper()))
            _, s = T.table_iv_frame(c)
            notes += T.table_iv_printed_notes(c, s, printed, "paper" if r.source == "published" else str(r.path))
    tables["table_iv"] = TableResult("table_iv", "Contact positions and slopes per section plane (Table IV)", frame,
                                     notes, sorted({r.path for r, _ in src}), summary=summary,
                                     keys=["Plane"], measured=T.table_iv_measured(frame))


def _samples(src, target: float, th: dict, tables: dict, messages: list[str]) -> None:
    df = concat([d for _, d in src])
    if df.empty:
        return
    df = drop_incomplete(df, ["sample"], "the sample evaluation", messages)
    gr, fu = th.get("GR_min"), th.get("f_u_min")
    frame = T.samples_frame(df, target, gr.value if gr else None, fu.value if fu else None)
    notes = [f"Agrees: the verdict is 'suitable' exactly when the mean F_p reaches F* = {target:.2f} N",
             "GR here is the share of fingers whose contact meets θ_s,min (perception), not Table II's share of "
             "fingers fitted"]
    if "Agrees" in frame and not frame["Agrees"].all():
        notes.append("verdict and force disagree for " + ", ".join(frame.loc[~frame["Agrees"], "Sample"].astype(str)))
    tables["samples"] = TableResult("samples", "Sample evaluation: predicted suitability vs pull-off force "
                                    "(paper 000, Sec. V-D)", frame, notes, sorted({r.path for r, _ in src}),
                                    keys=["Sample"], measured=["GR", "f_u", "F_p mean [N]", "F_p SD [N]"],
                                    summary={"agree": int(frame["Agrees"].sum()) if "Agrees" in frame else 0,
                                             "samples": len(frame)})


def _grip_state(src, tables: dict, th: dict, messages: list[str]) -> None:
    df = concat([d for _, d in src])
    specs = (
        ("W_th_grasp", "grasp_fail", "W_max", "grasp_success", "W_min",
         "W_th^grasp lies between the highest W of failed grasps and the lowest W of successful ones "
         "(successful grasp: W > W_th; paper 001 eq. 3)"),
        ("W_th_release", "release_success", "W_max", "release_fail", "W_min",
         "W_th^release lies between the highest W of successful releases and the lowest W of failed ones "
         "(successful release: W < W_th; paper 001 eq. 4)"),
    )
    if not df.empty:
        df = drop_incomplete(df, ["case"], "the grip-state table", messages)
        unknown = sorted(set(df["case"]) - set(T.CASES))
        if unknown:
            messages.append(f"grip-state cases {', '.join(map(repr, unknown))} are not one of {', '.join(T.CASES)}; "
                            f"they take no part in W_th")
    gone_cases = {c[0] for c in C.missing_cells([r for r, _ in src], df, ["case"])} if not df.empty else set()
    for name, low_case, low_col, high_case, high_col, rule in specs:
        if df.empty:
            lo_p, hi_p = PUBLISHED_GAPS[name]
            th[name] = Threshold(name, None, rule, sf_range=ALWAYS, note="no grip-state data",
                                 published=(lo_p + hi_p) / 2,
                                 published_note=f"midpoint of the paper's gap [{lo_p:g}, {hi_p:g}]")
            continue
        below = df.loc[df["case"] == low_case, low_col]
        above = df.loc[df["case"] == high_case, high_col]
        gap = TH.w_gap(below, above)
        missing = [f"{c} ({col})" for c, col, s in ((low_case, low_col, below), (high_case, high_col, above))
                   if pd.to_numeric(s, errors="coerce").dropna().empty]
        note = undetermined = None
        never = [c for c in (low_case, high_case) if c in gone_cases]
        if never:
            undetermined = (f"not determined: designed case(s) {', '.join(never)} have no ok trial, and "
                            f"{name} lies between two cases")
            note = undetermined
        elif missing:
            note = "no data for " + " and ".join(missing)
        elif gap.overlap:
            note = (f"overlap: {low_case} reaches W = {gap.low:.3f} but {high_case} goes down to W = {gap.high:.3f}; "
                    f"no threshold separates them")
        interval = (gap.low, gap.high) if gap.low is not None and gap.high is not None else None
        lo_p, hi_p = PUBLISHED_GAPS[name]
        published = {"published": (lo_p + hi_p) / 2,
                     "published_note": f"midpoint of the paper's gap [{lo_p:g}, {hi_p:g}] (paper 001 Sec. 4.4 prints "
                                       f"the extremes of W_n per case, no single threshold)"}
        th[name] = Threshold(name, gap.value, rule, **published,
                             inputs={f"{low_case}_{low_col}": gap.low, f"{high_case}_{high_col}": gap.high,
                                     "n_" + low_case: int(below.size), "n_" + high_case: int(above.size)},
                             interval=interval, margin=gap.margin, overlap=gap.overlap, note=note, sf_range=ALWAYS,
                             undetermined=undetermined)
    if df.empty:
        return
    frame = T.grip_state_frame(df, {k: th[k].value for k in ("W_th_grasp", "W_th_release")})
    notes = ["W near 1: the commanded and observed limb velocities disagree, i.e. the gripper holds the limb "
             "(the thresholds of paper 001 mean this, whatever its text says; docs/contracts.md §5)"]
    for name, label in (("W_th_grasp", "W_th^grasp"), ("W_th_release", "W_th^release")):
        t = th[name]
        if t.value is not None:
            notes.append(f"{label} = {t.value:.3f} (midpoint of ({t.interval[0]:.3f}, {t.interval[1]:.3f}), "
                         f"margin ±{t.margin:.3f})")
        else:
            notes.append(f"{label}: {t.note}")
    if any(r.source == "published" for r, _ in src):
        notes.append("published: only the decisive extreme of each case (W_min of successful grasps and failed "
                     "releases, W_max of the others); the other column is empty")
    tables["grip_state"] = TableResult("grip_state", "Grip state: W_n extremes per case (paper 001, Sec. 4.4)",
                                       frame, notes, sorted({r.path for r, _ in src}),
                                       keys=["Case"], measured=["W_min", "W_max"])


def _map(src, tables: dict, messages: list[str]) -> None:
    df = concat([d for _, d in src])
    if df.empty:
        return
    frame = T.map_frame(df)
    notes = ["One row per handhold found on a trial's fused terrain map (map_wall); GR and f_u are perception's "
             "(share of fingers whose contact meets θ_s,min); 'unobserved' counts fingers with a contact that no "
             "view measured, 'views' the fewest and most frames that saw the hold's footprint"]
    n_un = int((frame["Unobserved"] > 0).sum()) if len(frame) else 0
    if n_un:
        notes.append(f"{n_un} of {len(frame)} handhold(s) have a finger contact no view measured: their verdict "
                     f"rests on filled-in relief")
    tables["map"] = TableResult("map", "Handholds on the fused terrain maps (map_wall, paper 001 Sec. 3)", frame,
                                notes, sorted({r.path for r, _ in src}), keys=["Trial", "Handhold"],
                                measured=["X [mm]", "Y [mm]", "Z [mm]", "GR", "f_u"])

