"""Datasets of recognizer crops: the record, seeded per-sample generators, shuffled batches.

The renders themselves come from the twin (``kittingbot.sim.variant_renders``, MuJoCo) and are
assembled by ``kittingbot.apps.variant_data``; this module stays numpy-only.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from kittingbot.perception.variants.model import INPUT_SHAPE
from kittingbot.perception.variants.shape import N_FEATURES

LABEL_UNKNOWN = -1
"""Label of an outlier sample (a part that is none of the classes)."""


class Purpose:
    """Seed streams of the three data sets (train, calibration/validation, benchmark)."""

    TRAIN = 0
    VALIDATION = 1
    BENCHMARK = 2


def view_rng(seed: int, purpose: int, stream: int, index: int) -> np.random.Generator:
    """The generator of sample ``index`` of ``stream`` (one per shape kind) for ``purpose``:
    independent of how samples are split over processes, so a data set is reproducible."""
    return np.random.default_rng([seed, purpose, stream, index])


@dataclass(frozen=True)
class VariantDataset:
    """Crops with labels. ``images`` (n, 64, 64, 1) float16 normalized depth; ``labels`` (n,)
    int32 class index or ``LABEL_UNKNOWN``; ``kinds`` (n,) the rendered shape of each sample
    ("es1", "es2", "pipe", "d<k>" for a distractor bracket); ``shapes`` (n, 7) float32 the size
    check's measurement of each view (``shape.PartShape.vector``; NaN where not measured —
    None: all NaN)."""

    images: NDArray[np.float16]
    labels: NDArray[np.int32]
    kinds: NDArray[np.str_]
    shapes: NDArray[np.float32] | None = None

    def __post_init__(self) -> None:
        n = self.labels.shape[0]
        if self.shapes is None:
            object.__setattr__(self, "shapes", np.full((n, N_FEATURES), np.nan, np.float32))
        assert self.shapes is not None
        if (
            self.images.shape != (n, *INPUT_SHAPE)
            or self.kinds.shape != (n,)
            or self.shapes.shape != (n, N_FEATURES)
        ):
            raise ValueError(
                f"images {self.images.shape}, labels {self.labels.shape}, kinds "
                f"{self.kinds.shape}, shapes {self.shapes.shape} do not describe one set of "
                "(n, 64, 64, 1) crops"
            )

    @property
    def shape_features(self) -> NDArray[np.float32]:
        """``shapes`` (n, 7), never None."""
        assert self.shapes is not None
        return self.shapes

    def __len__(self) -> int:
        return int(self.labels.shape[0])

    def subset(self, idx: NDArray[np.int_]) -> VariantDataset:
        """The samples at ``idx``."""
        return VariantDataset(
            self.images[idx], self.labels[idx], self.kinds[idx], self.shape_features[idx]
        )

    @staticmethod
    def concat(parts: list[VariantDataset]) -> VariantDataset:
        """All samples of ``parts`` in order."""
        return VariantDataset(
            np.concatenate([p.images for p in parts]),
            np.concatenate([p.labels for p in parts]).astype(np.int32),
            np.concatenate([p.kinds for p in parts]),
            np.concatenate([p.shape_features for p in parts]),
        )

    def save(self, path: Path) -> None:
        """Write a compressed ``.npz``."""
        np.savez_compressed(
            path,
            images=self.images,
            labels=self.labels,
            kinds=self.kinds,
            shapes=self.shape_features,
        )

    @staticmethod
    def load(path: Path) -> VariantDataset:
        """Read a data set written by :meth:`save`."""
        with np.load(path) as f:
            shapes = f.get("shapes", None)
            return VariantDataset(f["images"], f["labels"], f["kinds"], shapes)


def batches(
    ds: VariantDataset, batch_size: int, rng: np.random.Generator
) -> Iterator[tuple[NDArray[np.float32], NDArray[np.int32]]]:
    """One shuffled epoch of full batches: images (b, 64, 64, 1) float32, labels (b,) int32."""
    order = rng.permutation(len(ds))
    for k in range(len(ds) // batch_size):
        idx = np.sort(order[k * batch_size : (k + 1) * batch_size])
        yield ds.images[idx].astype(np.float32), ds.labels[idx]


__all__ = ["LABEL_UNKNOWN", "Purpose", "VariantDataset", "batches", "view_rng"]
