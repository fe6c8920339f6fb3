"""The highest content point per cell over a container's inner opening (box frame): where the
fingers of a grasp meet content, and what lies above a hidden stretch of hose."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from kittingbot.assets.containers import ContainerModel

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
B8 = NDArray[np.bool_]


@dataclass(frozen=True)
class HeightMap:
    """Highest content point per cell over the container's inner opening (box frame).

    ``z`` (nx, ny) float32 m, −inf where nothing was seen; cell (i, j) covers
    x ∈ x0 + [i, i + 1) ``cell``, y ∈ y0 + [j, j + 1) ``cell``.
    """

    z: F32
    x0: float
    y0: float
    cell: float

    def at(self, xy: F64) -> F32:
        """Heights (n,) at box-frame points (n, 2); −inf outside the map or where unseen."""
        i = np.floor((xy[:, 0] - self.x0) / self.cell).astype(np.int64)
        j = np.floor((xy[:, 1] - self.y0) / self.cell).astype(np.int64)
        ok = (i >= 0) & (i < self.z.shape[0]) & (j >= 0) & (j < self.z.shape[1])
        out = np.full(len(xy), -np.inf, np.float32)
        out[ok] = self.z[i[ok], j[ok]]
        return out


@njit(cache=True)
def _height_kernel(P: F32, content: B8, x0: float, y0: float, cell: float, z: F32) -> None:
    h, w = content.shape
    nx, ny = z.shape
    for v in range(h):
        for u in range(w):
            if not content[v, u]:
                continue
            i = int((P[v, u, 0] - x0) / cell)
            j = int((P[v, u, 1] - y0) / cell)
            if 0 <= i < nx and 0 <= j < ny and P[v, u, 2] > z[i, j]:
                z[i, j] = P[v, u, 2]


def height_map(P: F32, content: B8, container: ContainerModel, cell: float) -> HeightMap:
    """Height map of the content points ``P`` (h, w, 3, box frame) flagged in ``content``."""
    x0, y0 = -container.inner_length / 2, -container.inner_width / 2
    nx = int(np.ceil(container.inner_length / cell))
    ny = int(np.ceil(container.inner_width / cell))
    z = np.full((nx, ny), -np.inf, np.float32)
    _height_kernel(P, content, x0, y0, cell, z)
    return HeightMap(z, x0, y0, cell)
