"""Procedures that drive a robot's hand-eye camera and limb: grip state (live or recorded as CSV or ROS bags)
and terrain maps from several views."""

from __future__ import annotations

import math
import re
from typing import Literal

from pydantic import Field, field_validator, model_validator

from suregrip.protocol.strict import FieldError, Strict

#: a message field path such as `pose.pose.position`; a variance path may end in `[i]` or `[i,j,k]` (mean)
_FIELD_PATH = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_INDEXED_PATH = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*(\[\d+(,\d+)*\])?")


class RecordedCsv(Strict):
    """Column names of a grip-state trial recorded as CSV: one row per sample, positions and variance in mm."""

    t_s: str = Field("t_s", min_length=1, description="Time column, seconds.")
    desired_mm: tuple[str, str, str] = Field(("des_x_mm", "des_y_mm", "des_z_mm"),
                                             description="Commanded position columns x, y, z (mm).")
    odometry_mm: tuple[str, str, str] = Field(("vo_x_mm", "vo_y_mm", "vo_z_mm"),
                                              description="Visual-odometry position columns x, y, z (mm).")
    var_mm2: str = Field("var_mm2", min_length=1, description="Odometry position variance column (mm²); not read "
                         "when recorded.variance_mm2 is given.")


class RecordedTopics(Strict):
    """Where `labrun import` finds a grip-state trial recorded by another robot stack (ROS 1 / ROS 2 bag or CSV).

    The desired positions are resampled onto the odometry times by linear interpolation.
    """

    desired_topic: str = Field("/desired_pose", min_length=1, description="Topic of the commanded pose.")
    desired_position: str = Field("pose.position", description="Field path of the commanded position "
                                  "(geometry_msgs/PoseStamped: pose.position).")
    odometry_topic: str = Field("/odom", min_length=1, description="Topic of the visual-odometry pose.")
    odometry_position: str = Field("pose.pose.position", description="Field path of the odometry position "
                                   "(nav_msgs/Odometry, PoseWithCovarianceStamped: pose.pose.position).")
    odometry_variance: str | None = Field("pose.covariance[0]", description="Field path of the position variance "
                                          "in units²; [0,7,14] takes the mean of x, y, z.")
    variance_mm2: float | None = Field(None, gt=0, description="Constant odometry variance (mm²) for bags and CSV "
                                       "files that carry none; replaces odometry_variance and csv.var_mm2.")
    units: Literal["m", "mm"] = Field("m", description="Unit of the bag positions (ROS: metres).")
    time: Literal["header", "bag"] = Field("header", description="Sample time: the message header stamp, or the "
                                           "time the bag recorded the message.")
    csv: RecordedCsv = Field(default_factory=RecordedCsv, description="Column names of CSV trials.")

    @field_validator("desired_position", "odometry_position")
    @classmethod
    def _position_path(cls, v: str) -> str:
        if not _FIELD_PATH.fullmatch(v):
            raise ValueError(f"{v!r} is not a field path (names joined by dots, e.g. pose.pose.position)")
        return v

    @field_validator("odometry_variance")
    @classmethod
    def _variance_path(cls, v: str | None) -> str | None:
        if v is not None and not _INDEXED_PATH.fullmatch(v):
            raise ValueError(f"{v!r} is not a field path (e.g. pose.covariance[0], or pose.covariance[0,7,14] "
                             "for the mean of x, y, z)")
        return v

    @model_validator(mode="after")
    def _one_variance(self) -> RecordedTopics:
        if self.variance_mm2 is not None and "odometry_variance" in self.model_fields_set \
                and self.odometry_variance is not None:
            raise FieldError(("variance_mm2",), "give either odometry_variance (a field) or variance_mm2 "
                             "(a constant), not both", at_key=True)
        return self


class GripStateProcedure(Strict):
    """Move the limb in a straight line after closing/opening and record commanded vs seen motion."""

    kind: Literal["grip_state"]
    move_mm: tuple[float, float, float] = Field((0.0, 20.0, 0.0), description="Straight-line move, world mm.")
    duration_s: float = Field(5.0, gt=0)
    rate_hz: float = Field(30.0, gt=0, le=1000)
    window: int = Field(10, ge=1, description="N of the weighted moving average W_n (eq. 2).")
    baseline_s: float = Field(0.2, gt=0, description="Velocity is differentiated over this baseline.")
    odometry: Literal["limb", "camera"] = Field("limb", description="Where the seen motion comes from: the "
                                                "limb's own (encoders, or the simulated limb's VO model), or "
                                                "visual odometry on the rig camera's colour + depth frames.")
    W_th_grasp: float = Field(0.735, gt=0, lt=1, description="Live decision, gripper closed: hooked when W >= "
                              "this (default: midpoint of the paper's 0.58-0.89; `labrun derive` gives your rig's).")
    W_th_release: float = Field(0.835, gt=0, lt=1, description="Live decision, gripper open: released when W <= "
                                "this (default: midpoint of the paper's 0.76-0.91).")
    recorded: RecordedTopics = Field(default_factory=RecordedTopics, description="Topics, fields and columns of "
                                     "trials recorded elsewhere (labrun import).")


#: built-in terrains a simulated rig can show in a map protocol (suregrip/sim/world.py::MAP_SCENES)
MAP_SCENE_NAMES = ("cone75", "cone50", "cone60", "cone70", "fig7", "climblab-boulder", "climblab-testfield")
#: a view must look at the wall within this angle of square to it (grazing views see nothing useful)
MAX_VIEW_OBLIQUITY_DEG = 80.0


class MapView(Strict):
    """One pose of the hand-eye camera: where it is and which point it looks at, world mm (docs/contracts.md §3).

    World frame: x right along the wall, y up along it, z out of the wall towards the robot, so a camera
    450 mm in front of the wall origin is eye_mm [0, 0, 450]. Image up is world +y (the camera is not rolled).
    """

    eye_mm: tuple[float, float, float] = Field(description="Camera centre, world mm; z > 0 is in front of the wall.")
    target_mm: tuple[float, float, float] = Field(description="The point the optical axis goes through, world mm "
                                                  "(usually on the wall, z = 0, or on the hold).")

    @model_validator(mode="after")
    def _looks_at_the_wall(self) -> MapView:
        eye, target = self.eye_mm, self.target_mm
        if not all(v == v and abs(v) < 1e7 for v in (*eye, *target)):
            raise ValueError("eye_mm and target_mm must be finite numbers of mm")
        if eye[2] <= 0:
            raise FieldError(("eye_mm",), f"the camera at z = {eye[2]:g} mm is not in front of the wall "
                             "(world z points out of the wall towards the robot: give z > 0)")
        d = [t - e for t, e in zip(target, eye, strict=True)]
        norm = sum(x * x for x in d) ** 0.5
        if norm < 1e-6:
            raise FieldError(("target_mm",), "target_mm is the camera position itself (give the point it looks at)")
        obliquity = math.degrees(math.acos(max(-1.0, min(1.0, -d[2] / norm))))
        if obliquity > MAX_VIEW_OBLIQUITY_DEG:
            raise FieldError(("target_mm",), f"the camera looks {obliquity:.0f}° away from square to the wall "
                             f"(at most {MAX_VIEW_OBLIQUITY_DEG:g}°): target_mm needs a smaller z than eye_mm, "
                             "e.g. a point on the wall (z = 0)")
        if math.hypot(d[0], d[2]) < 1e-6 * norm:
            raise FieldError(("target_mm",), "the camera looks straight up or down the wall (image up is world +y)")
        return self


class MapProcedure(Strict):
    """Move the hand-eye camera through views, fuse a terrain map (docs/contracts.md §4.7), detect handholds on it."""

    kind: Literal["map"]
    views: list[MapView] = Field(min_length=1, max_length=100, description="Camera poses, one depth frame each. "
                                 "A simulated camera is moved there; with a camera the rig cannot move, the operator "
                                 "places it at each pose and confirms (the declared pose is taken as measured).")
    cell_mm: float = Field(1.0, gt=0, le=50, description="Map cell size, mm.")
    bounds_mm: tuple[float, float, float, float] | None = Field(
        None, description="Map extent (x_min, x_max, y_min, y_max), world mm; default: everything the views saw.")
    scene: Literal[MAP_SCENE_NAMES] = Field(  # type: ignore[valid-type]
        "cone75", description="Simulated rig only: which built-in terrain the simulated wall shows (cone75: the "
        "110 mm 75° cone of the terrain-map tests; cone50/60/70: the paper's 135 mm cones; fig7: the four holds of "
        "Fig. 7; climblab-*: the ClimbLab heightfields). Ignored by real cameras.")

    @field_validator("bounds_mm")
    @classmethod
    def _bounds(cls, v: tuple[float, float, float, float] | None) -> tuple[float, float, float, float] | None:
        if v is not None and not (v[0] < v[1] and v[2] < v[3]):
            raise ValueError(f"bounds_mm {list(v)} must be [x_min, x_max, y_min, y_max] with min < max")
        return v
