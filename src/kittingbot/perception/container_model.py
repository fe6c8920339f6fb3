"""The container model as perception sees it: the rim of an :class:`~kittingbot.assets.containers.
ContainerModel` (paper §4.1).

The model itself (outer and inner length and width, height; the KLT sizes built in) is
:class:`kittingbot.assets.containers.ContainerModel`, the one source of container dimensions. Its
frame sits at the centre of the rim's top face, x along the length, z up (docs/twin.md). The rim
is two concentric rectangles at z = 0: the outer one (outer length × outer width) and the inner
one (inner length × inner width). The functions here derive what the detector needs from it: rim
edges, the spacings of parallel rim edges, the edge-length bounds, and the registration cloud
(points on both rim rectangles, sampled once per model and kept with its KD-tree in a
:class:`ModelCloud`; :func:`model_cloud` caches it).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from kittingbot.assets.containers import FLOOR_THICKNESS, ContainerModel
from kittingbot.core.errors import InputError

F64 = NDArray[np.float64]


def from_wall(name: str, length: float, width: float, height: float, wall: float) -> ContainerModel:
    """A container from outer length, width, height and one wall thickness (all m).

    The floor is :data:`~kittingbot.assets.containers.FLOOR_THICKNESS` thick, or half the height
    for boxes lower than twice that. InputError names a size that makes no box.
    """
    v = (length, width, height, wall)
    if not all(np.isfinite(x) and x > 0 for x in v):
        raise InputError(f"container {name!r}: sizes must be positive numbers, got {v}")
    return ContainerModel(
        name,
        length,
        width,
        length - 2 * wall,
        width - 2 * wall,
        height,
        floor_thickness=min(FLOOR_THICKNESS, height / 2),
    )


def shortest_rim_edge(model: ContainerModel) -> float:
    """Length (m) of the shortest rim edge (the shorter inner side)."""
    return min(model.inner_length, model.inner_width)


def longest_rim_edge(model: ContainerModel) -> float:
    """Length (m) of the longest rim edge (the longer outer side)."""
    return max(model.outer_length, model.outer_width)


def rim_edges(model: ContainerModel) -> F64:
    """Rim edges (8, 2, 3) in the box frame (m): outer rectangle first, then inner, each
    counter-clockwise from (+x, +y)."""
    out = []
    for hx, hy in (
        (model.outer_length / 2, model.outer_width / 2),
        (model.inner_length / 2, model.inner_width / 2),
    ):
        c = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
        out += [[c[i], c[(i + 1) % 4]] for i in range(4)]
    return np.array(out)


def rim_half_sizes(model: ContainerModel) -> F64:
    """Half length and half width (m) of the outer and of the inner rim rectangle, (2, 2)."""
    return np.array(
        [
            [model.outer_length / 2, model.outer_width / 2],
            [model.inner_length / 2, model.inner_width / 2],
        ]
    )


def rim_spacings_x(model: ContainerModel) -> tuple[float, float, float]:
    """Distances (m) between the two rim edges along y that face each other across x:
    outer–outer, inner–inner, outer–inner."""
    return (model.outer_length, model.inner_length, (model.outer_length + model.inner_length) / 2)


def rim_spacings_y(model: ContainerModel) -> tuple[float, float, float]:
    """Distances (m) between the two rim edges along x that face each other across y:
    outer–outer, inner–inner, outer–inner."""
    return (model.outer_width, model.inner_width, (model.outer_width + model.inner_width) / 2)


@dataclass(frozen=True)
class ModelCloud:
    """Points (n, 3) in m in the box frame sampled on the rim edges, and their KD-tree; the first
    ``n_outer`` points lie on the outer rectangle, the rest on the inner one."""

    model: ContainerModel
    points_box: F64
    tree: cKDTree
    n_outer: int


@lru_cache(maxsize=64)
def model_cloud(model: ContainerModel, spacing: float) -> ModelCloud:
    """Rim points every ``spacing`` m along the rim edges (sampled once per model and spacing)."""
    pts = []
    n_outer = 0
    for k, (a, b) in enumerate(rim_edges(model)):
        n = max(int(np.ceil(np.linalg.norm(b - a) / spacing)), 1)
        s = (np.arange(n) + 0.5) / n
        pts.append(a + s[:, None] * (b - a))
        n_outer += n if k < 4 else 0
    p = np.concatenate(pts)
    p.setflags(write=False)
    return ModelCloud(model=model, points_box=p, tree=cKDTree(p), n_outer=n_outer)
