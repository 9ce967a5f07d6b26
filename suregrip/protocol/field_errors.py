"""Pydantic's error locations walked down the YAML node tree alongside the schema, so each mistake points at
its line and column and a discriminated union's tag (`('procedure', 'pull', 'timeout_s')`) is told from a key."""

from __future__ import annotations

import types
import typing
from dataclasses import dataclass, field
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from suregrip.errors import InputError
from suregrip.protocol.strict import FieldError
from suregrip.protocol.yaml_nodes import (
    NULL_TAG,
    closest,
    describe_node,
    error_at,
    join_path,
    located_error,
    quoted,
    scalar_value,
)

# ---------------------------------------------------------------------------------------------- schema shapes


@dataclass(frozen=True)
class Shape:
    """What the schema expects at one place: a model, a tagged union of models, a container or a leaf."""

    kind: str  # model | union | anyof | list | tuple | dict | leaf
    model: type[BaseModel] | None = None
    tags: tuple[tuple[str, type[BaseModel]], ...] = ()
    discriminator: str | None = None
    items: tuple[Shape, ...] = ()
    annotation: Any = None


_LEAF = Shape("leaf")
_UNION_TYPES = (typing.Union, types.UnionType)


def _shape(tp: Any, discriminator: str | None = None) -> Shape:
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
        return Shape("union", tags=tags, discriminator=discriminator)
    if origin in _UNION_TYPES:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return _shape(args[0])
        return Shape("anyof", items=tuple(_shape(a) for a in args), annotation=tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return Shape("model", model=tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if args and args[-1] is not Ellipsis:
            return Shape("tuple", items=tuple(_shape(a) for a in args))
        return Shape("list", items=(_shape(args[0]) if args else _LEAF,))
    if origin is list:
        args = typing.get_args(tp)
        return Shape("list", items=(_shape(args[0]) if args else _LEAF,))
    if origin is dict:
        args = typing.get_args(tp)
        return Shape("dict", items=(_shape(args[1]) if args else _LEAF,))
    return Shape("leaf", annotation=tp)


def _field_shape(info: FieldInfo) -> Shape:
    return _shape(info.annotation, str(info.discriminator) if info.discriminator else None)


def _child_shape(shape: Shape, item: object) -> tuple[Shape, FieldInfo | None]:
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
class Where:
    """Where a pydantic location lands in the node tree, and what the schema expects there."""

    path: str
    node: yaml.Node
    key: yaml.Node | None
    shape: Shape
    parent_shape: Shape | None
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
                value = scalar_value(probe, k)
                if (value[1] == item and type(value[1]) is type(item)) or k.value == item:
                    return v, k
        return None, None
    if isinstance(node, yaml.SequenceNode) and isinstance(item, int) and not isinstance(item, bool):
        if 0 <= item < len(node.value):
            return node.value[item], None
    return None, None


def walk(root: yaml.Node, shape: Shape, loc: typing.Sequence[Any], path: str = "") -> Where:
    """Follow a pydantic loc down the node tree, skipping union tags that are not keys in the file."""
    probe = yaml.SafeLoader("")
    where = Where(path, root, None, shape, None, None)
    items = list(loc)
    i = 0
    while i < len(items):
        item, shape = items[i], where.shape
        if shape.kind == "union" and dict(shape.tags).get(item) is not None:
            role = "procedure" if shape.discriminator == "kind" else f"{where.path.rsplit('.', 1)[-1]} driver"
            where.shape, where.tag = Shape("model", model=dict(shape.tags)[item]), f"{item} {role}"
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
        sub = f"{where.path}[{item}]" if isinstance(where.node, yaml.SequenceNode) else join_path(where.path, item)
        new_shape, info = _child_shape(shape, item)
        where = Where(sub, child, key, new_shape, shape, info if info is not None else where.info,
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
                # whole numbers in full (4000000, not 4e+06), others as %g (0.5, 1e-06)
                found[attr] = (str(value) if isinstance(value, int) else f"{value:g}" if isinstance(value, float)
                               else str(value))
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


def _union_role(where: Where) -> str:
    last = where.path.rsplit(".", 1)[-1] if where.path else "value"
    return "procedure kind" if where.shape.discriminator == "kind" else f"{last} {where.shape.discriminator}"


def _explain(err: dict[str, Any], where: Where) -> tuple[yaml.Node, str, str, str | None]:
    """(node to point at, field path, what was expected, hint) for one pydantic error."""
    etype = err["type"]
    ctx = err.get("ctx") or {}
    node, path, shape, info = where.node, where.path, where.shape, where.info
    got = describe_node(node)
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
        return node, path, f"expected a name (text) as key, got {describe_node(node)}", "put it in quotes"

    if where.rest:  # the location names something the file does not have
        missing = where.rest[0]
        if isinstance(missing, int) and shape.kind == "tuple":
            have = len(node.value) if isinstance(node, yaml.SequenceNode) else 0
            return node, path, f"expected {len(shape.items)} values, got {have}", hint
        name_path = join_path(path, missing)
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
        close = closest(name, valid)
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
        close = closest(ctx.get("tag", ""), tags)
        hint = f"expected one of: {', '.join(tags)}" + (f"; did you mean '{close}'?" if close else "")
        what = f"unknown {_union_role(where)} {describe_node(value_node)}"
        return value_node, join_path(path, shape.discriminator), what, hint

    if etype == "union_tag_not_found" and shape.kind == "union":
        tags = [t for t, _ in shape.tags]
        return (node, join_path(path, shape.discriminator), "required field is missing",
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
        if isinstance(node, yaml.ScalarNode) and node.tag != NULL_TAG:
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
        close = closest(node.value if isinstance(node, yaml.ScalarNode) else "", choices)
        hint = f"did you mean '{close}'?" if close else hint
        return node, path, f"expected one of {quoted(choices)}, got {got}", hint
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


def _validation_error(label: str, root: yaml.Node, shape: Shape, exc: ValidationError,
                      path: str = "") -> InputError:
    """The first mistake in file order, as one line."""
    located = []
    for n, err in enumerate(exc.errors()):
        loc = tuple(err.get("loc", ()))
        error = (err.get("ctx") or {}).get("error")
        if err["type"] == "value_error" and isinstance(error, FieldError):
            loc = loc + error.loc
        where = walk(root, shape, loc, path)
        node, fpath, what, hint = _explain(err, where)
        located.append(((node.start_mark.line, node.start_mark.column, n), node, fpath, what, hint))
    _, node, fpath, what, hint = min(located, key=lambda x: x[0])
    return error_at(label, node, fpath, what, hint)


def validate_model(label: str, root: yaml.Node, data: Any, model: type[BaseModel], path: str = "") -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise _validation_error(label, root, Shape("model", model=model), exc, path) from None


def mapping_root(label: str, root: yaml.Node | None, data: Any, what: str, needs: str) -> yaml.MappingNode:
    if root is None:
        raise located_error(label, 1, 1, "(file)", "the file is empty", f"a {what} file needs at least {needs}")
    if not isinstance(root, yaml.MappingNode) or not isinstance(data, dict):
        # not describe_node: a path given by mistake (/etc/passwd) must not have its content echoed
        got = describe_node(root) if isinstance(root, yaml.SequenceNode) else "plain text"
        raise error_at(label, root, "(top level)", f"expected a mapping of fields, got {got}",
                  f"a {what} file starts with lines such as {needs}")
    return root
