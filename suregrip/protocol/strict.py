"""The base of every protocol and rig model: unknown fields, .inf/.nan and true/false for a number are errors;
and the error a validator raises for one field below the model, so that a loader can point at that field's line."""

from __future__ import annotations

import types
import typing

from pydantic import BaseModel, ConfigDict, model_validator


class FieldError(ValueError):
    """A validator's complaint about one field below the model, so a loader can point at that field's line."""

    def __init__(self, loc: tuple[str | int, ...], message: str, *, at_key: bool = False) -> None:
        super().__init__(message)
        self.loc = tuple(loc)
        self.at_key = at_key


def _number_kind(annotation: object) -> str | None:
    """'int' or 'float' for a field that takes only a number (or None), else None."""
    options = typing.get_args(annotation) if typing.get_origin(annotation) in (typing.Union, types.UnionType) \
        else (annotation,)
    kinds = {o for o in options if o is not type(None)}
    if kinds == {int}:
        return "int"
    if kinds and kinds <= {int, float}:
        return "float"
    return None


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)   # .inf and .nan are typos, never settings

    @model_validator(mode="before")
    @classmethod
    def _no_bool_for_number(cls, data: object) -> object:
        """YAML's true/yes/on would pass as 1 (`repetitions: yes`, `timeout_s: on`): a number field refuses them."""
        if isinstance(data, dict):
            for name, value in data.items():
                field = cls.model_fields.get(name) if isinstance(name, str) else None
                kind = _number_kind(field.annotation) if field is not None and isinstance(value, bool) else None
                if kind is not None:
                    what = "a whole number" if kind == "int" else "a number"
                    raise FieldError((name,), f"expected {what}, got {str(value).lower()} (YAML reads true, yes and "
                                     "on as a yes/no value, not as 1)")
        return data
