"""The protocol file format: what to vary, how often, in what order, and what to tell the operator.

One pydantic model per procedure kind, chosen by `procedure.kind`. Unknown fields are errors, so a
misspelt key is caught before a run starts, not silently ignored.
"""

from __future__ import annotations

import difflib
import math
import re
import string
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from suregrip.protocol.fingers import FingersError, check_fingers_syntax

ScalarLevel = int | float | str


class FieldError(ValueError):
    """A validator's complaint about one field below the model, so a loader can point at that field's line."""

    def __init__(self, loc: tuple[str | int, ...], message: str, *, at_key: bool = False) -> None:
        super().__init__(message)
        self.loc = tuple(loc)
        self.at_key = at_key


#: seeds are what numpy's generators take: whole numbers from 0 (recorded in the manifest)
MAX_SEED = 2**63 - 1
#: a design larger than this is refused unless the protocol raises max_trials (at 1 s a trial, ~3 hours)
DEFAULT_MAX_TRIALS = 10_000
#: the most max_trials may say: the runner keeps the trial list (and the journal's index) in memory
MAX_TRIALS_CAP = 1_000_000
#: an operator text's {field:spec}: at most a width and a number's precision, e.g. {x:.1f}, {n:3d}, {p:.0%}
FORMAT_SPEC = re.compile(r"^(\d{1,2})?(\.\d)?[dfgeE%]?$")


def _level_key(level: object) -> tuple[str, object]:
    """Levels compare by value: 50 and 50.0 are one level, "50" is another."""
    if isinstance(level, int | float) and not isinstance(level, bool):
        return ("number", float(level))
    return (type(level).__name__, level)


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)   # .inf and .nan are typos, never settings


class Order(Strict):
    """Trial order: as designed, shuffled with a seed, or in blocks of one factor level (shuffled within)."""

    kind: Literal["sequential", "randomised", "blocked"] = "sequential"
    by: str | None = Field(None, description="Factor whose level changes only between blocks (blocked order).")
    seed: int | None = Field(None, ge=0, le=MAX_SEED, description="Shuffle seed; --seed overrides it.")

    @model_validator(mode="after")
    def _by_needed(self) -> Order:
        if self.kind == "blocked" and not self.by:
            raise ValueError("a blocked order needs 'by: <factor name>'")
        if self.kind != "blocked" and self.by:
            raise FieldError(("by",), f"'by' only applies to a blocked order, not {self.kind!r}", at_key=True)
        return self


class Instructions(Strict):
    """Text shown to the operator; {factor} placeholders are filled with the trial's levels."""

    setup: str | None = Field(None, description="Once, before the first trial.")
    trial: str | None = Field(None, description="Before every trial.")
    on_change: dict[str, str] = Field(default_factory=dict,
                                      description="Per factor: shown when that factor's level changes.")


class Analysis(Strict):
    """Inputs of the threshold derivation (paper 000, Sec. V-A)."""

    robot_mass_kg: float = Field(5.5, gt=0)
    gravity_m_s2: float = Field(1.62, gt=0, description="Lunar gravity by default.")
    supporting_limbs: int = Field(3, ge=1)
    safety_factor: float = Field(2.5, gt=0)


class PullProcedure(Strict):
    """Pull the closed gripper off a surface with a force gauge until it detaches (Tables I, II)."""

    kind: Literal["pull"]
    timeout_s: float = Field(30.0, gt=0, description="Give up on a trial that has not detached by then.")
    sample_rate_hz: float = Field(100.0, gt=0, le=5000)
    detach_drop_fraction: float = Field(0.5, gt=0, lt=1, description="Detached once force falls below this "
                                        "share of the peak.")
    min_peak_N: float = Field(0.2, ge=0, description="Below this the gripper never held; the trial fails.")


class HandholdTruth(Strict):
    id: int = Field(ge=1)
    position_mm: tuple[float, float, float]


class DetectProcedure(Strict):
    """Capture frames of a wall, find handholds, compare with measured positions (Table III)."""

    kind: Literal["detect"]
    frames: int = Field(5, ge=1, le=1000)
    handholds: list[HandholdTruth] = Field(min_length=1, description="Ground-truth world positions.")
    match_within_mm: float = Field(40.0, gt=0)


class ConeGeometry(Strict):
    base_diameter_mm: float = Field(135.0, gt=0)
    height_mm: float = Field(61.0, gt=0)
    incline_deg: float = Field(60.0, gt=0, lt=90)


class SlopeProcedure(Strict):
    """Contacts and slopes on the five section planes of a cone, against CAD values (Table IV)."""

    kind: Literal["slope"]
    frames: int = Field(5, ge=1, le=1000)
    cone: ConeGeometry = ConeGeometry()


class Sample(Strict):
    name: str = Field(min_length=1)
    description: str | None = None


class EvaluateProcedure(Strict):
    """Rate each sample from depth (GR, f_u, verdict), then pull it at 0° to check the verdict."""

    kind: Literal["evaluate"]
    frames: int = Field(3, ge=1, le=1000)
    samples: list[Sample] = Field(min_length=1)
    pull: PullProcedure = PullProcedure(kind="pull")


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


Procedure = Annotated[
    PullProcedure | DetectProcedure | SlopeProcedure | EvaluateProcedure | GripStateProcedure
    | MapProcedure,
    Field(discriminator="kind"),
]

#: columns each procedure's trials.csv must be able to fill from factors, fixed values or measurement
PROCEDURE_FACTORS = {
    "pull": {"surface", "surface_incline_deg", "pull_angle_deg", "fingers"},
    "detect": set(),
    "slope": set(),
    "evaluate": {"sample"},
    "grip_state": {"case"},
    "map": set(),
}
GRIP_CASES = ("grasp_success", "grasp_fail", "release_success", "release_fail")
#: placeholders the runner fills in trial and on_change text besides the trial's factor levels and fixed
#: values (none today: runner.run fills them from the trial's condition; setup text gets no values at all)
INSTRUCTION_FIELDS: tuple[str, ...] = ()


class Protocol(Strict):
    """One experiment: a procedure, the factors it varies, repetitions, order, words for the operator."""

    name: str = Field(pattern=r"^[A-Za-z0-9_\-]+$", description="Folder name under results/.")
    title: str
    procedure: Procedure
    factors: dict[str, list[ScalarLevel]] = Field(default_factory=dict,
                                                   description="Factor name -> levels; full factorial.")
    fixed: dict[str, ScalarLevel] = Field(default_factory=dict, description="Constant columns of every trial.")
    repetitions: int = Field(1, ge=1, le=10000)
    max_trials: int = Field(DEFAULT_MAX_TRIALS, ge=1, le=MAX_TRIALS_CAP,
                            description="Refuse a design of more trials than this (a typo in the levels, "
                                        "a forgotten factor).")
    order: Order = Order()
    instructions: Instructions = Instructions()
    analysis: Analysis = Analysis()
    on_error: Literal["pause", "skip", "abort"] = "pause"
    max_consecutive_errors: int = Field(3, ge=1, le=1000,
                                        description="Stop the run (resumable) after this many trials in a row "
                                                    "failed on a device error: the device is gone, the rest "
                                                    "would fail too.")
    rig: str | None = Field(None, description="Rig file used when neither --rig nor LABRUN_RIG is given.")
    citation: str | None = None

    @field_validator("factors")
    @classmethod
    def _levels(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for name, levels in v.items():
            if not levels:
                raise FieldError((name,), f"factor {name!r} has no levels (list at least one)")
            seen: set[tuple[str, object]] = set()
            for i, x in enumerate(levels):
                key = _level_key(x)
                if key in seen:
                    raise FieldError((name, i), f"factor {name!r} repeats the level {x!r} (each level once; "
                                     "50 and 50.0 are the same level; use repetitions to run it more often)")
                seen.add(key)
        return v

    def n_trials(self) -> int:
        """Trials of the design (levels multiplied, times repetitions), counted without expanding it."""
        return math.prod(len(levels) for levels in self.factors.values()) * self.repetitions

    def levels_of(self, name: str) -> list[tuple[tuple[str | int, ...], Any]]:
        """Every (loc, value) a trial column takes: each factor level, or the fixed value."""
        if name in self.factors:
            return [(("factors", name, i), x) for i, x in enumerate(self.factors[name])]
        if name in self.fixed:
            return [(("fixed", name), self.fixed[name])]
        return []

    @model_validator(mode="after")
    def _cross(self) -> Protocol:
        both = sorted(set(self.factors) & set(self.fixed))
        if both:
            raise FieldError(("fixed", both[0]), f"{both[0]!r} is given both as a factor and as a fixed value "
                             "(keep one)", at_key=True)
        if self.order.kind == "blocked" and self.order.by not in self.factors:
            raise FieldError(("order", "by"), f"{self.order.by!r} is not one of the factors "
                             f"{sorted(self.factors)}")
        kind = self.procedure.kind
        given = set(self.factors) | set(self.fixed)
        missing = PROCEDURE_FACTORS[kind] - given
        if missing:
            raise ValueError(f"a {kind} protocol needs {sorted(missing)} as factors or fixed values "
                             "(add them under factors: or fixed:)")
        for name in self.instructions.on_change:
            if name not in self.factors:
                raise FieldError(("instructions", "on_change", name), f"{name!r} is not a factor "
                                 f"(on_change keys name factors: {', '.join(sorted(self.factors))})", at_key=True)
        if kind == "grip_state":
            for loc, c in self.levels_of("case"):
                if c not in GRIP_CASES:
                    raise FieldError(loc, f"grip_state case {c!r} is not one of {', '.join(GRIP_CASES)}")
        if kind == "evaluate":
            samples = self.procedure.samples  # type: ignore[union-attr]
            names = [s.name for s in samples]
            for i, n in enumerate(names):
                if n in names[:i]:
                    raise FieldError(("procedure", "samples", i, "name"), f"sample name {n!r} is used twice "
                                     "(each sample needs its own name)")
            for loc, s in self.levels_of("sample"):
                if s not in names:
                    raise FieldError(loc, f"sample {s!r} is not listed under procedure.samples "
                                     f"({', '.join(names)})")
        if kind == "detect":
            ids = [h.id for h in self.procedure.handholds]  # type: ignore[union-attr]
            for i, n in enumerate(ids):
                if n in ids[:i]:
                    raise FieldError(("procedure", "handholds", i, "id"), f"handhold id {n} is used twice "
                                     "(number the handholds 1, 2, 3, ...)")
        n = self.n_trials()
        if n > self.max_trials:
            sizes = " x ".join(f"{len(v)} {k}" for k, v in self.factors.items())
            raise FieldError(("factors",), f"the design has {n:,} trials ({sizes} x {self.repetitions} "
                             f"repetitions), more than max_trials {self.max_trials:,}; drop levels or factors, or "
                             f"set max_trials (up to {MAX_TRIALS_CAP:,}) if you mean it", at_key=True)
        self._check_pull_levels()
        self._check_placeholders()
        return self

    def _check_pull_levels(self) -> None:
        """Angles must be numbers in range and finger sets readable, so no trial fails on them mid-run."""
        for name, lo, hi, lo_open in (("pull_angle_deg", 0.0, 90.0, False), ("surface_incline_deg", 0.0, 90.0, True)):
            for loc, x in self.levels_of(name):
                number = isinstance(x, int | float) and not isinstance(x, bool)
                if not number or not ((lo < x) if lo_open else (lo <= x)) or not x <= hi or x != x:
                    bound = f"above {lo:g} and at most {hi:g}" if lo_open else f"from {lo:g} to {hi:g}"
                    raise FieldError(loc, f"{name} must be a number of degrees {bound}, got {x!r}")
        for loc, x in self.levels_of("fingers"):
            try:
                check_fingers_syntax(x)
            except FingersError as exc:
                raise FieldError(loc, f"{exc.what} ({exc.hint})") from None

    def _check_placeholders(self) -> None:
        """Every {name} in the operator's text must be something the runner can fill in."""
        trial_names = set(self.factors) | set(self.fixed) | set(INSTRUCTION_FIELDS)
        setup_names: set[str] = set()  # shown once before the first trial, with nothing filled in
        texts: list[tuple[tuple[str | int, ...], str, set[str]]] = []
        if self.instructions.setup:
            texts.append((("instructions", "setup"), self.instructions.setup, setup_names))
        if self.instructions.trial:
            texts.append((("instructions", "trial"), self.instructions.trial, trial_names))
        for factor, text in self.instructions.on_change.items():
            texts.append((("instructions", "on_change", factor), text, trial_names))
        for loc, text, known in texts:
            try:
                parsed = [(f, spec, conv) for _, f, spec, conv in string.Formatter().parse(text) if f is not None]
            except ValueError:
                raise FieldError(loc, "unbalanced '{' or '}' in the text "
                                 "(write {{ or }} for a literal brace)") from None
            for field, spec, conversion in parsed:
                root = field.split(".")[0].split("[")[0]
                if not root:
                    raise FieldError(loc, "an empty placeholder {} (name the factor, e.g. {pull_angle_deg})")
                if not known:
                    raise FieldError(loc, f"placeholder {{{root}}}: setup text is shown before the first trial "
                                     "and takes no placeholders (name the value itself)")
                if root not in known:
                    close = difflib.get_close_matches(root, sorted(known), n=1)
                    hint = f"did you mean {{{close[0]}}}?" if close else f"known: {', '.join(sorted(known))}"
                    raise FieldError(loc, f"placeholder {{{root}}} names no factor or fixed value here ({hint})")
                if field != root or conversion:
                    raise FieldError(loc, f"placeholder {{{field}{'!' + conversion if conversion else ''}}}: "
                                     f"name the value alone, {{{root}}} (no attributes, indexes or conversions)")
                if not FORMAT_SPEC.match(spec or ""):
                    raise FieldError(loc, f"placeholder {{{root}:{spec}}}: a format may give a width and a "
                                     "precision only, e.g. {" + root + ":.1f} or {" + root + ":3d}")
                for _, level in self.levels_of(root):
                    try:
                        format(level, spec or "")
                    except (ValueError, TypeError):
                        raise FieldError(loc, f"placeholder {{{root}:{spec}}} cannot show the level {level!r} "
                                         f"of {root} (use {{{root}}}, or a format for its type)") from None
