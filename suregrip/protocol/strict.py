"""The base of every protocol and rig model: unknown fields and .inf/.nan are errors; and the error a
validator raises for one field below the model, so that a loader can point at that field's line."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class FieldError(ValueError):
    """A validator's complaint about one field below the model, so a loader can point at that field's line."""

    def __init__(self, loc: tuple[str | int, ...], message: str, *, at_key: bool = False) -> None:
        super().__init__(message)
        self.loc = tuple(loc)
        self.at_key = at_key


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)   # .inf and .nan are typos, never settings
