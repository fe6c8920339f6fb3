"""The scenario schema's field reference as Markdown (``kittingbot schema``, docs/scenario.md)."""

from __future__ import annotations

import types
import typing
from typing import Annotated, Literal

import annotated_types
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from kittingbot.config.schema.constants import KLT_MODELS
from kittingbot.config.schema.scenario import Scenario


def _type_name(annotation: object) -> str:
    """A short human name of a field type (``number``, ``[number, number]``, ``Table list``)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Annotated:
        return _type_name(args[0])
    if origin in (types.UnionType, typing.Union):
        return " or ".join("null" if a is type(None) else _type_name(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if origin is Literal:
        return "one of " + ", ".join(str(a) for a in args)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation.__name__
    return {float: "number", int: "integer", bool: "bool", str: "text"}.get(
        annotation if isinstance(annotation, type) else object, str(annotation)
    )


def _yaml_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "[" + ", ".join(_yaml_text(v) for v in value) + "]"
    return repr(value)


def _default_text(info: FieldInfo) -> str:
    if info.default is PydanticUndefined:
        return "required"
    if info.default is None:
        return "none"
    if isinstance(info.default, BaseModel):
        return "see " + type(info.default).__name__
    return _yaml_text(info.default)


def _range_text(metadata: list[object]) -> str:
    """Bounds of a number (``0.3 … 1.8``, ``> 0``) or a list length from pydantic metadata."""
    flat: list[object] = []
    for m in metadata:
        flat += list(m.metadata) if isinstance(m, FieldInfo) else [m]
    low = high = ""
    unit = ""
    for m in flat:
        if isinstance(m, annotated_types.Ge):
            low = f"{m.ge:g}"
        elif isinstance(m, annotated_types.Gt):
            low = f"> {m.gt:g}"
        elif isinstance(m, annotated_types.Le):
            high = f"{m.le:g}"
        elif isinstance(m, annotated_types.Lt):
            high = f"< {m.lt:g}"
        elif isinstance(m, annotated_types.MinLen):
            low, unit = f"{m.min_length}", " items"
        elif isinstance(m, annotated_types.MaxLen):
            high, unit = f"{m.max_length}", " items"
    if low and high:
        text = f"{low}, ≤ {high}" if low.startswith(">") else f"{low} … {high}"
    elif low:
        text = low if low.startswith(">") else f"≥ {low}"
    else:
        text = f"≤ {high}" if high else ""
    return text + unit if text else ""


def _field_range(info: FieldInfo) -> str:
    """Bounds of a field and of its list items (one text if all items share it)."""
    own = _range_text(list(info.metadata))
    args = typing.get_args(info.annotation) if typing.get_origin(info.annotation) is tuple else ()
    items = [_range_text(list(typing.get_args(a)[1:])) for a in args if a is not Ellipsis]
    if len(set(items)) == 1:
        items = [f"each {items[0]}"] if items[0] else []
    return "; ".join(t for t in (own, *items) if t)


def models(root: type[BaseModel]) -> list[type[BaseModel]]:
    """``root`` and every model reachable through its fields, depth first, each once."""
    seen: list[type[BaseModel]] = []

    def visit(annotation: object) -> None:
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            if annotation not in seen:
                seen.append(annotation)
                for info in annotation.model_fields.values():
                    visit(info.annotation)
            return
        for arg in typing.get_args(annotation):
            visit(arg)

    visit(root)
    return seen


def schema_reference() -> str:
    """Markdown reference of the scenario schema: a table per section (type, default, range) and
    the known KLT models."""
    lines = ["# Scenario file reference", ""]
    for model in models(Scenario):
        summary = " ".join((model.__doc__ or "").strip().split("\n\n")[0].split())
        lines += [f"## {model.__name__}", "", summary, ""]
        lines += ["| field | type | default | range | meaning |", "|---|---|---|---|---|"]
        for name, info in model.model_fields.items():
            lines.append(
                f"| `{name}` | {_type_name(info.annotation)} | {_default_text(info)} | "
                f"{_field_range(info)} | {info.description or ''} |"
            )
        lines.append("")
    lines += [
        "## KLT models",
        "",
        "| model | outer L × W × H (m) | inner L × W (m) |",
        "|---|---|---|",
    ]
    for name, size in KLT_MODELS.items():
        outer = " × ".join(f"{v:g}" for v in size.outer_m)
        lines.append(f"| {name} | {outer} | {' × '.join(f'{v:g}' for v in size.inner_m)} |")
    return "\n".join(lines) + "\n"
