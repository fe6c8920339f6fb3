"""Training of the variant recognizer (``kittingbot train-recognizer``): render the training and
validation sets on the twin (:mod:`kittingbot.sim.variant_dataset`; the validation views over
the wide field, measured by the size check of ``perception/variants/shape.py``), train,
calibrate the "unknown" thresholds (class probability, feature distance and the size gate's
ranges) on the validation set, and write weights + metadata (metrics, times)."""

from __future__ import annotations

import os
import resource
import time
from dataclasses import asdict
from importlib import metadata as importlib_metadata
from pathlib import Path

from rich.console import Console

from kittingbot.apps.variant_data import (
    CLASSES,
    WORKERS,
    dataset_counts,
    exposure_pool,
    pool_families,
    render_dataset,
)
from kittingbot.core.environment import environment
from kittingbot.perception.variants.crop import CropParams
from kittingbot.perception.variants.data import Purpose
from kittingbot.perception.variants.shape import ShapeParams
from kittingbot.perception.variants.train import TrainConfig, config_dict, save_weights, train

VALIDATION_PER_VARIANT = 2000
"""Validation (threshold calibration) views per known variant."""


def _cpu_seconds() -> float:
    """CPU time (s, user + system) of this process and its finished children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def train_recognizer(
    samples_per_variant: int,
    seed: int,
    out_dir: Path,
    console: Console,
    config: TrainConfig | None = None,
    validation_per_variant: int = VALIDATION_PER_VARIANT,
) -> Path:
    """Render, train, calibrate; write ``recognizer.msgpack`` + ``metadata.json`` to
    ``out_dir``. Returns the weights path."""
    config = config or TrainConfig()
    crop = CropParams()
    load_start = os.getloadavg()
    t0, cpu0 = time.perf_counter(), _cpu_seconds()
    train_ds, train_failed = render_dataset(
        dataset_counts(samples_per_variant), seed, Purpose.TRAIN, crop, console=console
    )
    shape_params = ShapeParams()
    val_ds, val_failed = render_dataset(
        dataset_counts(validation_per_variant),
        seed,
        Purpose.VALIDATION,
        crop,
        console=console,
        shape_params=shape_params,
    )
    render_s, render_cpu = time.perf_counter() - t0, _cpu_seconds() - cpu0
    console.print(f"rendering took {render_s:.1f} s ({render_cpu:.1f} s CPU)")
    cpu1 = _cpu_seconds()
    result = train(train_ds, val_ds, config, seed, log=console.print)
    train_cpu = _cpu_seconds() - cpu1
    console.print(
        f"training took {result.train_seconds:.1f} s; threshold {result.threshold:.4f}; "
        f"validation {result.metrics}"
    )
    env = environment()
    meta = {
        "classes": list(CLASSES),
        "threshold": result.threshold,
        "distance_threshold": result.distance_threshold,
        "ood": result.ood.to_json(),
        **({"size_gate": result.size_gate.to_json()} if result.size_gate else {}),
        "shape_params": asdict(shape_params),
        "net": config_dict(config)["net"],
        "train_config": config_dict(config),
        "crop": {
            "window_m": crop.window_m,
            "depth_range_m": crop.depth_range_m,
            "size_px": crop.size_px,
            "min_valid": crop.min_valid,
        },
        "samples_per_variant": samples_per_variant,
        "train_counts": dataset_counts(samples_per_variant),
        "validation_counts": dataset_counts(validation_per_variant),
        "failed_crops": {"train": train_failed, "validation": val_failed},
        "exposure_pool": pool_families(exposure_pool(seed, Purpose.TRAIN)),
        "seed": seed,
        "render_seconds": render_s,
        "train_seconds": result.train_seconds,
        "total_seconds": time.perf_counter() - t0,
        "cpu_seconds": {"render": render_cpu, "train": train_cpu},
        "load_average": {"start": load_start[0], "end": os.getloadavg()[0]},
        "validation": result.metrics,
        "history": result.history,
        "machine": {"cpu": env["cpu"], "cores": env["cores"], "workers": WORKERS},
        "versions": {
            p: importlib_metadata.version(p) for p in ("jax", "flax", "optax", "mujoco", "numpy")
        },
        "git_revision": env["git_revision"],
    }
    path = save_weights(out_dir, result.params, meta)
    console.print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return path
