"""Suite ``recognition``: variant recognition on PTSS renders of the twin
(:mod:`kittingbot.sim.variant_dataset`) by the shipped weights.

:func:`run` (``kittingbot bench recognition``): ``n`` fresh views of each support, ``n / 2`` of
the pipe and ``n / 2`` of brackets from the benchmark's own generator, classified by the shipped
weights. Metrics: accuracy
(argmax over the supports), confusion (rows true es1/es2, columns predicted es1/es2/unknown),
unknown_recall (outliers flagged unknown; per kind too), false_unknown_rate (supports flagged
unknown), inference_ms_median (one ``recognize`` of a frame: crop, network, feature distance and
size check, after warm-up), size_flagged_outliers / size_flagged_known (the size gate's share
alone; the benchmark views are rendered over the wide field the size check needs),
train_seconds (from the shipped metadata: optimization and feature fit, wall;
``train_render_seconds`` and ``train_total_seconds`` add the rendering of the training data;
``train_cpu_seconds`` is the CPU time of both, which a loaded machine does not inflate).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
from rich.console import Console

from kittingbot.apps.variant_data import (
    CLASSES,
    WORKERS,
    RenderJob,
    pool_rng,
    render_dataset,
    render_view,
)
from kittingbot.assets.parts.cad import Hole, Rib, SupportSpec
from kittingbot.bench.results import SuiteResult, summary
from kittingbot.perception.variants.data import Purpose
from kittingbot.perception.variants.infer import UNKNOWN, WEIGHTS_DIR, VariantRecognizer
from kittingbot.perception.variants.train import METADATA_FILE
from kittingbot.sim.variant_renders import VariantView

BRACKET_POOL = 32
"""Unknown brackets of the benchmark (:func:`distractor_specs`; each bracket sample picks one)."""


def distractor_specs(n: int, rng: np.random.Generator) -> tuple[SupportSpec, ...]:
    """``n`` random bracket shapes that are neither ES1 nor ES2 (seeded).

    Plate 0.10–0.22 × 0.06–0.14 m, flange 0–0.08 m, 0–3 ribs, 0–5 holes; a shape whose plate is
    within 20 mm of the supports' and whose flange is within 10 mm of ES1's or ES2's is redrawn.
    """
    out: list[SupportSpec] = []
    while len(out) < n:
        L, H = rng.uniform(0.10, 0.22), rng.uniform(0.06, 0.14)
        fl = rng.uniform(0.0, 0.08)
        near = abs(L - 0.165) < 0.02 and abs(H - 0.10) < 0.02
        if near and min(abs(fl - 0.040), abs(fl - 0.055)) < 0.01:
            continue
        t = rng.uniform(0.005, 0.01)
        ribs = tuple(
            Rib(float(x), 0.008, max(0.6 * fl, 0.005), rng.uniform(0.015, 0.035))
            for x in np.sort(rng.uniform(-0.4 * L, 0.4 * L, size=int(rng.integers(0, 4))))
            if fl > 0.015
        )
        holes = []
        for _ in range(int(rng.integers(0, 6))):
            d = min(rng.uniform(0.008, 0.025), (H - 0.012) / 2 - 0.001)
            holes.append(
                Hole(
                    float(rng.uniform(-L / 2 + d, L / 2 - d)),
                    float(rng.uniform(d, H - 0.012 - d)),
                    float(d),
                )
            )
        k = len(out)
        out.append(
            SupportSpec(f"distractor {k}", f"d{k}", L, H, t, max(fl, 0.0), t, ribs, tuple(holes))
        )
    return tuple(out)


def distractor_pool(seed: int, purpose: int) -> tuple[SupportSpec, ...]:
    """The benchmark's unknown brackets: :data:`BRACKET_POOL` of :func:`distractor_specs`."""
    return distractor_specs(BRACKET_POOL, pool_rng(seed, purpose))


def _inference_ms(rec: VariantRecognizer, views: list[VariantView], reps: int = 200) -> list[float]:
    """Wall time (ms) of one :meth:`VariantRecognizer.recognize` (crop, network, feature
    distance and size check) on ``views`` in turn, after warm-up."""
    rec.recognize(views[0].frame, views[0].T_world_tcp)
    times = []
    for k in range(reps):
        v = views[k % len(views)]
        t = time.perf_counter()
        rec.recognize(v.frame, v.T_world_tcp)
        times.append(1e3 * (time.perf_counter() - t))
    return times


def run(n: int | None, seed: int, console: Console, weights_dir: Path = WEIGHTS_DIR) -> SuiteResult:
    """``n`` (default 2000) fresh views per support, ``n / 2`` pipes and ``n / 2`` new brackets,
    classified by the weights in ``weights_dir``."""
    n = n or 2000
    rec = VariantRecognizer.from_dir(weights_dir)
    meta = json.loads((weights_dir / METADATA_FILE).read_text())
    counts = {**dict.fromkeys(CLASSES, n), "pipe": n // 2, "bracket": n // 2}
    workers = min(WORKERS, len(os.sched_getaffinity(0))) if hasattr(os, "sched_getaffinity") else 1
    t0 = time.perf_counter()
    sp = rec.shape_params if rec.size_gate is not None else None
    ds, failed = render_dataset(
        counts, seed, Purpose.BENCHMARK, rec.crop_params, workers, console, sp, distractor_pool
    )
    render_s = time.perf_counter() - t0
    scored = [rec.scores(ds.images[i : i + 512]) for i in range(0, len(ds), 512)]
    probs = np.concatenate([s[0] for s in scored])[:, : len(CLASSES)]
    dist = np.concatenate([s[1] for s in scored])
    shapes = ds.shape_features if rec.size_gate is not None else [None] * len(ds)
    labels = [rec.label_of(p, d, f) for p, d, f in zip(probs, dist, shapes, strict=True)]
    sized = rec.size_gate.flags(ds.shape_features) if rec.size_gate else np.zeros(len(ds), bool)
    known = ds.labels >= 0
    columns = (*CLASSES, UNKNOWN)
    confusion = np.zeros((len(CLASSES), len(columns)), int)
    for y, lab in zip(ds.labels[known], np.array(labels)[known], strict=True):
        confusion[y, columns.index(lab)] += 1
    is_unknown = np.array([lab == UNKNOWN for lab in labels])
    argmax_ok = probs[known].argmax(1) == ds.labels[known]
    accepted = known & ~is_unknown
    job = RenderJob(
        "bracket", seed, Purpose.BENCHMARK, 0, 20, rec.crop_params, sp is not None,
        pool=distractor_pool,
    )  # fmt: skip
    ms = summary(_inference_ms(rec, [render_view(job, k)[1] for k in range(job.count)]))
    metrics: dict[str, float | int] = {
        "accuracy": float(argmax_ok.mean()),
        "accuracy_accepted": float((probs[accepted].argmax(1) == ds.labels[accepted]).mean()),
        "unknown_recall": float(is_unknown[~known].mean()),
        "unknown_recall_pipe": float(is_unknown[ds.kinds == "pipe"].mean()),
        "unknown_recall_bracket": float(is_unknown[~known & (ds.kinds != "pipe")].mean()),
        "false_unknown_rate": float(is_unknown[known].mean()),
        "inference_ms_median": ms["median"],
        "inference_ms_p95": ms["p95"],
        "train_seconds": float(meta["train_seconds"]),
        "train_render_seconds": float(meta["render_seconds"]),
        "train_total_seconds": float(meta["total_seconds"]),
        "train_cpu_seconds": float(sum(meta["cpu_seconds"].values())),
        "failed_crops": failed,
        "size_flagged_outliers": float(sized[~known].mean()),
        "size_flagged_known": float(sized[known].mean()),
    }
    for c, name in enumerate(CLASSES):
        for k, col in enumerate(columns):
            metrics[f"confusion_{name}_as_{col}"] = int(confusion[c, k])
    details: dict[str, object] = {
        "confusion": {
            "rows": list(CLASSES),
            "columns": list(columns),
            "counts": confusion.tolist(),
        },
        "threshold": rec.threshold,
        "distance_threshold": rec.distance_threshold,
        "size_gate": rec.size_gate.to_json() if rec.size_gate else None,
        "counts": counts,
        "render_seconds": render_s,
        "render_workers": workers,
        "weights": {
            k: meta[k]
            for k in (
                "samples_per_variant",
                "seed",
                "render_seconds",
                "train_seconds",
                "cpu_seconds",
                "load_average",
                "validation",
            )
        },
    }
    console.print(
        f"recognition: accuracy {metrics['accuracy']:.4f}, unknown recall "
        f"{metrics['unknown_recall']:.3f}, false unknown {metrics['false_unknown_rate']:.4f}"
    )
    return SuiteResult("recognition", n, seed, metrics, details)
