"""The tidy columns of trials.csv (docs/contracts.md §4.4): what the runner writes and the analysis reads."""

from __future__ import annotations

#: besides trial, rep, status and error, the columns each procedure writes
COLUMNS: dict[str, list[str]] = {
    "pull": ["surface", "surface_incline_deg", "pull_angle_deg", "fingers", "n_f", "n_u", "peak_force_N"],
    "detect": ["handhold", "x_mm", "y_mm", "z_mm", "gt_x_mm", "gt_y_mm", "gt_z_mm"],
    "slope": ["plane", "side", "u_mm", "v_mm", "slope_deg", "cad_u_mm", "cad_v_mm", "true_slope_deg"],
    "evaluate": ["sample", "GR", "f_u", "suitable", "peak_force_N"],
    "grip_state": ["case", "gripper", "W_min", "W_max"],
    # map: one row per handhold found on the trial's fused terrain map; x/y/z_mm its world centroid (top),
    # n_unobserved its fingers with a contact the map did not measure, views_min / views_max the fewest /
    # most frames that saw a measured cell of its footprint
    "map": ["handhold", "x_mm", "y_mm", "z_mm", "GR", "f_u", "suitable", "n_unobserved", "views_min", "views_max"],
}
BASE_COLUMNS = ["trial", "rep", "status", "error"]
