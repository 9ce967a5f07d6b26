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

from pydantic import Field, field_validator, model_validator

from suregrip.protocol.fingers import FingersError, check_fingers_syntax
from suregrip.protocol.robot_procedures import GripStateProcedure, MapProcedure
from suregrip.protocol.strict import FieldError, Strict

ScalarLevel = int | float | str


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


def same_level(a: object, b: object) -> bool:
    """Whether two values are one level of a factor (50 and 50.0 are; "50" is not)."""
    return _level_key(a) == _level_key(b)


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
