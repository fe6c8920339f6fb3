"""Runs a named benchmark suite, prints its metrics and writes its JSON."""

from __future__ import annotations

import importlib
import inspect
import os
from collections.abc import Callable
from pathlib import Path

from rich.console import Console
from rich.table import Table

from kittingbot.bench.results import SuiteResult
from kittingbot.core.errors import InputError

SUITES = {
    "sim": "sim_suite",
    "grasp": "grasp_suite",
    "containers": "containers_suite",
    "segmentation": "segmentation_suite",
    "recognition": "recognition_suite",
    "planning": "planning_suite",
    "replanning": "replanning_suite",
    "navigation": "nav_suite",
    "mission": "mission_suite",
    "recording": "recording_suite",
}
"""Suite name → module of ``kittingbot.bench`` whose ``run(n, seed, console)`` runs it."""


def _suite(name: str) -> Callable[..., SuiteResult]:
    module = importlib.import_module(f"kittingbot.bench.{SUITES[name]}")
    run: Callable[..., SuiteResult] = module.run
    return run


def takes_jobs(name: str) -> bool:
    """Whether suite ``name`` can run its episodes in several processes (``run(…, jobs=J,
    partial_json=P)``)."""
    return "jobs" in inspect.signature(_suite(name)).parameters


def takes_replayable(name: str) -> bool:
    """Whether suite ``name`` can run replayable episodes (``run(…, replayable=True)``)."""
    return "replayable" in inspect.signature(_suite(name)).parameters


def pin_to_one_core() -> int | None:
    """Pin this process to one CPU (timings are per core); returns the core or None."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    return core


def run_suite(
    name: str,
    n: int | None,
    seed: int,
    json_path: Path | None,
    console: Console,
    jobs: int = 1,
    replayable: bool = False,
    options: dict[str, object] | None = None,
) -> int:
    """Run suite ``name`` pinned to one core (or its episodes over ``jobs`` processes free to
    use every core, where the suite can; it then writes the result so far to
    ``<json>.partial.json`` as it goes); ``replayable``: episodes their seed alone decides, where
    the suite can; ``options`` go to the suite's ``run`` (``planning``: ``robot``, ``srdf``,
    ``problems``, ``root``, ``tip`` run it on a robot and problem files); print the metrics
    table; write JSON if asked."""
    if jobs > 1 and not takes_jobs(name):
        raise InputError(f"option '--jobs': suite '{name}' runs in one process only")
    if replayable and not takes_replayable(name):
        raise InputError(f"option '--replayable': suite '{name}' has no replayable mode")
    pin_to_one_core()
    extra: dict[str, object] = {"replayable": True} if replayable else {}
    if options:
        extra.update(options)
    if takes_jobs(name):
        partial = json_path.with_suffix(".partial.json") if json_path is not None else None
        result = _suite(name)(n, seed, console, jobs=jobs, partial_json=partial, **extra)
    else:
        result = _suite(name)(n, seed, console, **extra)
    table = Table(title=f"bench {name} (n = {result.n}, seed = {result.seed})")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in result.metrics.items():
        table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    console.print(table)
    env = result.environment
    console.print(f"{env['cpu']}, {env['cores']} cores, git {env['git_revision']}")
    if json_path is not None:
        result.write(json_path)
        console.print(f"wrote {json_path}")
    return 0
