"""Finger sets as people write them ("1-10", "2,3,4", "1,2,5-7") and their one canonical spelling.

Canonical form (`format_fingers`): a set that is one consecutive run of five or more fingers is written
``first-last`` ("1-5", "6-10", "1-10"); every other set is a comma list in ascending order ("2,3,4",
"2,3,4,5", "1,6,7,8,9,10"). That spells all eleven combinations of paper 000's Table II the way the
paper lists them, and keeps the tidy `fingers` column free of mixed forms. Parsing accepts any mix of
numbers and ranges, with spaces, in any order, repeats allowed.
"""

from __future__ import annotations

import re

from suregrip.errors import InputError

#: a single set never spans more than this; guards against "1-99999999" before it is expanded
MAX_FINGERS = 1000
#: a single consecutive run at least this long is written first-last
MIN_RUN_FOR_RANGE = 5

_ITEM = re.compile(r"^([0-9]{1,9})(?:\s*-\s*([0-9]{1,9}))?$")  # 9 digits: no int() of a huge string
_EXAMPLE = "write e.g. 1-10, 2,3,4 or 1,2,5-7"


class FingersError(InputError):
    """A finger set that cannot be read; `what` and `hint` let a file loader prefix its own location."""

    def __init__(self, text: object, what: str, hint: str) -> None:
        super().__init__(f"fingers {text!r}: {what} ({hint})")
        self.what = what
        self.hint = hint


def _ranges(text: str | int, finger_count: int | None) -> list[tuple[int, int]]:
    """Split into (first, last) runs and check them, without expanding (a huge range stays cheap)."""
    upper = MAX_FINGERS if finger_count is None else finger_count
    where = f"1..{upper}"
    range_hint = (f"the gripper has {finger_count} fingers, numbered 1..{finger_count}" if finger_count is not None
                  else "fingers are numbered from 1")
    if isinstance(text, bool) or not isinstance(text, str | int):
        raise FingersError(text, f"expected finger numbers as text or one whole number, got {type(text).__name__}",
                           _EXAMPLE)
    if isinstance(text, int):
        if text < 1 and finger_count is None:
            raise FingersError(text, f"finger numbers start at 1, got {text}", range_hint)
        if not 1 <= text <= upper:
            raise FingersError(text, f"finger {text} is outside {where}", range_hint)
        return [(text, text)]
    if not text.strip():
        raise FingersError(text, "no fingers given", _EXAMPLE)
    runs: list[tuple[int, int]] = []
    for part in text.split(","):
        item = part.strip()
        if not item:
            raise FingersError(text, "empty item between commas", "remove the extra comma")
        m = _ITEM.match(item)
        if not m:
            raise FingersError(text, f"{item!r} is not a finger number or a range a-b", _EXAMPLE)
        first = int(m.group(1))
        last = int(m.group(2)) if m.group(2) is not None else first
        if first > last:
            raise FingersError(text, f"range {first}-{last} is reversed", f"write {last}-{first}")
        if first < 1 and finger_count is None:
            raise FingersError(text, f"finger numbers start at 1, got {first}", range_hint)
        if first < 1 or (first == last and first > upper):
            raise FingersError(text, f"finger {first} is outside {where}", range_hint)
        if last > upper:
            raise FingersError(text, f"range {first}-{last} goes past finger {upper}", range_hint)
        runs.append((first, last))
    return runs


def check_fingers_syntax(text: str | int) -> None:
    """Raise FingersError for a set that no gripper could have (used before the rig is known)."""
    _ranges(text, None)


def parse_fingers(text: str | int, finger_count: int) -> tuple[int, ...]:
    """Finger numbers of a set, sorted and unique; FingersError (an InputError) names what is wrong."""
    if isinstance(finger_count, bool) or not isinstance(finger_count, int) or finger_count < 1:
        raise ValueError(f"finger_count must be a positive integer, got {finger_count!r}")
    fingers: set[int] = set()
    for first, last in _ranges(text, finger_count):
        fingers.update(range(first, last + 1))
    return tuple(sorted(fingers))


def format_fingers(fingers: tuple[int, ...] | list[int]) -> str:
    """Canonical spelling: "a-b" for one consecutive run of five or more, otherwise "a,b,c" ascending."""
    values = sorted(set(int(f) for f in fingers))
    if not values:
        raise ValueError("an empty finger set has no spelling")
    if len(values) >= MIN_RUN_FOR_RANGE and values[-1] - values[0] == len(values) - 1:
        return f"{values[0]}-{values[-1]}"
    return ",".join(str(f) for f in values)
