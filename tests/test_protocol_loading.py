"""Protocol and rig files: the shipped ones load, and every mistake is one line that says where and what."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from suregrip.errors import InputError
from suregrip.protocol.design import expand
from suregrip.protocol.fingers import FingersError, format_fingers, parse_fingers
from suregrip.protocol.loading import (
    REPO_ROOT,
    check_protocol_against_rig,
    load_protocol,
    load_rig,
    protocol_schema,
    resolve_rig_path,
    rig_schema,
)

PROTOCOLS = REPO_ROOT / "protocols"
SIM_RIG = REPO_ROOT / "rigs" / "sim.yaml"
PAPER_000 = "Panorel, Goh, Nagaoka: SureGrip: Perceptual Grasping of Natural Handholds for Free-Climbing Robots"
PAPER_001 = ("Uno et al.: Terrain Sensing and Gripping State Determination by a Hand-Eye Camera of a Climbing Robot "
             "for Lunar Skylight Exploration")
TABLE_II = ["2,3,4", "1,2,5,6", "2,3,4,5", "6-10", "1,2,4,5,6", "1-5", "1,6,7,8,9,10", "1,2,4,5,6,10",
            "1,5,6,7,8,9,10", "1,2,5,6,7,8,9,10", "1-10"]
TABLE_II_SETS = [(2, 3, 4), (1, 2, 5, 6), (2, 3, 4, 5), (6, 7, 8, 9, 10), (1, 2, 4, 5, 6), (1, 2, 3, 4, 5),
                 (1, 6, 7, 8, 9, 10), (1, 2, 4, 5, 6, 10), (1, 5, 6, 7, 8, 9, 10), (1, 2, 5, 6, 7, 8, 9, 10),
                 tuple(range(1, 11))]


# ---------------------------------------------------------------------------------------------- shipped files


def test_every_protocol_loads_and_fits_the_sim_rig():
    rig = load_rig(SIM_RIG)
    files = sorted(PROTOCOLS.glob("*.yaml"))
    assert {f.stem for f in files} == {"pull_cone", "finger_combinations", "detect_localize", "slope_cone60",
                                       "evaluate_samples", "grip_state", "map_wall"}
    for f in files:
        p = load_protocol(f)
        assert p.model.name == f.stem
        assert p.model.title and p.model.instructions.setup and p.model.instructions.trial
        assert p.model.citation == (PAPER_001 if f.stem in ("grip_state", "map_wall") else PAPER_000)
        assert len(p.sha256) == 64 and p.text == f.read_text()
        check_protocol_against_rig(p, rig)


def test_sim_rig_is_all_simulated_with_the_psg10():
    rig = load_rig(SIM_RIG)
    assert rig.model.simulated
    assert all(getattr(rig.model, role).driver == "sim" for role in ("camera", "gauge", "servo", "limb"))
    assert rig.gripper_path == (REPO_ROOT / "rigs" / "psg10.yaml").resolve()
    assert rig.gripper.finger_count == 10 and rig.gripper.name == "PSG-10"
    assert rig.playback_files == ()


def test_pull_cone_levels():
    m = load_protocol(PROTOCOLS / "pull_cone.yaml").model
    assert m.procedure.kind == "pull"
    assert m.factors == {"surface_incline_deg": [50, 60, 70], "pull_angle_deg": [0, 30, 60, 90]}
    assert m.fixed == {"surface": "cone", "fingers": "1-10"}
    assert m.repetitions == 4
    assert (m.order.kind, m.order.by, m.order.seed) == ("blocked", "surface_incline_deg", 1)
    assert m.on_error == "pause"
    assert set(m.instructions.on_change) == {"surface_incline_deg"}


def test_finger_combinations_are_table_ii_in_canonical_form():
    m = load_protocol(PROTOCOLS / "finger_combinations.yaml").model
    assert sorted(m.factors["fingers"]) == sorted(TABLE_II) and len(m.factors["fingers"]) == len(TABLE_II)
    assert sorted(parse_fingers(s, 10) for s in m.factors["fingers"]) == sorted(TABLE_II_SETS)
    assert [format_fingers(s) for s in TABLE_II_SETS] == TABLE_II
    assert m.fixed == {"surface": "cone", "surface_incline_deg": 60, "pull_angle_deg": 0}
    assert m.repetitions == 4 and (m.order.kind, m.order.by, m.order.seed) == ("blocked", "fingers", 2)
    assert set(m.instructions.on_change) == {"fingers"}


def test_finger_combinations_refit_fingers_once_per_set():
    """The operator fits each finger set once: 44 trials, 11 fittings, each set's 4 pulls in a row."""
    m = load_protocol(PROTOCOLS / "finger_combinations.yaml").model
    trials = expand(m)
    sets = [t.factors["fingers"] for t in trials]
    fittings = 1 + sum(a != b for a, b in zip(sets, sets[1:], strict=False))
    assert len(trials) == 44 and fittings == 11
    assert sorted(sets) == sorted(TABLE_II * 4)
    assert sorted(t.rep for t in trials[:4]) == [1, 2, 3, 4]
    # the table's order (n_f rising) is not the run order, so wear does not climb with n_f
    n_f = [len(parse_fingers(s, 10)) for s in dict.fromkeys(sets)]
    assert n_f != sorted(n_f)


def test_detect_slope_evaluate_grip_state_levels():
    d = load_protocol(PROTOCOLS / "detect_localize.yaml").model
    assert d.procedure.kind == "detect" and d.procedure.frames == 5 and d.repetitions == 3
    assert [(h.id, h.position_mm) for h in d.procedure.handholds] == [
        (1, (220, 480, 61)), (2, (400, 480, 61)), (3, (220, 325, 61)), (4, (400, 325, 61))]

    s = load_protocol(PROTOCOLS / "slope_cone60.yaml").model
    assert s.procedure.kind == "slope" and s.procedure.frames == 5 and s.repetitions == 4
    cone = s.procedure.cone
    assert (cone.base_diameter_mm, cone.height_mm, cone.incline_deg) == (135, 61, 60)

    e = load_protocol(PROTOCOLS / "evaluate_samples.yaml").model
    assert e.procedure.kind == "evaluate" and e.repetitions == 3
    assert [(x.name, x.description) for x in e.procedure.samples] == [
        ("cone50", "50° truncated cone"), ("pu_hold", "polyurethane climbing hold"), ("limestone", "limestone rock")]
    assert e.factors == {"sample": ["cone50", "pu_hold", "limestone"]}
    assert e.fixed["pull_angle_deg"] == 0

    g = load_protocol(PROTOCOLS / "grip_state.yaml").model
    assert g.procedure.kind == "grip_state" and g.repetitions == 5
    assert g.factors == {"case": ["grasp_success", "grasp_fail", "release_success", "release_fail"]}
    assert (g.procedure.move_mm, g.procedure.duration_s, g.procedure.rate_hz) == ((0, 20, 0), 5, 30)
    assert set(g.instructions.on_change) == {"case"}


def test_json_schemas_name_their_dialect_and_fields():
    for schema, title, fields in ((protocol_schema(), "SureGrip Lab protocol file", {"name", "procedure", "factors"}),
                                  (rig_schema(), "SureGrip Lab rig file", {"name", "camera", "gauge"})):
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        assert schema["title"] == title
        assert fields <= set(schema["properties"])
        assert "$defs" in schema


# ---------------------------------------------------------------------------------------------- fingers


@pytest.mark.parametrize("text, expected", [
    ("1-10", tuple(range(1, 11))),
    ("2,3,4", (2, 3, 4)),
    ("1,2,5-7", (1, 2, 5, 6, 7)),
    (" 7 , 1 - 2, 2 ", (1, 2, 7)),
    ("3-3", (3,)),
    (4, (4,)),
    ("10", (10,)),
])
def test_parse_fingers(text, expected):
    assert parse_fingers(text, 10) == expected


@pytest.mark.parametrize("text, fragment", [
    ("", "no fingers given"),
    ("   ", "no fingers given"),
    ("0", "finger 0 is outside 1..10"),
    ("11", "finger 11 is outside 1..10"),
    ("8-12", "range 8-12 goes past finger 10"),
    ("5-3", "range 5-3 is reversed"),
    ("1,,2", "empty item between commas"),
    ("1,", "empty item between commas"),
    ("all", "'all' is not a finger number"),
    ("1-3-5", "'1-3-5' is not a finger number"),
    ("-2", "'-2' is not a finger number"),
    ("1" * 5000, "is not a finger number"),
    (0, "finger 0 is outside"),
    (True, "got bool"),
    (2.0, "got float"),
])
def test_parse_fingers_errors(text, fragment):
    with pytest.raises(FingersError) as info:
        parse_fingers(text, 10)
    assert isinstance(info.value, InputError)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_format_fingers():
    assert format_fingers((1, 2, 3, 4, 5, 6, 7, 8, 9, 10)) == "1-10"
    assert format_fingers([4, 2, 3, 3]) == "2,3,4"
    assert format_fingers((2, 3, 4, 5)) == "2,3,4,5"
    assert format_fingers((3, 4, 5, 6, 7)) == "3-7"
    assert format_fingers((1, 3, 4, 5, 6, 7)) == "1,3,4,5,6,7"
    assert format_fingers((5,)) == "5"
    with pytest.raises(ValueError):
        format_fingers(())


# ---------------------------------------------------------------------------------------------- mistakes

MINI = """\
name: mini
title: A small pull protocol
procedure:
  kind: pull
  timeout_s: 30
factors:
  pull_angle_deg: [0, 30]
fixed:
  surface: cone
  surface_incline_deg: 60
  fingers: "1-10"
repetitions: 2
order:
  kind: blocked
  by: pull_angle_deg
instructions:
  trial: Pull at {pull_angle_deg} degrees.
"""

MINI_DETECT = """\
name: mini_detect
title: Two holds
procedure:
  kind: detect
  handholds:
    - {id: 1, position_mm: [220, 480, 61]}
    - {id: 2, position_mm: [400, 480]}
"""

MINI_RIG = """\
name: bench
gripper: grip.yaml
camera:
  driver: sim
"""

MINI_GRIPPER = """\
gripper:
  name: six
  finger_count: 6
  upper_fingers: [1, 2, 3]
"""


def _sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


@dataclass(frozen=True)
class Mistake:
    id: str
    target: str  # protocol | rig | gripper | cross | resolve
    text: str
    where: str  # LINE:COL
    field: str
    fragment: str
    rig_text: str = MINI_RIG


MISTAKES = [
    Mistake("not_yaml", "protocol", _sub(MINI, "  timeout_s: 30", "  timeout_s: [30"), "6:8", "(yaml)",
            "not valid YAML: expected ',' or ']', but got ':'"),
    Mistake("tab", "protocol", _sub(MINI, "  timeout_s: 30", "\ttimeout_s: 30"), "5:1", "(yaml)",
            "a tab character"),
    Mistake("empty_file", "protocol", "# only a comment\n", "1:1", "(file)", "the file is empty"),
    Mistake("top_level_list", "protocol", "- name: mini\n- title: x\n", "1:1", "(top level)",
            "expected a mapping of fields, got a list of 2"),
    Mistake("unknown_field", "protocol", _sub(MINI, "  timeout_s: 30", "  timout_s: 30"), "5:3",
            "procedure.timout_s", "unknown field for a pull procedure (did you mean 'timeout_s'?)"),
    Mistake("unknown_top_field", "protocol", MINI + "repetiton: 3\n", "18:1", "repetiton",
            "did you mean 'repetitions'?"),
    Mistake("missing_field", "protocol", _sub(MINI, "title: A small pull protocol\n", ""), "1:1", "title",
            "required field is missing (add 'title:' at the top level)"),
    Mistake("missing_kind", "protocol", _sub(MINI, "  kind: pull\n", ""), "4:3", "procedure.kind",
            "required field is missing (add 'kind:' with one of: pull, detect"),
    Mistake("wrong_type", "protocol", _sub(MINI, "repetitions: 2", "repetitions: two"), "12:14", "repetitions",
            "expected a whole number, got 'two'"),
    Mistake("out_of_range", "protocol", _sub(MINI, "timeout_s: 30", "timeout_s: -5"), "5:14",
            "procedure.timeout_s", "expected a value above 0, got -5"),
    Mistake("unknown_kind", "protocol", _sub(MINI, "kind: pull", "kind: push"), "4:9", "procedure.kind",
            "unknown procedure kind 'push' (expected one of: pull, detect, slope, evaluate, grip_state"),
    Mistake("bad_enum", "protocol", MINI + "on_error: stop\n", "18:11", "on_error",
            "expected one of 'pause', 'skip', 'abort', got 'stop'"),
    Mistake("duplicate_key", "protocol", _sub(MINI, "repetitions: 2\n", "repetitions: 2\nrepetitions: 3\n"),
            "13:1", "repetitions", "duplicate key (first given at line 12"),
    Mistake("cross_field", "protocol", _sub(MINI, "by: pull_angle_deg", "by: surface"), "15:7", "order.by",
            "'surface' is not one of the factors ['pull_angle_deg']"),
    Mistake("factor_and_fixed", "protocol", _sub(MINI, "  surface: cone", "  pull_angle_deg: 0\n  surface: cone"),
            "9:3", "fixed.pull_angle_deg", "given both as a factor and as a fixed value"),
    Mistake("fingers_reversed", "protocol", _sub(MINI, '"1-10"', '"10-1"'), "11:12", "fixed.fingers",
            "range 10-1 is reversed (write 1-10)"),
    Mistake("angle_out_of_range", "protocol", _sub(MINI, "[0, 30]", "[0, 120]"), "7:23",
            "factors.pull_angle_deg[1]", "pull_angle_deg must be a number of degrees from 0 to 90, got 120"),
    Mistake("placeholder", "protocol", _sub(MINI, "{pull_angle_deg}", "{pull_angel_deg}"), "17:10",
            "instructions.trial", "placeholder {pull_angel_deg} names no factor or fixed value here "
            "(did you mean {pull_angle_deg}?)"),
    Mistake("setup_placeholder", "protocol", MINI + "  setup: Fit fingers {fingers}.\n", "18:10",
            "instructions.setup", "setup text is shown before the first trial and takes no placeholders"),
    Mistake("bad_date", "protocol", _sub(MINI, "title: A small pull protocol", "title: 2024-13-45"), "2:8",
            "(yaml)", "cannot read the value 2024-13-45"),
    Mistake("control_character", "protocol", _sub(MINI, "name: mini", "name: mi\x07ni"), "1:9", "(yaml)",
            "character #x0007 is not allowed"),
    Mistake("tuple_length", "protocol", MINI_DETECT, "7:28", "procedure.handholds[1].position_mm",
            "expected 3 values, got 2"),
    Mistake("level_not_scalar", "protocol", _sub(MINI, "[0, 30]", "[0, [30]]"), "7:23",
            "factors.pull_angle_deg[1]", "expected a number or text, got a list of 1"),
    Mistake("equal_levels", "protocol", _sub(MINI, "[0, 30]", "[0, 30, 30.0]"), "7:27",
            "factors.pull_angle_deg[2]", "repeats the level 30.0 (each level once; 50 and 50.0 are the same level"),
    Mistake("design_too_large", "protocol", MINI + "max_trials: 3\n", "6:1", "factors",
            "the design has 4 trials (2 pull_angle_deg x 2 repetitions), more than max_trials 3"),
    Mistake("placeholder_attribute", "protocol", _sub(MINI, "{pull_angle_deg}", "{pull_angle_deg.real}"), "17:10",
            "instructions.trial", "name the value alone, {pull_angle_deg} (no attributes, indexes or conversions)"),
    Mistake("placeholder_index", "protocol", _sub(MINI, "{pull_angle_deg}", "{surface[0]}"), "17:10",
            "instructions.trial", "name the value alone, {surface}"),
    Mistake("placeholder_huge_width", "protocol", _sub(MINI, "{pull_angle_deg}", "{surface:>2000000000}"),
            "17:10", "instructions.trial", "a format may give a width and a precision only"),
    Mistake("placeholder_wrong_type", "protocol", _sub(MINI, "{pull_angle_deg}", "{surface:.1f}"), "17:10",
            "instructions.trial", "cannot show the level 'cone' of surface"),
    Mistake("negative_seed", "protocol", _sub(MINI, "  by: pull_angle_deg\n", "  by: pull_angle_deg\n  seed: -5\n"),
            "16:9", "order.seed", "got -5"),
    Mistake("unknown_driver", "rig", "", "4:11", "camera.driver",
            "unknown camera driver 'kinect' (expected one of: sim, playback, realsense",
            rig_text=_sub(MINI_RIG, "driver: sim", "driver: kinect")),
    Mistake("missing_gripper_file", "rig", "", "2:10", "gripper", "gripper file 'nope.yaml' not found",
            rig_text=_sub(MINI_RIG, "grip.yaml", "nope.yaml")),
    Mistake("missing_playback_file", "rig", "", "5:18", "camera.files[1]", "playback file 'b.npy' not found",
            rig_text=_sub(MINI_RIG, "  driver: sim\n", "  driver: playback\n  files: [a.npy, b.npy]\n")),
    Mistake("rig_range", "rig", "", "5:16", "camera.distance_mm", "expected a value from 150 to 5000, got 20",
            rig_text=MINI_RIG + "  distance_mm: 20\n"),
    Mistake("gripper_field", "gripper", _sub(MINI_GRIPPER, "finger_count", "finger_cont"), "3:3",
            "gripper.finger_cont", "unknown field (did you mean 'finger_count'?)"),
    Mistake("gripper_odd", "gripper", _sub(MINI_GRIPPER, "finger_count: 6", "finger_count: 7"), "2:3", "gripper",
            "finger_count must be even"),
    Mistake("fingers_beyond_gripper", "cross", _sub(MINI, '"1-10"', '"1-8"'), "11:12", "fixed.fingers",
            "range 1-8 goes past finger 6"),
    Mistake("protocol_rig_missing", "resolve", MINI + "rig: ../benches/nope.yaml\n", "18:6", "rig",
            "rig file"),
    Mistake("yes_for_a_count", "protocol", _sub(MINI, "repetitions: 2", "repetitions: yes"), "12:14", "repetitions",
            "expected a whole number, got true"),
    Mistake("on_for_a_number", "protocol", _sub(MINI, "  timeout_s: 30", "  timeout_s: on"), "5:14",
            "procedure.timeout_s", "expected a number, got true"),
    Mistake("missing_protocol_file", "missing", "", "1:1", "(file)", "protocol file not found"),
]


def _message(case: Mistake, folder: Path) -> tuple[str, str]:
    """Run one mistake; return (the file the message must name, the message)."""
    folder.mkdir(parents=True, exist_ok=True)
    protocol = folder / "p.yaml"
    protocol.write_text(case.text)
    rig = folder / "rig.yaml"
    rig.write_text(case.rig_text)
    (folder / "grip.yaml").write_text(case.text if case.target == "gripper" else MINI_GRIPPER)
    (folder / "a.npy").write_bytes(b"")
    try:
        if case.target == "protocol":
            load_protocol(protocol)
        elif case.target in ("rig", "gripper"):
            load_rig(rig)
        elif case.target == "cross":
            check_protocol_against_rig(load_protocol(protocol), load_rig(rig))
        elif case.target == "resolve":
            resolve_rig_path(None, load_protocol(protocol))
        else:
            load_protocol(folder / "absent.yaml")
    except InputError as exc:
        named = {"rig": rig, "gripper": folder / "grip.yaml", "missing": folder / "absent.yaml"}.get(case.target,
                                                                                                     protocol)
        return str(named), str(exc)
    raise AssertionError(f"{case.id}: no error")


@pytest.mark.parametrize("case", MISTAKES, ids=[c.id for c in MISTAKES])
def test_mistake_gives_one_line_with_location(case: Mistake, tmp_path: Path, monkeypatch):
    monkeypatch.delenv("LABRUN_RIG", raising=False)
    named, msg = _message(case, tmp_path)
    assert len(msg.splitlines()) == 1, msg
    assert msg.startswith(f"{named}:{case.where}: {case.field}: "), msg
    assert case.fragment in msg, msg


def test_mistakes_are_distinct(tmp_path: Path, monkeypatch):
    monkeypatch.delenv("LABRUN_RIG", raising=False)
    texts = set()
    for case in MISTAKES:
        named, msg = _message(case, tmp_path / case.id)
        texts.add(msg.removeprefix(named).split(": ", 1)[1])  # drop FILE:LINE:COL
    assert len(texts) == len(MISTAKES) >= 15


def test_no_generic_validation_wording(tmp_path: Path, monkeypatch):
    monkeypatch.delenv("LABRUN_RIG", raising=False)
    for case in MISTAKES:
        _, msg = _message(case, tmp_path / case.id)
        assert "validation error" not in msg.lower() and "Traceback" not in msg


# ---------------------------------------------------------------------------------------------- rig resolution


def test_rig_resolution_order(tmp_path: Path, monkeypatch):
    (tmp_path / "rigs").mkdir()
    shutil.copy(SIM_RIG, tmp_path / "rigs" / "sim.yaml")
    for name in ("cli.yaml", "env.yaml", "named.yaml"):
        (tmp_path / name).write_text("name: x\n")
    (tmp_path / "protocols").mkdir()
    (tmp_path / "protocols" / "p.yaml").write_text(MINI + "rig: ../named.yaml\n")
    (tmp_path / "protocols" / "q.yaml").write_text(MINI)
    named = load_protocol(tmp_path / "protocols" / "p.yaml")
    plain = load_protocol(tmp_path / "protocols" / "q.yaml")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("LABRUN_RIG", "env.yaml")
    assert resolve_rig_path("cli.yaml", named) == Path("cli.yaml")
    assert resolve_rig_path(None, named) == Path("env.yaml")
    monkeypatch.delenv("LABRUN_RIG")
    assert resolve_rig_path(None, named) == tmp_path / "named.yaml"
    assert resolve_rig_path(None, plain) == tmp_path / "rigs" / "sim.yaml"
    (tmp_path / "rigs" / "sim.yaml").unlink()
    assert resolve_rig_path(None, plain) == SIM_RIG  # falls back to the repository's


def test_rig_given_but_missing(tmp_path: Path, monkeypatch):
    protocol = load_protocol(PROTOCOLS / "pull_cone.yaml")
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("LABRUN_RIG", raising=False)
    with pytest.raises(InputError, match=r"^bench\.yaml:1:1: \(file\): rig file not found \(named by --rig"):
        resolve_rig_path("bench.yaml", protocol)
    monkeypatch.setenv("LABRUN_RIG", "other.yaml")
    with pytest.raises(InputError, match=r"^other\.yaml:1:1: \(file\): rig file not found \(named by LABRUN_RIG"):
        resolve_rig_path(None, protocol)
    (tmp_path / "rigs").mkdir()
    with pytest.raises(InputError, match=r"^rigs:1:1: \(file\): is a folder, not a rig file \(named by --rig"):
        resolve_rig_path("rigs", protocol)


def test_playback_files_resolve_beside_the_rig(tmp_path: Path):
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "f1.npy").write_bytes(b"")
    (tmp_path / "rig.yaml").write_text("name: play\ncamera: {driver: playback, files: [rec/f1.npy]}\n")
    rig = load_rig(tmp_path / "rig.yaml")
    assert rig.playback_files == ((tmp_path / "rec" / "f1.npy").resolve(),)
    assert rig.gripper_path is None and rig.gripper.finger_count == 10


def test_detect_on_a_real_camera_needs_its_pose(tmp_path: Path):
    (tmp_path / "f1.npy").write_bytes(b"")
    (tmp_path / "rig.yaml").write_text("name: play\ncamera: {driver: playback, files: [f1.npy]}\n")
    protocol = load_protocol(PROTOCOLS / "detect_localize.yaml")
    with pytest.raises(InputError, match=r"rig\.yaml:1:1: camera_pose: required for the detect protocol"):
        check_protocol_against_rig(protocol, load_rig(tmp_path / "rig.yaml"))
    (tmp_path / "rig.yaml").write_text("name: play\ncamera: {driver: playback, files: [f1.npy]}\n"
                                       "camera_pose: {position_mm: [310, 400, 450], "
                                       "rotation: [[1, 0, 0], [0, -1, 0], [0, 0, -1]]}\n")
    check_protocol_against_rig(protocol, load_rig(tmp_path / "rig.yaml"))


# ---------------------------------------------------------------------------------------------- fuzzing

PULL_CONE_LINES = (PROTOCOLS / "pull_cone.yaml").read_text().splitlines(keepends=True)
_chars = st.characters(blacklist_categories=("Cs",))
_junk = st.one_of(
    st.text(_chars, max_size=12),
    st.integers(-10**9, 10**9).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(str),
    st.sampled_from(["", "~", "[", "]", "{", "}", ":", ": ", "- ", "&a", "*a", "!!str", "!!python/object:os.system",
                     "yes", "2001-13-45", "'", '"', "\t", "#", "|", ">-", "<<: *a", "1-10", "10-1", "pull",
                     "{x}", "---", "%YAML 1.1", "\x00", "\x85", "\u2028"]),
)
_mutation = st.tuples(st.sampled_from(["delete", "duplicate", "swap", "replace", "insert", "indent"]),
                      st.integers(0, 10**6), st.integers(0, 10**6), _junk)


def _mutate(lines: list[str], mutations: list[tuple[str, int, int, str]]) -> str:
    """Apply line-level edits that a hurried operator (or a bad merge) might make."""
    lines = list(lines)
    for op, a, b, junk in mutations:
        if not lines:
            lines = [""]
        i, j = a % len(lines), b % len(lines)
        line = lines[i]
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, line)
        elif op == "swap":
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "replace":  # a scalar value, or the whole line when it has no key
            lines[i] = (line[: line.index(":") + 1] + " " + junk if ":" in line else junk) + "\n"
        elif op == "insert":
            k = b % (len(line) + 1)
            lines[i] = line[:k] + junk + line[k:]
        else:  # indentation: add or remove up to four spaces
            n = b % 5
            indent = len(line) - len(line.lstrip(" "))
            lines[i] = " " * n + line.lstrip(" ") if a % 2 else line[min(n, indent):]
    return "".join(lines)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(mutations=st.lists(_mutation, min_size=1, max_size=4))
def test_mutated_protocol_never_gives_a_traceback(fuzz_dir: Path, mutations):
    target = fuzz_dir / "pull_cone.yaml"
    target.write_text(_mutate(PULL_CONE_LINES, mutations), encoding="utf-8")
    try:
        load_protocol(target)
    except InputError as exc:
        msg = str(exc)
        assert len(msg.splitlines()) == 1, msg
        assert msg.startswith(f"{target}:"), msg
        line_col = msg.removeprefix(f"{target}:").split(":")[:2]
        assert all(x.isdigit() and int(x) >= 1 for x in line_col), msg


# ---------------------------------------------------------------------------------------------- bounds

def test_a_ten_billion_trial_design_is_counted_not_built(tmp_path: Path):
    """validate refuses 10^10 trials with one line, inside a 100 MB data limit (the design is never listed).

    OPENBLAS_NUM_THREADS=1: OpenBLAS reserves a buffer per thread when numpy is imported, which is not ours.
    """
    import os
    import subprocess
    import sys

    factors = "".join(f"  f{i}: [{', '.join(str(v) for v in range(10))}]\n" for i in range(10))
    text = _sub(MINI, "factors:\n  pull_angle_deg: [0, 30]\n", "factors:\n" + factors)
    text = _sub(text, "  by: pull_angle_deg", "  by: f0").replace("{pull_angle_deg}", "0").replace(
        "repetitions: 2", "repetitions: 1")
    text = _sub(text, "  fingers: \"1-10\"", "  fingers: \"1-10\"\n  pull_angle_deg: 0")
    path = tmp_path / "huge.yaml"
    path.write_text(text)
    labrun = Path(sys.executable).with_name("labrun")
    done = subprocess.run(["prlimit", f"--data={100 * 2**20}", "--cpu=120", str(labrun), "validate", str(path),
                           "--rig", str(SIM_RIG)], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "the design has 10,000,000,000 trials" in lines[0] and "max_trials" in lines[0]


def test_a_negative_seed_is_one_line_and_leaves_no_folder(tmp_path: Path):
    from tests.conftest import labrun

    out = tmp_path / "out"
    r = labrun(str(PROTOCOLS / "pull_cone.yaml"), "--yes", "--seed", "-1", "--out", str(out))
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        "labrun: error: --seed must be a whole number from 0 to 9223372036854775807, got -1"]
    assert not out.exists()
