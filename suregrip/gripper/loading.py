"""Read a gripper definition file (YAML) into a GripperModel, with one-line errors."""

from __future__ import annotations

from pathlib import Path

import yaml
from pydantic import ValidationError

from suregrip.errors import InputError
from suregrip.gripper.model import GripperModel


def load_gripper(path: str | Path | None) -> GripperModel:
    """None gives the PSG-10 of the paper; otherwise the file's values over those defaults."""
    if path is None:
        return GripperModel()
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: gripper file not found; give a YAML file such as rigs/psg10.yaml")
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
        raise InputError(f"{p}{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(data, dict):
        raise InputError(f"{p}: a gripper file is a mapping of fields (name, finger_count, ...)")
    data = data.get("gripper", data)
    try:
        return GripperModel.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(x) for x in err["loc"]) or "(top level)"
        raise InputError(f"{p}: field '{field}': {err['msg']}") from None
