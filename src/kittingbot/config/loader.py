"""Scenario files: a built-in scenario by name or a file by path → a validated
:class:`~kittingbot.config.schema.Scenario`, or a one-line InputError naming file, line and field
(:mod:`kittingbot.config.yaml_io`); dumping a scenario and dotted overrides."""

from __future__ import annotations

import re
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from kittingbot.config.schema import Scenario
from kittingbot.config.yaml_io import (
    Path_,
    dotted,
    input_error,
    parse_model,
    parse_yaml,
    read_text,
)
from kittingbot.core.errors import InputError

_BUILTIN_PACKAGE = "kittingbot.config"
_BUILTIN_DIR = "scenarios"


def parse_scenario(text: str, source: str = "<scenario>") -> Scenario:
    """Validated scenario from YAML ``text``; ``source`` names it in error messages."""
    return parse_model(Scenario, text, source, "a scenario")


def list_builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package, sorted."""
    folder = resources.files(_BUILTIN_PACKAGE) / _BUILTIN_DIR
    return sorted(
        entry.name.removesuffix(".yaml")
        for entry in folder.iterdir()
        if entry.name.endswith(".yaml")
    )


def _is_path(name_or_path: str | Path) -> bool:
    if isinstance(name_or_path, Path):
        return True
    return "/" in name_or_path or "\\" in name_or_path or name_or_path.endswith((".yaml", ".yml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name (see :func:`list_builtin_scenarios`) or a scenario file by path.

    A string with a path separator or a ``.yaml``/``.yml`` suffix is a path; any other string is a
    built-in name.
    """
    if _is_path(name_or_path):
        return parse_scenario(read_text(Path(name_or_path), "scenario file"), str(name_or_path))
    name = str(name_or_path)
    builtin = list_builtin_scenarios()
    if name not in builtin:
        raise InputError(
            f"unknown scenario '{name}' (built-in: {', '.join(builtin)}; or give a path to a "
            f".yaml file)"
        )
    entry = resources.files(_BUILTIN_PACKAGE) / _BUILTIN_DIR / f"{name}.yaml"
    return parse_scenario(entry.read_text(encoding="utf-8"), f"{name}.yaml")


class _Dumper(yaml.SafeDumper):
    """SafeDumper writing lists without mappings inside in flow style (``[1.2, 0.8, 0.78]``)."""


def _has_mapping(value: object) -> bool:
    return isinstance(value, dict) or (
        isinstance(value, list) and any(_has_mapping(v) for v in value)
    )


def _represent_list(dumper: yaml.SafeDumper, value: list[Any]) -> yaml.Node:
    return dumper.represent_sequence(
        "tag:yaml.org,2002:seq", value, flow_style=not _has_mapping(value)
    )


_Dumper.add_representer(list, _represent_list)


def dump_scenario(scenario: Scenario) -> str:
    """YAML text of a scenario; :func:`parse_scenario` of it gives an equal scenario."""
    data = scenario.model_dump(mode="json", exclude_none=True)
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=100)


_KEY = r"[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])*"
_OVERRIDE = re.compile(rf"^(?P<key>{_KEY}(?:\.{_KEY})*)=(?P<value>.*)$")


def _override_path(key: str) -> Path_:
    path: list[str | int] = []
    for part in key.split("."):
        name, *indices = re.split(r"\[(\d+)\]", part)
        path.append(name)
        path += [int(i) for i in indices if i != ""]
    return tuple(path)


def _container_of(data: Any, path: Path_, source: str) -> Any:
    """The dict or list in ``data`` that holds the last element of ``path``; creates missing
    mappings (an optional section left out), refuses list indices out of range."""
    target = data
    for depth, part in enumerate(path):
        here = dotted(path[: depth + 1])
        if isinstance(part, int):
            if not isinstance(target, list) or part >= len(target):
                raise InputError(f"{source}: '{here}' does not exist")
            if depth == len(path) - 1:
                return target
        elif not isinstance(target, dict):
            raise InputError(f"{source}: '{dotted(path[:depth])}' has no key '{part}'")
        elif depth == len(path) - 1:
            return target
        elif part not in target:
            target[part] = {}
        target = target[part]
    return target


def apply_overrides(scenario: Scenario, overrides: Sequence[str]) -> Scenario:
    """A new, validated scenario with dotted overrides applied in order.

    Each override is ``key.path=value`` with list indices in brackets and a YAML value, e.g.
    ``seed=7``, ``sim.timestep_s=0.001``, ``containers[0].part.count=4``, ``sensors.noise=false``.
    """
    data = scenario.model_dump(mode="json", exclude_none=True)
    result = scenario
    for text in overrides:
        source = f"override '{text}'"
        match = _OVERRIDE.match(text.strip())
        if match is None:
            raise InputError(f"{source}: expected key.path=value, e.g. sim.timestep_s=0.001")
        path = _override_path(match["key"])
        value = parse_yaml(match["value"], source)[0] if match["value"].strip() else None
        _container_of(data, path, source)[path[-1]] = value
        try:
            result = Scenario.model_validate(data)
        except ValidationError as e:
            raise input_error(Scenario, e, source, {}) from None
    return result
