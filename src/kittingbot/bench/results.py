"""Benchmark result records: suite, size, seed, metrics, and the environment that produced them."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kittingbot.core.environment import environment


def summary(values: list[float] | np.ndarray) -> dict[str, float]:
    """median, p95, max and count of a sample."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"median": float("nan"), "p95": float("nan"), "max": float("nan"), "n": 0}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
        "n": int(v.size),
    }


@dataclass
class SuiteResult:
    """One suite run: ``metrics`` holds flat named numbers; ``details`` anything else."""

    suite: str
    n: int
    seed: int
    metrics: dict[str, float | int] = field(default_factory=dict)
    details: dict[str, object] = field(default_factory=dict)
    environment: dict[str, object] = field(default_factory=environment)

    def to_json(self) -> str:
        """The JSON document ``{"suite", "n", "seed", "metrics", "details", "environment"}``."""
        return json.dumps(
            {
                "suite": self.suite,
                "n": self.n,
                "seed": self.seed,
                "metrics": self.metrics,
                "details": self.details,
                "environment": self.environment,
            },
            indent=2,
        )

    def write(self, path: Path) -> None:
        """Write :meth:`to_json` to ``path``."""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.to_json())
