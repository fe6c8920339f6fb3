"""Analytic shapes (sphere, capsule, box, cylinder, halfspace): the record and signed distances.

Robot static shapes, known world obstacles and problem-file collision objects are all
:class:`Primitives`; :func:`primitive_sdf` is the numba kernel every collision query uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

PRIM_SPHERE = 0
PRIM_CAPSULE = 1
PRIM_BOX = 2
PRIM_CYLINDER = 3
PRIM_HALFSPACE = 4
PRIM_CODES = {
    "sphere": PRIM_SPHERE,
    "capsule": PRIM_CAPSULE,
    "box": PRIM_BOX,
    "cylinder": PRIM_CYLINDER,
    "plane": PRIM_HALFSPACE,
}
"""MJCF geom type → primitive code."""


@dataclass(frozen=True)
class Primitives:
    """Analytic shapes (P of them) in one frame.

    kind (P,) int codes ``PRIM_*``; ``T_frame_prim`` (P, 4, 4) their poses; size (P, 3): sphere
    (r, 0, 0), capsule and cylinder (r, half-length along local z, 0), box half-extents, halfspace
    (unused; the solid side is local z < 0). ``names`` (P,) identify them.
    """

    kind: I64
    T_frame_prim: F64
    size: F64
    names: tuple[str, ...]

    @staticmethod
    def empty() -> Primitives:
        """No primitives."""
        return Primitives(np.zeros(0, np.int64), np.zeros((0, 4, 4)), np.zeros((0, 3)), ())

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def concat(self, other: Primitives) -> Primitives:
        """Both sets in one (they must be in the same frame)."""
        return Primitives(
            np.concatenate([self.kind, other.kind]),
            np.concatenate([self.T_frame_prim, other.T_frame_prim]),
            np.concatenate([self.size, other.size]),
            self.names + other.names,
        )

    def transformed(self, T_new_frame: F64) -> Primitives:
        """The same shapes expressed in another frame."""
        return Primitives(
            self.kind.copy(), T_new_frame @ self.T_frame_prim, self.size.copy(), self.names
        )


@nb.njit(cache=True)
def primitive_sdf(kind, T_prim_world, size, x, y, z):  # pragma: no cover
    """Signed distance (m) from a world point to a primitive given its inverse pose (4, 4)."""
    px = (
        T_prim_world[0, 0] * x
        + T_prim_world[0, 1] * y
        + T_prim_world[0, 2] * z
        + T_prim_world[0, 3]
    )
    py = (
        T_prim_world[1, 0] * x
        + T_prim_world[1, 1] * y
        + T_prim_world[1, 2] * z
        + T_prim_world[1, 3]
    )
    pz = (
        T_prim_world[2, 0] * x
        + T_prim_world[2, 1] * y
        + T_prim_world[2, 2] * z
        + T_prim_world[2, 3]
    )
    if kind == PRIM_SPHERE:
        return np.sqrt(px * px + py * py + pz * pz) - size[0]
    if kind == PRIM_CAPSULE:
        zc = min(max(pz, -size[1]), size[1])
        dz = pz - zc
        return np.sqrt(px * px + py * py + dz * dz) - size[0]
    if kind == PRIM_BOX:
        qx = abs(px) - size[0]
        qy = abs(py) - size[1]
        qz = abs(pz) - size[2]
        ox = max(qx, 0.0)
        oy = max(qy, 0.0)
        oz = max(qz, 0.0)
        return np.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)
    if kind == PRIM_CYLINDER:
        dr = np.sqrt(px * px + py * py) - size[0]
        dz = abs(pz) - size[1]
        a = max(dr, 0.0)
        b = max(dz, 0.0)
        return min(max(dr, dz), 0.0) + np.sqrt(a * a + b * b)
    return pz  # halfspace: solid below local z = 0


@nb.njit(cache=True)
def _prim_dist_kernel(pkind, pT, psize, pts, out):  # pragma: no cover
    for m in range(pts.shape[0]):
        for p in range(pkind.shape[0]):
            out[m, p] = primitive_sdf(pkind[p], pT[p], psize[p], pts[m, 0], pts[m, 1], pts[m, 2])


def primitive_distances(prims: Primitives, points: F64) -> F64:
    """Signed distances (m, P) in m from points (m, 3) to each primitive (same frame)."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    T_inv = np.array([np.linalg.inv(T) for T in prims.T_frame_prim]).reshape(-1, 4, 4)
    out = np.empty((pts.shape[0], len(prims)))
    _prim_dist_kernel(
        np.ascontiguousarray(prims.kind, dtype=np.int64),
        T_inv,
        np.ascontiguousarray(prims.size),
        pts,
        out,
    )
    return out
