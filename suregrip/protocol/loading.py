"""Read protocol, rig and gripper files; every mistake becomes one line `FILE:LINE:COL: FIELD.PATH: what (hint)`.

YAML is composed with PyYAML's SafeLoader (what `yaml.safe_load` uses) so each value keeps its line
and column; pydantic's error locations are walked down that node tree alongside the schema, which
also tells discriminated-union tags (`('procedure', 'pull', 'timeout_s')`) from real keys. Duplicate
keys, which PyYAML would silently collapse to the last one, are rejected. Lines and columns are
1-based. A file that does not exist has no line to point at: those errors use 1:1.
"""

from __future__ import annotations

import difflib
import hashlib
import os
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

import suregrip
from suregrip.errors import InputError
from suregrip.gripper.model import GripperModel
from suregrip.protocol.fingers import FingersError, parse_fingers
from suregrip.protocol.rig import PlaybackCamera, Rig
from suregrip.protocol.schema import FieldError, Protocol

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

_MERGE_TAG = "tag:yaml.org,2002:merge"
_NULL_TAG = "tag:yaml.org,2002:null"
_STR_TAG = "tag:yaml.org,2002:str"
# characters str.splitlines() breaks on: none may reach a message
_LINE_BREAKS = {ord(c): f"\\x{ord(c):02x}" if ord(c) < 256 else f"\\u{ord(c):04x}"
                for c in "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"}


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


# ---------------------------------------------------------------------------------------------- messages


def _one_line(text: str) -> str:
    """Keep a message on one line whatever a file's values contain."""
    return text.translate(_LINE_BREAKS)


def _error(label: str, line: int, col: int, path: str, what: str, hint: str | None = None) -> InputError:
    """The one shape of every loading error: FILE:LINE:COL: FIELD.PATH: what (hint)."""
    msg = f"{label}:{line}:{col}: {path or '(top level)'}: {what}"
    if hint:
        msg += f" ({hint})"
    return InputError(_one_line(msg))


def _at(label: str, node: yaml.Node | None, path: str, what: str, hint: str | None = None) -> InputError:
    mark = node.start_mark if node is not None else None
    return _error(label, mark.line + 1 if mark else 1, mark.column + 1 if mark else 1, path, what, hint)


def _short(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _describe(node: yaml.Node | None) -> str:
    """What the file holds at a node, in the words of the file (not Python's repr of the parsed value)."""
    if node is None:
        return "nothing"
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return f"a list of {len(node.value)}" if node.value else "an empty list"
    if node.tag == _NULL_TAG:
        return "an empty value"
    if node.tag == _STR_TAG:
        return repr(_short(node.value))
    return _short(str(node.value))


def _closest(word: object, choices: typing.Iterable[str]) -> str | None:
    found = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return found[0] if found else None


def _quoted(choices: typing.Iterable[object]) -> str:
    return ", ".join(repr(c) for c in choices)


# ---------------------------------------------------------------------------------------------- files and YAML


def _read(path: Path, label: str, what: str) -> tuple[str, str]:
    """Text and sha256 of a file, or a one-line error for a missing, unreadable or non-UTF-8 file."""
    if not path.exists():
        raise _error(label, 1, 1, "(file)", f"{what} file not found", f"looked for {path.absolute()}")
    if not path.is_file():
        raise _error(label, 1, 1, "(file)", f"{what} path is not a file", "give the path of a YAML file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise _error(label, 1, 1, "(file)", f"cannot read the {what} file", exc.strerror or str(exc)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = raw[: exc.start].decode("utf-8", errors="replace")
        line = before.count("\n") + 1
        col = len(before) - (before.rfind("\n") + 1) + 1
        raise _error(label, line, col, "(file)", f"not UTF-8 text (byte 0x{raw[exc.start]:02x})",
                     "save the file as UTF-8") from None
    return text, hashlib.sha256(raw).hexdigest()


def _position(text: str, index: int) -> tuple[int, int]:
    """1-based line and column of a character index, counting line breaks the way PyYAML does."""
    line, col, i = 1, 1, 0
    while i < min(index, len(text)):
        ch = text[i]
        if ch in "\n\x85\u2028\u2029" or (ch == "\r" and text[i + 1: i + 2] != "\n"):
            line, col = line + 1, 1
        elif ch != "\r":
            col += 1
        i += 1
    return line, col


def _yaml_hint(problem: str) -> str | None:
    if "mapping values are not allowed" in problem:
        return "a value containing ': ' needs quotes, or this line is indented too far"
    if "could not find expected ':'" in problem:
        return "each line is 'key: value'; check the indentation of this line and the one before"
    if "could not determine a constructor" in problem:
        return "YAML tags such as !!python/... are not accepted; remove the tag"
    if "another document" in problem:
        return "a file holds one document; remove the second '---'"
    if "found unhashable key" in problem:
        return "keys must be plain names"
    if "cannot start any token" in problem:
        return "put values that start with this character in quotes"
    if "end of stream" in problem:
        return "a quote or bracket is not closed"
    return None


def _scalar_value(loader: yaml.SafeLoader, node: yaml.Node) -> Any:
    """A scalar key's parsed value (1, 'a', True), so '1' and 1 differ; fall back to its text."""
    try:
        value = loader.construct_object(node)
        hash(value)
        return (type(value).__name__, value)
    except Exception:  # noqa: BLE001 - any key that does not construct is compared by its text
        return (node.tag, node.value)


def _join(path: str, key: object) -> str:
    """Field path with a key appended; a long junk key is cut so the message stays readable."""
    name = _short(str(key), 40)
    return f"{path}.{name}" if path else name


def _check_duplicates(label: str, root: yaml.Node) -> None:
    """PyYAML keeps the last of two equal keys without a word; reject the second one instead."""
    probe = yaml.SafeLoader("")
    found: list[tuple[yaml.Node, str, yaml.Node]] = []
    stack: list[tuple[yaml.Node, str]] = [(root, "")]
    visited: set[int] = set()
    while stack:
        node, path = stack.pop()
        if id(node) in visited:
            continue
        visited.add(id(node))
        if isinstance(node, yaml.MappingNode):
            keys: dict[Any, yaml.Node] = {}
            for k, v in node.value:
                if k.tag == _MERGE_TAG or not isinstance(k, yaml.ScalarNode):
                    stack.append((v, path))
                    continue
                ident = _scalar_value(probe, k)
                if ident in keys:
                    found.append((k, _join(path, k.value), keys[ident]))
                else:
                    keys[ident] = k
                stack.append((v, _join(path, k.value)))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((item, f"{path}[{i}]") for i, item in enumerate(node.value))
    probe.dispose()
    if found:
        key, path, first = min(found, key=lambda f: (f[0].start_mark.line, f[0].start_mark.column))
        raise _at(label, key, path, "duplicate key",
                  f"first given at line {first.start_mark.line + 1}; YAML would keep only the last, so remove one")


def _first_bad_scalar(root: yaml.Node) -> yaml.Node:
    """The scalar whose value cannot be built (a date like 2001-13-45), to point at it."""
    probe = yaml.SafeLoader("")
    stack, visited = [root], set()
    bad: list[yaml.Node] = []
    while stack:
        node = stack.pop()
        if id(node) in visited:
            continue
        visited.add(id(node))
        if isinstance(node, yaml.ScalarNode):
            try:
                probe.construct_object(node)
            except Exception:  # noqa: BLE001 - looking for whichever scalar fails
                bad.append(node)
        elif isinstance(node, yaml.MappingNode):
            stack.extend(n for pair in node.value for n in pair)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
    probe.dispose()
    return min(bad, key=lambda n: (n.start_mark.line, n.start_mark.column)) if bad else root


def _parse(label: str, text: str) -> tuple[yaml.Node | None, Any]:
    """Node tree (for marks) and data (as yaml.safe_load gives it), or a one-line error."""
    loader: yaml.SafeLoader | None = None
    try:
        loader = yaml.SafeLoader(text)  # checks for unprintable characters already
        root = loader.get_single_node()
        if root is None:
            return None, None
        _check_duplicates(label, root)
        try:
            data = loader.construct_document(root)
        except yaml.YAMLError:
            raise
        except (ValueError, TypeError, OverflowError) as exc:
            bad = _first_bad_scalar(root)
            raise _at(label, bad, "(yaml)", f"cannot read the value {_describe(bad)}: {exc}",
                      "put it in quotes if it is meant as text") from None
        return root, data
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = str(exc.problem or exc.context or "syntax error")
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        if "'\\t'" in problem:
            raise _error(label, line, col, "(yaml)", "a tab character where YAML allows only spaces",
                         "indent with spaces; set the editor to insert spaces for Tab") from None
        context = ""
        if exc.context and exc.problem and "another document" not in problem:
            context = str(exc.context)
            if exc.context_mark is not None and exc.context_mark is not mark:
                context += f" at line {exc.context_mark.line + 1}, column {exc.context_mark.column + 1}"
        hint = "; ".join(h for h in (context, _yaml_hint(problem)) if h)
        raise _error(label, line, col, "(yaml)", f"not valid YAML: {problem}", hint or None) from None
    except yaml.reader.ReaderError as exc:
        line, col = _position(text, exc.position)
        ch = exc.character if isinstance(exc.character, int) else ord(str(exc.character)[:1] or "\0")
        raise _error(label, line, col, "(yaml)", f"character #x{ch:04x} is not allowed in YAML text",
                     "remove it; control characters cannot appear in the file") from None
    except yaml.YAMLError as exc:
        raise _error(label, 1, 1, "(yaml)", f"not valid YAML: {exc}") from None
    except RecursionError:
        raise _error(label, 1, 1, "(yaml)", "nested too deeply to read", "flatten the structure") from None
    finally:
        if loader is not None:
            loader.dispose()


# ---------------------------------------------------------------------------------------------- schema shapes


@dataclass(frozen=True)
class _Shape:
    """What the schema expects at one place: a model, a tagged union of models, a container or a leaf."""

    kind: str  # model | union | anyof | list | tuple | dict | leaf
    model: type[BaseModel] | None = None
    tags: tuple[tuple[str, type[BaseModel]], ...] = ()
    discriminator: str | None = None
    items: tuple[_Shape, ...] = ()
    annotation: Any = None


_LEAF = _Shape("leaf")
_UNION_TYPES = (typing.Union, types.UnionType)


def _shape(tp: Any, discriminator: str | None = None) -> _Shape:
    """Turn a field annotation into the shape that pydantic's error locations follow."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        base, *meta = typing.get_args(tp)
        for m in meta:
            if isinstance(m, FieldInfo) and m.discriminator:
                discriminator = str(m.discriminator)
        return _shape(base, discriminator)
    if discriminator:
        members = typing.get_args(tp) if origin in _UNION_TYPES else (tp,)
        tags = tuple((str(tag), m) for m in members
                     for tag in typing.get_args(m.model_fields[discriminator].annotation))
        return _Shape("union", tags=tags, discriminator=discriminator)
    if origin in _UNION_TYPES:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return _shape(args[0])
        return _Shape("anyof", items=tuple(_shape(a) for a in args), annotation=tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return _Shape("model", model=tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if args and args[-1] is not Ellipsis:
            return _Shape("tuple", items=tuple(_shape(a) for a in args))
        return _Shape("list", items=(_shape(args[0]) if args else _LEAF,))
    if origin is list:
        args = typing.get_args(tp)
        return _Shape("list", items=(_shape(args[0]) if args else _LEAF,))
    if origin is dict:
        args = typing.get_args(tp)
        return _Shape("dict", items=(_shape(args[1]) if args else _LEAF,))
    return _Shape("leaf", annotation=tp)


def _field_shape(info: FieldInfo) -> _Shape:
    return _shape(info.annotation, str(info.discriminator) if info.discriminator else None)


def _child_shape(shape: _Shape, item: object) -> tuple[_Shape, FieldInfo | None]:
    if shape.kind == "model" and shape.model is not None and isinstance(item, str):
        info = shape.model.model_fields.get(item)
        return (_field_shape(info), info) if info is not None else (_LEAF, None)
    if shape.kind in ("list", "dict"):
        return shape.items[0], None
    if shape.kind == "tuple" and isinstance(item, int) and 0 <= item < len(shape.items):
        return shape.items[item], None
    return _LEAF, None


# ---------------------------------------------------------------------------------------------- locating errors


@dataclass
class _Where:
    """Where a pydantic location lands in the node tree, and what the schema expects there."""

    path: str
    node: yaml.Node
    key: yaml.Node | None
    shape: _Shape
    parent_shape: _Shape | None
    info: FieldInfo | None
    rest: list[Any] = field(default_factory=list)  # loc items with no node (a missing field)
    at_key: bool = False
    anyof: bool = False
    tag: str | None = None  # union tag consumed at this node ('pull' for procedure)
    parent_tag: str | None = None  # the tag consumed at the parent node
    own_info: bool = False  # info is this node's own field (not inherited from an enclosing list or dict)


def _child(node: yaml.Node, item: object, probe: yaml.SafeLoader) -> tuple[yaml.Node | None, yaml.Node | None]:
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode):
                value = _scalar_value(probe, k)
                if (value[1] == item and type(value[1]) is type(item)) or k.value == item:
                    return v, k
        return None, None
    if isinstance(node, yaml.SequenceNode) and isinstance(item, int) and not isinstance(item, bool):
        if 0 <= item < len(node.value):
            return node.value[item], None
    return None, None


def _walk(root: yaml.Node, shape: _Shape, loc: typing.Sequence[Any], path: str = "") -> _Where:
    """Follow a pydantic loc down the node tree, skipping union tags that are not keys in the file."""
    probe = yaml.SafeLoader("")
    where = _Where(path, root, None, shape, None, None)
    items = list(loc)
    i = 0
    while i < len(items):
        item, shape = items[i], where.shape
        if shape.kind == "union" and dict(shape.tags).get(item) is not None:
            role = "procedure" if shape.discriminator == "kind" else f"{where.path.rsplit('.', 1)[-1]} driver"
            where.shape, where.tag = _Shape("model", model=dict(shape.tags)[item]), f"{item} {role}"
            i += 1
            continue
        if item == "[key]":  # the mapping key itself is wrong, not its value
            where.at_key, where.shape = True, _LEAF
            i += 1
            continue
        if shape.kind == "anyof":
            where.anyof, where.shape = True, _LEAF
            i += 1
            continue
        child, key = _child(where.node, item, probe)
        if child is None:
            where.rest = items[i:]
            break
        sub = f"{where.path}[{item}]" if isinstance(where.node, yaml.SequenceNode) else _join(where.path, item)
        new_shape, info = _child_shape(shape, item)
        where = _Where(sub, child, key, new_shape, shape, info if info is not None else where.info,
                       parent_tag=where.tag, own_info=info is not None)
        i += 1
    probe.dispose()
    return where


def _bounds(info: FieldInfo | None) -> str | None:
    """'from 1 to 10000' from a field's constraints, so a range error states the whole range."""
    if info is None:
        return None
    found: dict[str, Any] = {}
    for m in info.metadata:
        for attr in ("gt", "ge", "lt", "le"):
            value = getattr(m, attr, None)
            if value is not None:
                found[attr] = f"{value:g}" if isinstance(value, int | float) else str(value)
    if "ge" in found and "le" in found:
        return f"from {found['ge']} to {found['le']}"
    words = {"gt": "above", "ge": "at least", "lt": "below", "le": "at most"}
    parts = [f"{words[k]} {v}" for k, v in found.items()]
    return " and ".join(parts) or None


def _description(info: FieldInfo | None) -> str | None:
    if info is None or not info.description:
        return None
    text = info.description.strip().rstrip(".")
    return text[:1].lower() + text[1:] if text[1:2].islower() else text


def _union_role(where: _Where) -> str:
    last = where.path.rsplit(".", 1)[-1] if where.path else "value"
    return "procedure kind" if where.shape.discriminator == "kind" else f"{last} {where.shape.discriminator}"


def _explain(err: dict[str, Any], where: _Where) -> tuple[yaml.Node, str, str, str | None]:
    """(node to point at, field path, what was expected, hint) for one pydantic error."""
    etype = err["type"]
    ctx = err.get("ctx") or {}
    node, path, shape, info = where.node, where.path, where.shape, where.info
    got = _describe(node)
    hint = _description(info)

    if etype in ("value_error", "assertion_error"):  # a validator's own words, at the field it names
        error = ctx.get("error")
        text = str(error) if error is not None else str(err.get("msg", ""))
        for prefix in ("Value error, ", "Assertion failed, "):
            text = text.removeprefix(prefix)
        if where.key is not None and (where.at_key or getattr(error, "at_key", False)):
            node = where.key
        return node, path, text, None

    if where.at_key and where.key is not None:
        node = where.key
        return node, path, f"expected a name (text) as key, got {_describe(node)}", "put it in quotes"

    if where.rest:  # the location names something the file does not have
        missing = where.rest[0]
        if isinstance(missing, int) and shape.kind == "tuple":
            have = len(node.value) if isinstance(node, yaml.SequenceNode) else 0
            return node, path, f"expected {len(shape.items)} values, got {have}", hint
        name_path = _join(path, missing)
        info_missing = None
        if shape.kind == "model" and shape.model is not None and isinstance(missing, str):
            info_missing = shape.model.model_fields.get(missing)
        where_text = f"under '{path}'" if path else "at the top level"
        hint = f"add '{missing}:' {where_text}"
        if _description(info_missing):
            hint += f": {_description(info_missing)}"
        return node, name_path, "required field is missing", hint

    if etype == "extra_forbidden":
        parent = where.parent_shape
        valid = list(parent.model.model_fields) if parent is not None and parent.model is not None else []
        key = where.key if where.key is not None else node
        name = key.value if isinstance(key, yaml.ScalarNode) else path
        close = _closest(name, valid)
        if close:
            hint = f"did you mean '{close}'?"
        elif valid:
            hint = f"valid here: {', '.join(valid)}"
        else:
            hint = None
        what = "unknown field"
        if where.parent_tag:
            what += f" for {'an' if where.parent_tag[0] in 'aeiou' else 'a'} {where.parent_tag}"
        return key, path, what, hint

    if etype == "union_tag_invalid" and shape.kind == "union":
        tags = [t for t, _ in shape.tags]
        disc_node = None
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode) and k.value == shape.discriminator:
                    disc_node = v
        value_node = disc_node if disc_node is not None else node
        close = _closest(ctx.get("tag", ""), tags)
        hint = f"expected one of: {', '.join(tags)}" + (f"; did you mean '{close}'?" if close else "")
        return (value_node, _join(path, shape.discriminator), f"unknown {_union_role(where)} {_describe(value_node)}",
                hint)

    if etype == "union_tag_not_found" and shape.kind == "union":
        tags = [t for t, _ in shape.tags]
        return (node, _join(path, shape.discriminator), "required field is missing",
                f"add '{shape.discriminator}:' with one of: {', '.join(tags)}")

    if etype in ("model_attributes_type", "model_type", "dict_type"):
        if shape.kind == "union":
            tags = [t for t, _ in shape.tags]
            disc = shape.discriminator
            hint = f"start it with '{disc}: {tags[0]}'; {disc} is one of {', '.join(tags)}"
        elif shape.kind == "model" and shape.model is not None:
            hint = f"fields: {', '.join(shape.model.model_fields)}"
        elif shape.kind == "dict":
            hint = "write 'name: value' lines, indented below this key"
        return node, path, f"expected a mapping, got {got}", hint

    if where.anyof:
        return node, path, f"expected a number or text, got {got}", "one plain value; lists and mappings do not fit"

    if etype in ("int_type", "int_parsing", "int_from_float"):
        return node, path, f"expected a whole number, got {got}", hint
    if etype in ("float_type", "float_parsing", "finite_number"):
        return node, path, f"expected a number, got {got}", hint
    if etype == "string_type":
        if isinstance(node, yaml.ScalarNode) and node.tag != _NULL_TAG:
            hint = "put it in quotes to keep it as text"
        return node, path, f"expected text, got {got}", hint
    if etype in ("bool_type", "bool_parsing"):
        return node, path, f"expected true or false, got {got}", hint
    if etype in ("list_type", "tuple_type", "set_type"):
        if shape.kind == "tuple":
            return node, path, f"expected a list of {len(shape.items)} values, got {got}", hint
        return node, path, f"expected a list, got {got}", "one '- item' per line, or [a, b, c]"
    if etype in ("too_short", "too_long"):
        actual = ctx.get("actual_length")
        if shape.kind == "tuple":
            return node, path, f"expected {len(shape.items)} values, got {actual}", hint
        if etype == "too_short":
            n = ctx.get("min_length", 1)
            return node, path, f"expected at least {n} item{'s' if n != 1 else ''}, got {actual}", hint
        return node, path, f"expected at most {ctx.get('max_length')} items, got {actual}", hint
    if etype in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        number = "a whole number" if where.own_info and _is_int_field(info) else "a value"
        bounds = _bounds(info) if where.own_info else None
        return node, path, f"expected {number} {bounds or _ctx_bound(etype, ctx)}, got {got}", hint
    if etype == "literal_error":
        choices = [str(c) for c in typing.get_args(shape.annotation)] or [ctx.get("expected", "")]
        close = _closest(node.value if isinstance(node, yaml.ScalarNode) else "", choices)
        hint = f"did you mean '{close}'?" if close else hint
        return node, path, f"expected one of {_quoted(choices)}, got {got}", hint
    if etype == "string_pattern_mismatch":
        if ctx.get("pattern") == r"^[A-Za-z0-9_\-]+$":
            return node, path, f"expected letters, digits, '_' or '-' only, got {got}", hint
        return node, path, f"expected text matching {ctx.get('pattern')}, got {got}", hint
    if etype == "string_too_short":
        return node, path, "expected non-empty text", hint
    if etype == "recursion_loop":
        return node, path, "expected plain values, got a value that contains itself", "remove the YAML alias (*name)"
    msg = str(err.get("msg", etype))
    return node, path, f"{msg[:1].lower()}{msg[1:]}, got {got}", hint


def _is_int_field(info: FieldInfo | None) -> bool:
    return info is not None and info.annotation is int


def _ctx_bound(etype: str, ctx: dict[str, Any]) -> str:
    word, key = {"greater_than": ("above", "gt"), "greater_than_equal": ("at least", "ge"),
                 "less_than": ("below", "lt"), "less_than_equal": ("at most", "le")}[etype]
    return f"{word} {ctx.get(key)}"


def _validation_error(label: str, root: yaml.Node, shape: _Shape, exc: ValidationError,
                      path: str = "") -> InputError:
    """The first mistake in file order, as one line."""
    located = []
    for n, err in enumerate(exc.errors()):
        loc = tuple(err.get("loc", ()))
        error = (err.get("ctx") or {}).get("error")
        if err["type"] == "value_error" and isinstance(error, FieldError):
            loc = loc + error.loc
        where = _walk(root, shape, loc, path)
        node, fpath, what, hint = _explain(err, where)
        located.append(((node.start_mark.line, node.start_mark.column, n), node, fpath, what, hint))
    _, node, fpath, what, hint = min(located, key=lambda x: x[0])
    return _at(label, node, fpath, what, hint)


def _validate(label: str, root: yaml.Node, data: Any, model: type[BaseModel], path: str = "") -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise _validation_error(label, root, _Shape("model", model=model), exc, path) from None


def _mapping_root(label: str, root: yaml.Node | None, data: Any, what: str, needs: str) -> yaml.MappingNode:
    if root is None:
        raise _error(label, 1, 1, "(file)", "the file is empty", f"a {what} file needs at least {needs}")
    if not isinstance(root, yaml.MappingNode) or not isinstance(data, dict):
        # not _describe: a path given by mistake (/etc/passwd) must not have its content echoed
        got = _describe(root) if isinstance(root, yaml.SequenceNode) else "plain text"
        raise _at(label, root, "(top level)", f"expected a mapping of fields, got {got}",
                  f"a {what} file starts with lines such as {needs}")
    return root


# ---------------------------------------------------------------------------------------------- public API


def _read_model(p: Path, label: str, what: str, needs: str, model: type[BaseModel]):
    """Read, parse and validate one file: its text, sha256, YAML node tree and model."""
    text, sha = _read(p, label, what)
    root, data = _parse(label, text)
    root = _mapping_root(label, root, data, what, needs)
    return text, sha, root, _validate(label, root, data, model)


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
    text, _ = _read(path, label, "gripper")
    root, data = _parse(label, text)
    root = _mapping_root(label, root, data, "gripper", "name:, finger_count:")
    assert isinstance(data, dict)
    if "gripper" in data:
        for k, _ in root.value:
            if isinstance(k, yaml.ScalarNode) and k.value != "gripper":
                raise _at(label, k, k.value, "unknown field beside 'gripper'",
                          "a gripper file is either 'gripper:' with the fields below it, or the fields alone")
        inner = next(v for k, v in root.value if isinstance(k, yaml.ScalarNode) and k.value == "gripper")
        if not isinstance(inner, yaml.MappingNode) or not isinstance(data["gripper"], dict):
            raise _at(label, inner, "gripper", f"expected a mapping, got {_describe(inner)}",
                      "fields: " + ", ".join(GripperModel.model_fields))
        return _validate(label, inner, data["gripper"], GripperModel, "gripper")
    return _validate(label, root, data, GripperModel)


def load_rig(path: str | Path) -> LoadedRig:
    """Read and validate a rig file, load its gripper and check every file it names exists."""
    p = Path(path)
    label = str(path)
    text, sha, root, model = _read_model(p, label, "rig", "name:, gripper:, camera:", Rig)
    shape = _Shape("model", model=Rig)
    gripper, gripper_path = GripperModel(), None
    if model.gripper is not None:
        where = _walk(root, shape, ("gripper",))
        g = p.parent / model.gripper
        if not g.is_file():
            what = "is a folder, not a gripper file" if g.is_dir() else f"gripper file {model.gripper!r} not found"
            raise _at(label, where.node, "gripper", what, f"paths are relative to the rig file's folder "
                      f"{str(p.parent.absolute())!r}")
        gripper, gripper_path = _load_gripper_file(str(g), g), g.resolve()
    files: list[Path] = []
    if isinstance(model.camera, PlaybackCamera):
        for i, name in enumerate(model.camera.files):
            f = p.parent / name
            if not f.is_file():
                where = _walk(root, shape, ("camera", "playback", "files", i))
                raise _at(label, where.node, where.path, f"playback file {name!r} not found",
                          f"paths are relative to the rig file's folder {str(p.parent.absolute())!r}")
            files.append(f.resolve())
    return LoadedRig(path=p, text=text, model=model, gripper=gripper, gripper_path=gripper_path,
                     playback_files=tuple(files), sha256=sha)


def _protocol_node(protocol: LoadedProtocol, loc: tuple[Any, ...]) -> _Where:
    """Where a field of an already validated protocol sits in its file (the text is parsed again)."""
    root, _ = _parse(str(protocol.path), protocol.text)
    assert root is not None
    return _walk(root, _Shape("model", model=Protocol), loc)


def resolve_rig_path(cli_rig: str | None, protocol: LoadedProtocol) -> Path:
    """The rig to use: --rig, else $LABRUN_RIG, else the protocol's rig: (beside it), else rigs/sim.yaml."""
    for value, source in ((cli_rig, "--rig"), (os.environ.get("LABRUN_RIG") or None, "LABRUN_RIG")):
        if value:
            p = Path(value).expanduser()
            if not p.is_file():
                raise _error(value, 1, 1, "(file)", "rig file not found",
                             f"named by {source}; relative paths start in {str(Path.cwd())!r}")
            return p
    if protocol.model.rig:
        p = Path(os.path.normpath(protocol.path.parent / protocol.model.rig))
        if not p.is_file():
            where = _protocol_node(protocol, ("rig",))
            raise _at(str(protocol.path), where.node, "rig", f"rig file {str(p)!r} not found",
                      "rig: is relative to the protocol file's folder")
        return p
    for candidate in (Path.cwd() / DEFAULT_RIG, REPO_ROOT / DEFAULT_RIG):
        if candidate.is_file():
            return candidate
    raise _error(str(DEFAULT_RIG), 1, 1, "(file)", "default rig file not found",
                 f"looked in {str(Path.cwd())!r} and {str(REPO_ROOT)!r}; give --rig")


def check_protocol_against_rig(protocol: LoadedProtocol, rig: LoadedRig) -> None:
    """What neither file can tell alone: fingers the gripper has, devices the procedure drives."""
    kind = protocol.model.procedure.kind
    for role in ROLES_NEEDED[kind]:
        if getattr(rig.model, role, None) is None:
            root, _ = _parse(str(rig.path), rig.text)
            raise _at(str(rig.path), root, role, f"a {kind} protocol needs a {role}",
                      f"add a '{role}:' block; driver: sim simulates it")
    n = rig.gripper.finger_count
    for loc, value in protocol.model.levels_of("fingers"):
        try:
            parse_fingers(value, n)
        except FingersError as exc:
            where = _protocol_node(protocol, loc)
            raise _at(str(protocol.path), where.node, where.path, exc.what,
                      f"rig {str(rig.path)!r} has the {n}-finger gripper {rig.gripper.name}") from None
    camera = getattr(rig.model, "camera", None)
    if kind == "detect" and camera is not None and camera.driver != "sim" and rig.model.camera_pose is None:
        root, _ = _parse(str(rig.path), rig.text)
        raise _at(str(rig.path), root, "camera_pose", f"required for the detect protocol {protocol.model.name!r}",
                  "handhold positions are compared in world mm; give the camera-to-world position_mm and rotation")
    if getattr(protocol.model.procedure, "odometry", None) == "camera" and camera is not None:
        colour = {"sim": getattr(camera, "hand_eye", False), "realsense": getattr(camera, "color", False)}
        if not colour.get(camera.driver, False):
            where = _walk(_parse(str(rig.path), rig.text)[0], _Shape("model", model=Rig), ("camera",))
            fix = {"sim": "hand_eye: true", "realsense": "color: true"}.get(camera.driver)
            raise _at(str(rig.path), where.node, "camera",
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
