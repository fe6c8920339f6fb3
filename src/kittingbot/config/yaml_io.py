"""YAML files of the typed configuration (scenarios, robot descriptions): YAML with line marks →
a validated pydantic model, or a one-line InputError.

Every failure (missing file, YAML syntax, unknown key, wrong type, value out of range, a broken
reference or geometry) raises :class:`~kittingbot.core.errors.InputError` whose message is one
line: ``showcase.yaml, line 14, column 12, field 'containers[1].table': unknown table 'table3'
(known: table1, table2)``. When a file has several problems the first by line is named and the
count of the others appended.
"""

from __future__ import annotations

import copy
import re
import typing
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from kittingbot.core.errors import InputError

Path_ = tuple[str | int, ...]
Mark = tuple[int, int]  # 1-based (line, column)

_MAX_DEPTH = 32
_MERGE_TAG = "tag:yaml.org,2002:merge"
_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``1e-3`` (PyYAML needs ``1.0e-3``) and
    gives each alias (``*name``) its own node carrying the alias's position as ``alias_mark``."""

    def compose_node(self, parent: yaml.Node | None, index: int) -> yaml.Node | None:
        if not self.check_event(yaml.AliasEvent):
            return super().compose_node(parent, index)
        start = self.peek_event().start_mark
        node = copy.copy(super().compose_node(parent, index))
        if node is not None:
            node.alias_mark = (start.line + 1, start.column + 1)  # type: ignore[attr-defined]
            if isinstance(node, yaml.CollectionNode):
                node.value = list(node.value)  # flatten_mapping edits the list in place
        return node


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+][0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.VERBOSE,
    ),
    list("-+0123456789."),
)


def _mark(node: yaml.Node) -> Mark:
    return node.start_mark.line + 1, node.start_mark.column + 1


def _build(
    node: yaml.Node,
    loader: _Loader,
    path: Path_,
    marks: dict[Path_, Mark],
    source: str,
    at: Mark | None = None,
) -> Any:
    """Plain Python data of ``node``; records the mark of every mapping key and sequence item.

    Everything inside an alias is marked at the alias (``at``), keys merged in by ``<<`` at the
    merge key, so an error points where the value is used.
    """
    at = getattr(node, "alias_mark", None) or at
    here = at or _mark(node)
    if len(path) > _MAX_DEPTH:
        raise InputError(f"{source}, line {here[0]}: the YAML is nested too deeply")
    plain = (
        _MAP_TAG
        if isinstance(node, yaml.MappingNode)
        else _SEQ_TAG
        if isinstance(node, yaml.SequenceNode)
        else None
    )
    if plain is not None and node.tag != plain:
        raise InputError(
            f"{source}, line {here[0]}, column {here[1]}: YAML tag '{node.tag}' is not allowed "
            f"in a configuration file"
        )
    if isinstance(node, yaml.MappingNode):
        seen: dict[object, Mark] = {}
        own: set[int] = set()
        merge_at: Mark | None = None
        for key_node, _ in node.value:
            where = at or _mark(key_node)
            if key_node.tag == _MERGE_TAG:
                merge_at = merge_at or where
                continue
            own.add(id(key_node))
            key = loader.construct_object(key_node)
            if not isinstance(key, str):
                raise InputError(
                    f"{_where(source, where, path)}: keys must be text, got {show(key)}"
                )
            if key in seen:
                raise InputError(
                    f"{_where(source, where, (*path, key))}: duplicate key (first at line "
                    f"{seen[key][0]})"
                )
            seen[key] = where
        loader.flatten_mapping(node)  # resolves '<<' merge keys; explicit keys come last and win
        data: dict[str, Any] = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node)
            where = at or (_mark(key_node) if id(key_node) in own else merge_at) or _mark(node)
            marks[(*path, key)] = where
            data[key] = _build(value_node, loader, (*path, key), marks, source, at)
        return data
    if isinstance(node, yaml.SequenceNode):
        items = []
        for i, item in enumerate(node.value):
            marks[(*path, i)] = at or getattr(item, "alias_mark", None) or _mark(item)
            items.append(_build(item, loader, (*path, i), marks, source, at))
        return items
    return loader.construct_object(node)


def parse_yaml(text: str, source: str) -> tuple[Any, dict[Path_, Mark]]:
    """Data and marks of one YAML document; YAML errors become InputError."""
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            raise InputError(f"{source}: the file is empty")
        marks: dict[Path_, Mark] = {(): _mark(root)}
        return _build(root, loader, (), marks, source), marks
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        problem = " ".join(str(e.problem or e.context or "invalid YAML").split())
        where = f", line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise InputError(f"{source}{where}: YAML syntax error: {problem}") from None
    except yaml.YAMLError as e:
        raise InputError(f"{source}: YAML error: {' '.join(str(e).split())}") from None
    finally:
        loader.dispose()


def dotted(loc: Path_) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _where(source: str, mark: Mark | None, loc: Path_) -> str:
    line = f", line {mark[0]}, column {mark[1]}" if mark else ""
    field = f", field '{dotted(loc)}'" if loc else ""
    return f"{source}{line}{field}"


def show(value: object) -> str:
    """A short one-line rendering of a bad input value."""
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return "true" if value else "false"
    text = " ".join(repr(value).split())
    return text if len(text) <= 40 else text[:37] + "..."


def _annotation_at(root: type[BaseModel], loc: Path_) -> object:
    """Type of the field at ``loc`` inside a ``root`` model (None if it has nothing there)."""
    annotation: object = root
    for part in loc:
        annotation = _unwrap(annotation)
        if (
            isinstance(part, str)
            and isinstance(annotation, type)
            and issubclass(annotation, BaseModel)
        ):
            field = annotation.model_fields.get(part)
            if field is None:
                return None
            annotation = field.annotation
        elif isinstance(part, int) and typing.get_origin(annotation) is tuple:
            args = typing.get_args(annotation)
            if len(args) == 2 and args[1] is Ellipsis:
                annotation = args[0]
            elif part < len(args):
                annotation = args[part]
            else:
                return None
        else:
            return None
    return _unwrap(annotation)


def _fields_at(root: type[BaseModel], loc: Path_) -> list[str]:
    """Field names of the model at ``loc`` (empty if no model is there)."""
    annotation = _annotation_at(root, loc)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return list(annotation.model_fields)
    return []


def _fixed_length_at(root: type[BaseModel], loc: Path_) -> int | None:
    """Number of items of the fixed-length list at ``loc`` (None if it is not one)."""
    annotation = _annotation_at(root, loc)
    if typing.get_origin(annotation) is not tuple:
        return None
    args = typing.get_args(annotation)
    return None if len(args) == 2 and args[1] is Ellipsis else len(args)


def _unwrap(annotation: object) -> object:
    """Strip ``Annotated`` and ``X | None`` down to X."""
    while True:
        origin = typing.get_origin(annotation)
        args = typing.get_args(annotation)
        if origin is Annotated:
            annotation = args[0]
        elif origin in (UnionType, typing.Union):
            rest = [a for a in args if a is not type(None)]
            if len(rest) != 1:
                return annotation
            annotation = rest[0]
        else:
            return annotation


_EXPECTED = {
    "float_type": "a number",
    "float_parsing": "a number",
    "finite_number": "a finite number",
    "int_type": "a whole number",
    "int_from_float": "a whole number",
    "int_parsing": "a whole number",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "text",
    "tuple_type": "a list",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "dict_type": "a mapping",
}


_BOUNDS = {
    "greater_than": ("gt", "must be more than"),
    "greater_than_equal": ("ge", "must be at least"),
    "less_than": ("lt", "must be less than"),
    "less_than_equal": ("le", "must be at most"),
}


def _reason(root: type[BaseModel], error: ErrorDetails) -> tuple[Path_, str]:
    """The field and one clause describing a pydantic error."""
    kind = error["type"]
    loc = tuple(error["loc"])
    value = error.get("input")
    ctx = error.get("ctx", {})
    if kind == "missing" and loc and isinstance(loc[-1], int):
        got = len(value) if isinstance(value, list) else 0
        return loc[:-1], f"expected {_fixed_length_at(root, loc[:-1])} values, got {got}"
    if kind == "missing":
        return loc, "required key is missing"
    if kind == "extra_forbidden":
        allowed = _fields_at(root, loc[:-1])
        return loc, "unknown key" + (f" (allowed here: {', '.join(allowed)})" if allowed else "")
    if kind in _EXPECTED:
        return loc, f"expected {_EXPECTED[kind]}, got {show(value)}"
    if kind in _BOUNDS:
        key, words = _BOUNDS[kind]
        return loc, f"{words} {ctx[key]}, got {show(value)}"
    if kind in ("too_short", "too_long"):
        fixed = _fixed_length_at(root, loc)
        if fixed is not None:
            return loc, f"expected {fixed} values, got {ctx['actual_length']}"
        bound = {"too_short": "at least", "too_long": "at most"}[kind]
        limit = ctx["min_length"] if kind == "too_short" else ctx["max_length"]
        return loc, f"expected {bound} {limit} items, got {ctx['actual_length']}"
    if kind == "string_pattern_mismatch":
        return loc, (
            f"names are lower-case letters, digits and '_', starting with a letter, got "
            f"{show(value)}"
        )
    msg = error["msg"]
    if kind == "scenario":
        return loc, msg
    if kind == "value_error":
        return loc, msg.removeprefix("Value error, ")
    return loc, f"{msg[0].lower()}{msg[1:]}, got {show(value)}"


def _mark_of(loc: Path_, marks: dict[Path_, Mark]) -> Mark | None:
    """Mark of the deepest prefix of ``loc`` present in the file."""
    for n in range(len(loc), -1, -1):
        if loc[:n] in marks:
            return marks[loc[:n]]
    return None


def _echo(error: ErrorDetails) -> bool:
    """Whether ``error`` only echoes failed items: pydantic adds a length error for a list whose
    items failed (counting the valid ones), besides the items' own errors."""
    value = error.get("input")
    return (
        error["type"] == "too_short"
        and isinstance(value, list)
        and error.get("ctx", {}).get("actual_length", 0) < len(value)
    )


def input_error(
    root: type[BaseModel], e: ValidationError, source: str, marks: dict[Path_, Mark]
) -> InputError:
    """One-line InputError for the first problem (by line) of a validation failure of a ``root``
    model."""
    problems = list(dict.fromkeys(_reason(root, err) for err in e.errors() if not _echo(err)))
    problems.sort(key=lambda problem: _mark_of(problem[0], marks) or (0, 0))
    loc, reason = problems[0]
    text = f"{_where(source, _mark_of(loc, marks), loc)}: {reason}"
    if len(problems) > 1:
        more = len(problems) - 1
        text += f" ({more} more problem{'s' if more > 1 else ''} in this file)"
    return InputError(text)


M = TypeVar("M", bound=BaseModel)


def parse_model(model: type[M], text: str, source: str, what: str) -> M:
    """A validated ``model`` from YAML ``text`` (``what`` names the kind of file, e.g. "a
    scenario", in the message for a file that is not a mapping); ``source`` names it in error
    messages."""
    data, marks = parse_yaml(text, source)
    if not isinstance(data, dict):
        raise InputError(f"{source}, line 1: {what} is a mapping of sections, got {show(data)}")
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise input_error(model, e, source, marks) from None


def read_text(path: Path, what: str) -> str:
    """The UTF-8 text of the file at ``path``; ``what`` names the kind of file in the one-line
    InputError for a file that cannot be read."""
    source = str(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{source}: no such {what}") from None
    except IsADirectoryError:
        raise InputError(f"{source}: is a directory, not a {what}") from None
    except PermissionError:
        raise InputError(f"{source}: permission denied reading the {what}") from None
    except UnicodeDecodeError as e:
        raise InputError(f"{source}: not UTF-8 text (byte {e.start})") from None
