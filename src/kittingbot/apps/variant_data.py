"""The variant recognizer's data sets rendered on the twin: seeded views of a part hanging in the
gripper (``sim/variant_renders.py``), cropped by the robot's own code
(``perception/variants/crop.py``), over spawned processes.

Samples are drawn from independent streams per shape kind
(:func:`~kittingbot.perception.variants.data.view_rng`). Known classes: ``es1``, ``es2``.
Outliers: the pipe and brackets that are neither support. Training and validation draw theirs
(each its own pool) from :func:`~kittingbot.sim.outlier_shapes.exposure_specs` (mutants of
ES1/ES2, support-like "kin" brackets, cut supports and procedural plates, L/T/U/Z profiles,
blocks, rings, tubes and CSG unions); the benchmark's unknown brackets come from another
generator (``bench/recognition_suite.py``), that no training or validation pool uses — the benchmark
measures the rejection of brackets the network was not shown.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from rich.console import Console

from kittingbot.assets.parts.cad import SupportSpec
from kittingbot.perception.variants.crop import CropParams, crop_at_tcp
from kittingbot.perception.variants.data import LABEL_UNKNOWN, Purpose, VariantDataset, view_rng
from kittingbot.perception.variants.shape import N_FEATURES, ShapeParams, measure_part
from kittingbot.sim.outlier_shapes import OutlierShape, exposure_specs, family
from kittingbot.sim.variant_renders import (
    FIELD_M,
    WIDE_FIELD_M,
    WIDE_WINDOW_PX,
    WINDOW_PX,
    VariantScene,
    VariantView,
    sample_view,
)

CLASSES = ("es1", "es2")
"""The known variants, in output order."""
OUTLIER_FRACTIONS = {"pipe": 0.1, "bracket": 1.0}
"""Outlier samples of each stream in the training and validation sets per known sample: the
engine pipe and brackets of the data set's pool."""
EXPOSURE_POOL = 1000
"""Outlier-exposure shapes of the training and of the validation set
(:func:`~kittingbot.sim.outlier_shapes.exposure_specs`, another generator than the
benchmark's)."""
CHUNK = 200
"""Views per worker task."""
WORKERS = 2
"""Rendering processes (the machine has 2 cores)."""

_STREAMS = {"es1": 0, "es2": 1, "pipe": 2, "bracket": 3}
_POOL_STREAM = {Purpose.TRAIN: 7, Purpose.VALIDATION: 8, Purpose.BENCHMARK: 9}
_scene_cache: dict[tuple[str, int, int, int], VariantScene] = {}


Pool = Callable[[int, int], tuple[SupportSpec | OutlierShape, ...]]
"""The outlier brackets of a data set from its (seed, purpose): a module-level function (the
render workers are spawned processes and get it by name)."""


def pool_rng(seed: int, purpose: int) -> np.random.Generator:
    """The stream an outlier pool of a data set is drawn from."""
    return np.random.default_rng([seed, _POOL_STREAM[purpose]])


def exposure_pool(seed: int, purpose: int) -> tuple[SupportSpec | OutlierShape, ...]:
    """The outlier-exposure shapes of a training or validation set (each its own draw)."""
    return exposure_specs(EXPOSURE_POOL, pool_rng(seed, purpose))


@dataclass(frozen=True)
class RenderJob:
    """Views ``start`` … ``start + count − 1`` of ``kind`` for ``purpose`` under ``seed``;
    with ``measure`` rendered over :data:`~kittingbot.sim.variant_renders.WIDE_FIELD_M` and
    measured by the size check (``shape_params``)."""

    kind: str
    seed: int
    purpose: int
    start: int
    count: int
    crop: CropParams
    measure: bool = False
    shape_params: ShapeParams = field(default_factory=ShapeParams)
    pool: Pool = exposure_pool


def _scene(pool: Pool, seed: int, purpose: int, window_px: int = WINDOW_PX) -> VariantScene:
    """The render scene of a data set (its bracket pool), built once per process."""
    key = (f"{pool.__module__}.{pool.__qualname__}", seed, purpose, window_px)
    if key not in _scene_cache:
        _scene_cache[key] = VariantScene(pool(seed, purpose), window_px)
    return _scene_cache[key]


def render_view(job: RenderJob, k: int) -> tuple[str, VariantView]:
    """View ``job.start + k`` of ``job``: the shape rendered and the view."""
    scene = _scene(job.pool, job.seed, job.purpose, WIDE_WINDOW_PX if job.measure else WINDOW_PX)
    codes = sorted(scene.distractors)
    rng = view_rng(job.seed, job.purpose, _STREAMS[job.kind], job.start + k)
    shape = codes[int(rng.integers(len(codes)))] if job.kind == "bracket" else job.kind
    field_m = WIDE_FIELD_M if job.measure else FIELD_M
    return shape, scene.render(sample_view(shape, rng, scene.distractors), rng, field_m=field_m)


def render_job(job: RenderJob) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Render and crop one job: images (count, 64, 64) float16, kinds (count,), ok (count,),
    size measurements (count, 7) float32 (NaN without ``job.measure``)."""
    n = job.crop.size_px
    images = np.empty((job.count, n, n), np.float16)
    shapes = np.full((job.count, N_FEATURES), np.nan, np.float32)
    kinds, ok = [], np.empty(job.count, bool)
    for k in range(job.count):
        shape, view = render_view(job, k)
        crop = crop_at_tcp(view.frame, view.T_world_tcp, job.crop)
        images[k], ok[k] = crop.image, crop.ok
        if job.measure:
            shapes[k] = measure_part(view.frame, view.T_world_tcp, job.shape_params).vector()
        kinds.append(shape)
    return images, np.array(kinds), ok, shapes


def render_dataset(
    counts: dict[str, int],
    seed: int,
    purpose: int,
    crop: CropParams | None = None,
    workers: int = WORKERS,
    console: Console | None = None,
    shape_params: ShapeParams | None = None,
    pool: Pool = exposure_pool,
) -> tuple[VariantDataset, int]:
    """Render ``counts[kind]`` views per kind ("es1", "es2", "pipe", "bracket") over ``workers``
    spawned processes (1: in this process); with ``shape_params`` the views are rendered wide
    and measured by the size check; outlier brackets from ``pool``. Returns the data set and the
    number of failed crops (kept, all far)."""
    crop = crop or CropParams()
    measure = shape_params is not None
    sp = shape_params or ShapeParams()
    jobs = [
        RenderJob(kind, seed, purpose, s, min(CHUNK, n - s), crop, measure, sp, pool)
        for kind, n in counts.items()
        for s in range(0, n, CHUNK)
    ]
    if workers > 1 and len(jobs) > 1:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=ctx) as executor:
            results = list(executor.map(render_job, jobs))
    else:
        results = [render_job(j) for j in jobs]
    labels = []
    for job, (_, kinds, _, _) in zip(jobs, results, strict=True):
        lab = CLASSES.index(job.kind) if job.kind in CLASSES else LABEL_UNKNOWN
        labels.append(np.full(len(kinds), lab, np.int32))
    ds = VariantDataset(
        np.concatenate([r[0] for r in results])[..., None],
        np.concatenate(labels),
        np.concatenate([r[1] for r in results]),
        np.concatenate([r[3] for r in results]),
    )
    failed = int(sum((~r[2]).sum() for r in results))
    if console is not None:
        console.print(f"rendered {len(ds)} views ({failed} without a usable crop)")
    return ds, failed


def dataset_counts(per_variant: int) -> dict[str, int]:
    """Views per kind of a data set with ``per_variant`` views of each known variant."""
    n_known = per_variant * len(CLASSES)
    outliers = {k: round(f * n_known) for k, f in OUTLIER_FRACTIONS.items()}
    return {**dict.fromkeys(CLASSES, per_variant), **outliers}


def pool_families(pool: tuple[SupportSpec | OutlierShape, ...]) -> dict[str, int]:
    """Shapes per family in an outlier pool."""
    names = [family(s) for s in pool]
    return {f: names.count(f) for f in sorted(set(names))}
