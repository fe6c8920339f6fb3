"""Rewrites the result tables of ``benchmarks/README.md`` from the suites' JSON files.

Each suite's table sits between ``<!-- results:SUITE -->`` and ``<!-- /results:SUITE -->``
(or, for several runs of one suite, markers named after the JSON file's stem, e.g.
``results:planning_n1000_seed1``); the text around it (what the suite measures, targets,
discussion) is left alone. Metrics named ``GROUP/PLANNER_METRIC`` (per scene, per split) are
drawn as one row per group and planner.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

from kittingbot.core.errors import InputError


def table(result: dict[str, object]) -> str:
    """A Markdown table of one suite's metrics, with the run's size, seed and machine."""
    metrics = result.get("metrics")
    env = result.get("environment")
    if not isinstance(metrics, dict) or not isinstance(env, dict):
        raise InputError("benchmark JSON lacks 'metrics' or 'environment'")
    lines = _grouped(metrics) if any("/" in k for k in metrics) else _flat(metrics)
    versions = env.get("versions", {})
    mujoco = versions.get("mujoco", "?") if isinstance(versions, dict) else "?"
    details = result.get("details")
    jobs = details.get("jobs", 1) if isinstance(details, dict) else 1
    cores = "one core pinned" if jobs == 1 else f"{jobs} processes on every core"
    lines.append("")
    lines.append(
        f"n = {result.get('n')}, seed = {result.get('seed')}; {env.get('cpu')}, "
        f"{env.get('cores')} cores, {cores}; Python {env.get('python')}, "
        f"MuJoCo {mujoco}; git {env.get('git_revision')}."
    )
    return "\n".join(lines)


def _text(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _flat(metrics: dict[str, object]) -> list[str]:
    lines = ["| metric | value |", "|---|---|"]
    lines += [f"| `{key}` | {_text(value)} |" for key, value in metrics.items()]
    return lines


def _grouped(metrics: dict[str, object]) -> list[str]:
    """Rows (group, planner) × metric columns for keys ``[GROUP/]PLANNER_METRIC`` (no group:
    ``all``); keys without a planner prefix of the rows go to a flat table below."""
    rows: dict[tuple[str, str], dict[str, object]] = {}
    planners = {k.split("/")[-1].split("_")[0] for k in metrics if "/" in k}
    rest: dict[str, object] = {}
    for key, value in metrics.items():
        group, _, name = key.rpartition("/")
        planner, _, metric = name.partition("_")
        if planner in planners and metric:
            rows.setdefault((group or "all", planner), {})[metric] = value
        else:
            rest[key] = value
    cols = list(dict.fromkeys(c for r in rows.values() for c in r))
    lines = ["| scene | planner | " + " | ".join(f"`{c}`" for c in cols) + " |",
             "|---|---|" + "---|" * len(cols)]  # fmt: skip
    for (group, planner), r in rows.items():
        cells = " | ".join(_text(r.get(c, "")) for c in cols)
        lines.append(f"| {group} | {planner} | {cells} |")
    if rest:
        lines += ["", *_flat(rest)]
    return lines


def _replacer(body: str) -> Callable[[re.Match[str]], str]:
    def sub(m: re.Match[str]) -> str:
        return f"{m.group(1)}\n{body}\n{m.group(2)}"

    return sub


def update_readme(readme: Path, results_dir: Path) -> list[str]:
    """Replace every marked table whose JSON exists in ``results_dir``; returns the suites."""
    text = readme.read_text()
    done = []
    for path in sorted(results_dir.glob("*.json")):
        result = json.loads(path.read_text())
        for suite in (path.stem, str(result.get("suite", path.stem))):
            key = re.escape(suite)
            pattern = re.compile(
                rf"(<!-- results:{key} -->)\n.*?\n?(<!-- /results:{key} -->)", re.S
            )
            if pattern.search(text):
                text = pattern.sub(_replacer(table(result)), text)
                done.append(suite)
                break
    readme.write_text(text)
    return done
