"""YAML read with every value's line and column: one-line `FILE:LINE:COL: FIELD.PATH: what (hint)` errors,
duplicate keys refused (PyYAML would keep the last), values described without echoing a whole file."""

from __future__ import annotations

import difflib
import hashlib
import typing
from pathlib import Path
from typing import Any

import yaml

from suregrip.errors import InputError

_MERGE_TAG = "tag:yaml.org,2002:merge"
NULL_TAG = "tag:yaml.org,2002:null"
_STR_TAG = "tag:yaml.org,2002:str"
# characters str.splitlines() breaks on: none may reach a message
_LINE_BREAKS = {ord(c): f"\\x{ord(c):02x}" if ord(c) < 256 else f"\\u{ord(c):04x}"
                for c in "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"}


# ---------------------------------------------------------------------------------------------- messages


def _one_line(text: str) -> str:
    """Keep a message on one line whatever a file's values contain."""
    return text.translate(_LINE_BREAKS)


def located_error(label: str, line: int, col: int, path: str, what: str, hint: str | None = None) -> InputError:
    """The one shape of every loading error: FILE:LINE:COL: FIELD.PATH: what (hint)."""
    msg = f"{label}:{line}:{col}: {path or '(top level)'}: {what}"
    if hint:
        msg += f" ({hint})"
    return InputError(_one_line(msg))


def error_at(label: str, node: yaml.Node | None, path: str, what: str, hint: str | None = None) -> InputError:
    mark = node.start_mark if node is not None else None
    return located_error(label, mark.line + 1 if mark else 1, mark.column + 1 if mark else 1, path, what, hint)


def _short(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def describe_node(node: yaml.Node | None) -> str:
    """What the file holds at a node, in the words of the file (not Python's repr of the parsed value)."""
    if node is None:
        return "nothing"
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return f"a list of {len(node.value)}" if node.value else "an empty list"
    if node.tag == NULL_TAG:
        return "an empty value"
    if node.tag == _STR_TAG:
        return repr(_short(node.value))
    return _short(str(node.value))


def closest(word: object, choices: typing.Iterable[str]) -> str | None:
    found = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return found[0] if found else None


def quoted(choices: typing.Iterable[object]) -> str:
    return ", ".join(repr(c) for c in choices)


# ---------------------------------------------------------------------------------------------- files and YAML


def read_text_file(path: Path, label: str, what: str) -> tuple[str, str]:
    """Text and sha256 of a file, or a one-line error for a missing, unreadable or non-UTF-8 file."""
    if not path.exists():
        raise located_error(label, 1, 1, "(file)", f"{what} file not found", f"looked for {path.absolute()}")
    if not path.is_file():
        raise located_error(label, 1, 1, "(file)", f"{what} path is not a file", "give the path of a YAML file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise located_error(label, 1, 1, "(file)", f"cannot read the {what} file", exc.strerror or str(exc)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = raw[: exc.start].decode("utf-8", errors="replace")
        line = before.count("\n") + 1
        col = len(before) - (before.rfind("\n") + 1) + 1
        raise located_error(label, line, col, "(file)", f"not UTF-8 text (byte 0x{raw[exc.start]:02x})",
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


def scalar_value(loader: yaml.SafeLoader, node: yaml.Node) -> Any:
    """A scalar key's parsed value (1, 'a', True), so '1' and 1 differ; fall back to its text."""
    try:
        value = loader.construct_object(node)
        hash(value)
        return (type(value).__name__, value)
    except Exception:  # noqa: BLE001 - any key that does not construct is compared by its text
        return (node.tag, node.value)


def join_path(path: str, key: object) -> str:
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
                ident = scalar_value(probe, k)
                if ident in keys:
                    found.append((k, join_path(path, k.value), keys[ident]))
                else:
                    keys[ident] = k
                stack.append((v, join_path(path, k.value)))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((item, f"{path}[{i}]") for i, item in enumerate(node.value))
    probe.dispose()
    if found:
        key, path, first = min(found, key=lambda f: (f[0].start_mark.line, f[0].start_mark.column))
        raise error_at(label, key, path, "duplicate key",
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


def parse_yaml(label: str, text: str) -> tuple[yaml.Node | None, Any]:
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
            raise error_at(label, bad, "(yaml)", f"cannot read the value {describe_node(bad)}: {exc}",
                      "put it in quotes if it is meant as text") from None
        return root, data
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = str(exc.problem or exc.context or "syntax error")
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        if "'\\t'" in problem:
            raise located_error(label, line, col, "(yaml)", "a tab character where YAML allows only spaces",
                         "indent with spaces; set the editor to insert spaces for Tab") from None
        context = ""
        if exc.context and exc.problem and "another document" not in problem:
            context = str(exc.context)
            if exc.context_mark is not None and exc.context_mark is not mark:
                context += f" at line {exc.context_mark.line + 1}, column {exc.context_mark.column + 1}"
        hint = "; ".join(h for h in (context, _yaml_hint(problem)) if h)
        raise located_error(label, line, col, "(yaml)", f"not valid YAML: {problem}", hint or None) from None
    except yaml.reader.ReaderError as exc:
        line, col = _position(text, exc.position)
        ch = exc.character if isinstance(exc.character, int) else ord(str(exc.character)[:1] or "\0")
        raise located_error(label, line, col, "(yaml)", f"character #x{ch:04x} is not allowed in YAML text",
                     "remove it; control characters cannot appear in the file") from None
    except yaml.YAMLError as exc:
        raise located_error(label, 1, 1, "(yaml)", f"not valid YAML: {exc}") from None
    except RecursionError:
        raise located_error(label, 1, 1, "(yaml)", "nested too deeply to read", "flatten the structure") from None
    finally:
        if loader is not None:
            loader.dispose()
