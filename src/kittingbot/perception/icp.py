"""Point-to-point ICP (Besl & McKay) with a KD-tree on the target and a shrinking match radius.

Each iteration matches every source point to its nearest target point, keeps pairs closer than
the current radius (linearly shrinking from ``max_dist[0]`` to ``max_dist[1]``), and solves the
best rigid transform of the matched pairs in closed form (Kabsch / Umeyama without scale).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.spatial import cKDTree

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class IcpResult:
    """``T_target_source`` (4, 4) maps source points onto the target; ``rms`` (m) of the final
    matches, ``n_matches`` of them, ``iterations`` run; ``converged`` when the last update moved
    less than the tolerances. ``n_matches == 0`` means ICP found no pairs (pose is the initial one).
    """

    T_target_source: F64
    rms: float
    n_matches: int
    iterations: int
    converged: bool


def kabsch(src: F64, dst: F64) -> F64:
    """Rigid transform (4, 4) minimizing Σ‖T src_i − dst_i‖² for paired points (n, 3), n ≥ 3."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    H = (src - cs).T @ (dst - cd)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = cd - R @ cs
    return T


def icp_point_to_point(
    source: F64,
    target: cKDTree,
    T_init: F64,
    max_dist: tuple[float, float],
    max_iterations: int = 20,
    tol_translation: float = 1e-4,
    tol_rotation: float = 1e-4,
) -> IcpResult:
    """Align ``source`` points (n, 3) to the points of ``target`` starting from ``T_init`` (4, 4).

    ``max_dist`` (m): match radius of the first and of the last iteration.
    """
    assert source.ndim == 2 and source.shape[1] == 3, source.shape
    T = np.array(T_init, dtype=float)
    tgt = np.asarray(target.data)
    rms, n_match, converged, it = np.inf, 0, False, 0
    for it in range(1, max_iterations + 1):
        frac = (it - 1) / max(max_iterations - 1, 1)
        radius = max_dist[0] + (max_dist[1] - max_dist[0]) * frac
        moved = source @ T[:3, :3].T + T[:3, 3]
        d, j = target.query(moved, distance_upper_bound=radius)
        ok = np.isfinite(d)
        n_match = int(ok.sum())
        if n_match < 3:
            n_match = 0
            break
        rms = float(np.sqrt(np.mean(d[ok] ** 2)))
        dT = kabsch(moved[ok], tgt[j[ok]])
        T = dT @ T
        ang = np.arccos(np.clip((np.trace(dT[:3, :3]) - 1) / 2, -1.0, 1.0))
        if np.linalg.norm(dT[:3, 3]) < tol_translation and ang < tol_rotation:
            converged = True
            break
    return IcpResult(
        T_target_source=T, rms=rms, n_matches=n_match, iterations=it, converged=converged
    )


@njit(cache=True)
def _icp_rectangles_kernel(
    src: F64,
    half: F64,
    T: F64,
    r0: float,
    r1: float,
    max_iterations: int,
    tol_t: float,
    tol_r: float,
) -> tuple[float, int, int, bool]:
    """Point-to-point ICP of ``src`` (n, 3) onto the outlines of the rectangles
    [-hx, hx] × [-hy, hy] (``half`` (r, 2)) in the plane z = 0; ``T`` (4, 4) is updated in
    place. Returns (rms, n_matches, iterations, converged)."""
    n = src.shape[0]
    mv = np.empty((n, 3))
    tg = np.empty((n, 3))
    rms, n_match, it, converged = np.inf, 0, 0, False
    for it in range(1, max_iterations + 1):
        frac = (it - 1) / max(max_iterations - 1, 1)
        rad2 = (r0 + (r1 - r0) * frac) ** 2
        m = 0
        sse = 0.0
        for i in range(n):
            x = T[0, 0] * src[i, 0] + T[0, 1] * src[i, 1] + T[0, 2] * src[i, 2] + T[0, 3]
            y = T[1, 0] * src[i, 0] + T[1, 1] * src[i, 1] + T[1, 2] * src[i, 2] + T[1, 3]
            z = T[2, 0] * src[i, 0] + T[2, 1] * src[i, 1] + T[2, 2] * src[i, 2] + T[2, 3]
            best, bx, by = np.inf, 0.0, 0.0
            for k in range(half.shape[0]):
                hx, hy = half[k, 0], half[k, 1]
                cx = min(max(x, -hx), hx)
                cy = min(max(y, -hy), hy)
                if abs(x) < hx and abs(y) < hy:  # inside: onto the nearer side
                    if hx - abs(x) < hy - abs(y):
                        cx = hx if x > 0 else -hx
                    else:
                        cy = hy if y > 0 else -hy
                d2 = (x - cx) ** 2 + (y - cy) ** 2 + z * z
                if d2 < best:
                    best, bx, by = d2, cx, cy
            if best < rad2:
                mv[m, 0], mv[m, 1], mv[m, 2] = x, y, z
                tg[m, 0], tg[m, 1], tg[m, 2] = bx, by, 0.0
                sse += best
                m += 1
        if m < 3:
            n_match = 0
            break
        n_match = m
        rms = np.sqrt(sse / m)
        cs = np.zeros(3)
        cd = np.zeros(3)
        for i in range(m):
            cs += mv[i]
            cd += tg[i]
        cs /= m
        cd /= m
        H = np.zeros((3, 3))
        for i in range(m):
            for a in range(3):
                for b in range(3):
                    H[a, b] += (mv[i, a] - cs[a]) * (tg[i, b] - cd[b])
        U, _, Vt = np.linalg.svd(H)
        R = Vt.T @ U.T
        if np.linalg.det(R) < 0:
            Vt[2, :] *= -1.0
            R = Vt.T @ U.T
        t = cd - R @ cs
        dT = np.eye(4)
        dT[:3, :3] = R
        dT[:3, 3] = t
        T[:, :] = dT @ T
        ang = np.arccos(min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0), 1.0))
        if np.sqrt(t @ t) < tol_t and ang < tol_r:
            converged = True
            break
    return rms, n_match, it, converged


def icp_to_rectangles(
    source: F64,
    half_sizes: F64,
    T_init: F64,
    max_dist: tuple[float, float],
    max_iterations: int = 20,
    tol_translation: float = 1e-4,
    tol_rotation: float = 1e-4,
) -> IcpResult:
    """:func:`icp_point_to_point` with the target given as the outlines of axis-aligned
    rectangles centred at the origin of the plane z = 0 (``half_sizes`` (r, 2): half lengths
    along x and y, m), such as a container rim; the closest target point is exact (closed
    form) instead of the nearest of sampled points. ``source`` (n, 3); ``T_init`` (4, 4).
    """
    assert source.ndim == 2 and source.shape[1] == 3, source.shape
    T = np.array(T_init, dtype=np.float64)
    rms, n_match, it, converged = _icp_rectangles_kernel(
        np.ascontiguousarray(source, dtype=np.float64),
        np.ascontiguousarray(half_sizes, dtype=np.float64),
        T,
        max_dist[0],
        max_dist[1],
        max_iterations,
        tol_translation,
        tol_rotation,
    )
    return IcpResult(
        T_target_source=T, rms=rms, n_matches=n_match, iterations=it, converged=converged
    )
