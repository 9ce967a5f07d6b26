"""Read protocol, rig and gripper files; every mistake becomes one line `FILE:LINE:COL: FIELD.PATH: what (hint)`.

YAML is composed with PyYAML's SafeLoader (what `yaml.safe_load` uses) so each value keeps its line
and column; pydantic's error locations are walked down that node tree alongside the schema, which
also tells discriminated-union tags (`('procedure', 'pull', 'timeout_s')`) from real keys. Duplicate
keys, which PyYAML would silently collapse to the last one, are rejected. Lines and columns are
1-based. A file that does not exist has no line to point at: those errors use 1:1.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel

import suregrip
from suregrip.gripper.model import GripperModel
from suregrip.protocol.field_errors import Shape, Where, mapping_root, validate_model, walk
from suregrip.protocol.fingers import FingersError, parse_fingers
from suregrip.protocol.rig import PlaybackCamera, Rig
from suregrip.protocol.schema import Protocol
from suregrip.protocol.yaml_nodes import describe_node, error_at, located_error, parse_yaml, read_text_file

REPO_ROOT = Path(suregrip.__file__).resolve().parent.parent
DEFAULT_RIG = Path("rigs") / "sim.yaml"
JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"

#: roles a procedure drives; a rig without one of them cannot run it
ROLES_NEEDED: dict[str, tuple[str, ...]] = {
    "pull": ("gauge", "servo"),
    "detect": ("camera",),
    "slope": ("camera",),
    "evaluate": ("camera", "gauge", "servo"),
    "grip_state": ("camera", "servo", "limb"),
    "map": ("camera",),
}

@dataclass(frozen=True)
class LoadedProtocol:
    """A validated protocol with the exact text it came from (the manifest stores text and sha256)."""

    path: Path
    text: str
    sha256: str
    model: Protocol


@dataclass(frozen=True)
class LoadedRig:
    """A validated rig with its gripper loaded and every file it names found (absolute paths)."""

    path: Path
    text: str
    model: Rig
    gripper: GripperModel
    gripper_path: Path | None
    playback_files: tuple[Path, ...] = ()
    sha256: str = ""


# ---------------------------------------------------------------------------------------------- public API


def _read_model(p: Path, label: str, what: str, needs: str, model: type[BaseModel]):
    """Read, parse and validate one file: its text, sha256, YAML node tree and model."""
    text, sha = read_text_file(p, label, what)
    root, data = parse_yaml(label, text)
    root = mapping_root(label, root, data, what, needs)
    return text, sha, root, validate_model(label, root, data, model)


def load_protocol(path: str | Path) -> LoadedProtocol:
    """Read and validate a protocol file; InputError with FILE:LINE:COL for the first mistake."""
    p = Path(path)
    text, sha, _, model = _read_model(p, str(path), "protocol", "name:, title:, procedure:", Protocol)
    return LoadedProtocol(path=p, text=text, sha256=sha, model=model)


def load_gripper(path: str | Path | None) -> GripperModel:
    """A gripper file (`labrun detect --gripper`); None gives the PSG-10 of the paper."""
    if path is None:
        return GripperModel()
    return _load_gripper_file(str(path), Path(path))


def _load_gripper_file(label: str, path: Path) -> GripperModel:
    """A gripper definition, with file, line and column in every error."""
    text, _ = read_text_file(path, label, "gripper")
    root, data = parse_yaml(label, text)
    root = mapping_root(label, root, data, "gripper", "name:, finger_count:")
    assert isinstance(data, dict)
    if "gripper" in data:
        for k, _ in root.value:
            if isinstance(k, yaml.ScalarNode) and k.value != "gripper":
                raise error_at(label, k, k.value, "unknown field beside 'gripper'",
                          "a gripper file is either 'gripper:' with the fields below it, or the fields alone")
        inner = next(v for k, v in root.value if isinstance(k, yaml.ScalarNode) and k.value == "gripper")
        if not isinstance(inner, yaml.MappingNode) or not isinstance(data["gripper"], dict):
            raise error_at(label, inner, "gripper", f"expected a mapping, got {describe_node(inner)}",
                      "fields: " + ", ".join(GripperModel.model_fields))
        return validate_model(label, inner, data["gripper"], GripperModel, "gripper")
    return validate_model(label, root, data, GripperModel)


def load_rig(path: str | Path) -> LoadedRig:
    """Read and validate a rig file, load its gripper and check every file it names exists."""
    p = Path(path)
    label = str(path)
    text, sha, root, model = _read_model(p, label, "rig", "name:, gripper:, camera:", Rig)
    shape = Shape("model", model=Rig)
    gripper, gripper_path = GripperModel(), None
    if model.gripper is not None:
        where = walk(root, shape, ("gripper",))
        g = p.parent / model.gripper
        if not g.is_file():
            what = "is a folder, not a gripper file" if g.is_dir() else f"gripper file {model.gripper!r} not found"
            raise error_at(label, where.node, "gripper", what, f"paths are relative to the rig file's folder "
                      f"{str(p.parent.absolute())!r}")
        gripper, gripper_path = _load_gripper_file(str(g), g), g.resolve()
    files: list[Path] = []
    if isinstance(model.camera, PlaybackCamera):
        for i, name in enumerate(model.camera.files):
            f = p.parent / name
            if not f.is_file():
                where = walk(root, shape, ("camera", "playback", "files", i))
                raise error_at(label, where.node, where.path, f"playback file {name!r} not found",
                          f"paths are relative to the rig file's folder {str(p.parent.absolute())!r}")
            files.append(f.resolve())
    return LoadedRig(path=p, text=text, model=model, gripper=gripper, gripper_path=gripper_path,
                     playback_files=tuple(files), sha256=sha)


def _protocol_node(protocol: LoadedProtocol, loc: tuple[Any, ...]) -> Where:
    """Where a field of an already validated protocol sits in its file (the text is parsed again)."""
    root, _ = parse_yaml(str(protocol.path), protocol.text)
    assert root is not None
    return walk(root, Shape("model", model=Protocol), loc)


def resolve_rig_path(cli_rig: str | None, protocol: LoadedProtocol) -> Path:
    """The rig to use: --rig, else $LABRUN_RIG, else the protocol's rig: (beside it), else rigs/sim.yaml."""
    for value, source in ((cli_rig, "--rig"), (os.environ.get("LABRUN_RIG") or None, "LABRUN_RIG")):
        if value:
            p = Path(value).expanduser()
            if not p.is_file():
                what = "is a folder, not a rig file" if p.is_dir() else "rig file not found"
                raise located_error(value, 1, 1, "(file)", what,
                             f"named by {source}; relative paths start in {str(Path.cwd())!r}")
            return p
    if protocol.model.rig:
        p = Path(os.path.normpath(protocol.path.parent / protocol.model.rig))
        if not p.is_file():
            where = _protocol_node(protocol, ("rig",))
            what = f"{str(p)!r} is a folder, not a rig file" if p.is_dir() else f"rig file {str(p)!r} not found"
            raise error_at(str(protocol.path), where.node, "rig", what,
                      "rig: is relative to the protocol file's folder")
        return p
    for candidate in (Path.cwd() / DEFAULT_RIG, REPO_ROOT / DEFAULT_RIG):
        if candidate.is_file():
            return candidate
    raise located_error(str(DEFAULT_RIG), 1, 1, "(file)", "default rig file not found",
                 f"looked in {str(Path.cwd())!r} and {str(REPO_ROOT)!r}; give --rig")


def check_protocol_against_rig(protocol: LoadedProtocol, rig: LoadedRig) -> None:
    """What neither file can tell alone: fingers the gripper has, devices the procedure drives."""
    kind = protocol.model.procedure.kind
    for role in ROLES_NEEDED[kind]:
        if getattr(rig.model, role, None) is None:
            root, _ = parse_yaml(str(rig.path), rig.text)
            raise error_at(str(rig.path), root, role, f"a {kind} protocol needs a {role}",
                      f"add a '{role}:' block; driver: sim simulates it")
    n = rig.gripper.finger_count
    for loc, value in protocol.model.levels_of("fingers"):
        try:
            parse_fingers(value, n)
        except FingersError as exc:
            where = _protocol_node(protocol, loc)
            raise error_at(str(protocol.path), where.node, where.path, exc.what,
                      f"rig {str(rig.path)!r} has the {n}-finger gripper {rig.gripper.name}") from None
    camera = getattr(rig.model, "camera", None)
    if kind == "detect" and camera is not None and camera.driver != "sim" and rig.model.camera_pose is None:
        root, _ = parse_yaml(str(rig.path), rig.text)
        raise error_at(str(rig.path), root, "camera_pose", f"required for the detect protocol {protocol.model.name!r}",
                  "handhold positions are compared in world mm; give the camera-to-world position_mm and rotation")
    if getattr(protocol.model.procedure, "odometry", None) == "camera" and camera is not None:
        colour = {"sim": getattr(camera, "hand_eye", False), "realsense": getattr(camera, "color", False)}
        if not colour.get(camera.driver, False):
            where = walk(parse_yaml(str(rig.path), rig.text)[0], Shape("model", model=Rig), ("camera",))
            fix = {"sim": "hand_eye: true", "realsense": "color: true"}.get(camera.driver)
            raise error_at(str(rig.path), where.node, "camera",
                      f"the protocol {protocol.model.name!r} uses camera odometry, which needs colour frames "
                      f"aligned to depth", f"set {fix}" if fix else "use a realsense or a sim hand_eye camera")


def _with_header(schema: dict[str, Any], title: str) -> dict[str, Any]:
    rest = {k: v for k, v in schema.items() if k != "title"}
    return {"$schema": JSON_SCHEMA_DIALECT, "title": title, **rest}


def protocol_schema() -> dict[str, Any]:
    """JSON Schema of protocol files, for `labrun schema` and editors that complete YAML fields."""
    return _with_header(Protocol.model_json_schema(), "SureGrip Lab protocol file")


def rig_schema() -> dict[str, Any]:
    """JSON Schema of rig files, for `labrun schema` and editors that complete YAML fields."""
    return _with_header(Rig.model_json_schema(), "SureGrip Lab rig file")
