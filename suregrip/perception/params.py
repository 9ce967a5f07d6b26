"""Every size and choice of the detection pipeline in one frozen record, checked when it is made."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

from suregrip.errors import InputError

#: what relief is measured above (DetectParams.wall; labrun detect --wall)
Wall = Literal["auto", "pose", "mode", "local", "plane"]
WALLS: tuple[str, ...] = get_args(Wall)


@dataclass(frozen=True)
class DetectParams:
    """Every size in the pipeline; the defaults are the paper's where it gives one.

    wall: what relief is measured above.
      'mode'  the paper: one wall depth, the mode of the frame (a flat board seen square-on);
      'plane' a RANSAC plane (a flat board seen at an angle);
      'local' the wall behind each hold (natural terrain: folded, tilted, holds touching), see
              local_wall.py; touching holds are then split into one handhold each (split.py);
      'pose'  the wall is the world's z = 0 plane (DESIGN.md §3), from the camera pose (the limb's
              kinematics): the frame is resampled into a wall map first (terrain_map.single_view_map:
              relief above the wall on a grid, cells no ray reached unobserved) and detection runs
              on the map, so sections and slopes are in the wall frame whatever the view;
      'auto'  (default) 'pose' when a pose is given and the camera looks at the wall more than
              oblique_deg off its normal; else 'mode' when the frame is a flat board, that is at
              least flat_share of the measured pixels lie within flat_tol_mm of the mode, else 'local'.
    """

    wall: Wall = "auto"
    margin_mm: float = 4.0             # 0 reproduces eq. (5)
    median_ksize: int = 5
    close_ksize: int = 9
    min_area_px: int = 200
    min_height_mm: float = 8.0         # a candidate must stand this proud of the wall to be hooked at all
    # 'outline': the footprint's, unless more than outline_unseen_share of the wall around the region
    # went unmeasured (a hidden side): then the centre of the circle through the outline that was seen
    centroid: Literal["footprint", "mean", "outline"] = "footprint"
    outline_unseen_share: float = 0.15
    # ... and only when the seen outline covers at least outline_min_arc_deg around that centre: a
    # circle through a shorter arc (a hold seen as a sliver, its far side in shadow) is not fixed by it
    outline_min_arc_deg: float = 120.0
    # ... and only when that outline is a circle: outline_circle_share of its points within 2 mm of the
    # circle (a cone or a cap: 0.9 and more through D435i noise; the fig7 rock's outline: 0.3, whose
    # circle centre lies 22-28 mm off); a hold of another shape keeps its footprint centroid. Natural
    # holds spread over 0.1-0.8; their circle centres and footprints score alike against Tohoku's points
    outline_circle_share: float = 0.5
    # ... and a region of less wall than shadowed_min_area_mm2 whose surround went partly unseen (more
    # than outline_unseen_share) is taken for a piece of a hold cut off by a shadow or the view's
    # edge, and dropped; a smaller hold seen whole is kept (down to min_area_px). 1500 mm2 (a 44 mm
    # disc) is about a third of the ClimbLab test field's smallest hold seen square-on
    shadowed_min_area_mm2: float = 1500.0
    band_mm: float = 4.0               # points within band_mm/2 of a section line; widened to ~2 px at range
    bin_mm: float = 0.5                # widened to a third of a pixel at range (past ~0.58 m on a D435i)
    smooth_mm: float = 3.0
    slope_window_mm: float = 12.0
    min_observed_share: float = 0.5
    reach_margin_mm: float = 6.0
    # wall='auto': a flat board has at least flat_share of its measured pixels within flat_tol_mm
    # of the mode (four holds on a board: ~0.9; the ClimbLab test field: 0.26 at 0.45 m, 0.33 at 0.8 m)
    flat_tol_mm: float = 5.0
    flat_share: float = 0.5
    # wall='auto' with a pose: the pose's wall is used once the optical axis is this far off the normal
    oblique_deg: float = 2.0
    # wall='local': the wall is a grey opening of the relief with a flat square of local_window_mm
    # (larger than any hold: a hold narrower than the square is removed from the wall), computed
    # on a coarse grid of local_cell_mm cells
    local_window_mm: float = 160.0
    local_cell_mm: float = 6.0
    # wall='local': touching holds are split when each dome rises split_dynamic_mm above the saddle
    # between them; a dome's marker is its cap within split_cap_mm of its top. 0 disables the split.
    split_dynamic_mm: float = 5.0
    split_cap_mm: float = 2.0

    def __post_init__(self) -> None:
        for name in ("median_ksize", "close_ksize"):
            k = getattr(self, name)
            if k < 1 or (name == "median_ksize" and k > 1 and k % 2 == 0):
                raise InputError(f"detect parameters: {name} = {k} must be a positive odd size")
        if not (math.isfinite(self.margin_mm) and self.margin_mm >= 0):
            raise InputError(f"detect parameters: margin_mm = {self.margin_mm} must be a finite number >= 0")
        if self.wall not in WALLS:
            raise InputError(f"detect parameters: wall must be one of {', '.join(WALLS)}, not {self.wall!r}")
        for name in ("local_window_mm", "local_cell_mm"):
            if not getattr(self, name) > 0:
                raise InputError(f"detect parameters: {name} = {getattr(self, name)} must be > 0")
        if not 0 <= self.flat_share <= 1:
            raise InputError(f"detect parameters: flat_share = {self.flat_share} must lie in [0, 1]")
        if self.split_dynamic_mm < 0 or self.split_cap_mm < 0:
            raise InputError("detect parameters: split_dynamic_mm and split_cap_mm must be >= 0")
        if not 0 <= self.outline_min_arc_deg <= 360 or self.shadowed_min_area_mm2 < 0:
            raise InputError("detect parameters: outline_min_arc_deg must lie in [0, 360], shadowed_min_area_mm2 >= 0")
        if not 0 <= self.outline_circle_share <= 1:
            raise InputError(f"detect parameters: outline_circle_share = {self.outline_circle_share} "
                             "must lie in [0, 1]")
        if self.centroid not in ("footprint", "mean", "outline"):
            raise InputError(
                f"detect parameters: centroid must be 'footprint', 'mean' or 'outline', not {self.centroid!r}"
            )
