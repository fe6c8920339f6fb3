"""The numba kernels of part segmentation: content extraction, edge-preserving smoothing, normals,
clustering, growing masks, sorting pixels by label."""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
B8 = NDArray[np.bool_]
I32 = NDArray[np.int32]


@njit(cache=True)
def _content_kernel(
    depth: F32,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    R: F64,
    t: F64,
    lo: F64,
    hi: F64,
    opening: F64,
    P: F32,
    content: B8,
    valid: B8,
) -> tuple[int, int]:
    """Back-project into the box frame; flag content points. Returns (finite in the opening,
    pixels looking into the opening), both counted on the even pixels of even rows."""
    h, w = depth.shape
    n_open = 0
    n_finite = 0
    for v in range(h):
        for u in range(w):
            z = depth[v, u]
            content[v, u] = False
            if not (z > 0.0 and z < 1e6):
                valid[v, u] = False
                P[v, u, 0] = np.nan
                P[v, u, 1] = np.nan
                P[v, u, 2] = np.nan
                continue
            valid[v, u] = True
            xc = (u - cx) / fx * z
            yc = (v - cy) / fy * z
            px = R[0, 0] * xc + R[0, 1] * yc + R[0, 2] * z + t[0]
            py = R[1, 0] * xc + R[1, 1] * yc + R[1, 2] * z + t[1]
            pz = R[2, 0] * xc + R[2, 1] * yc + R[2, 2] * z + t[2]
            P[v, u, 0] = px
            P[v, u, 1] = py
            P[v, u, 2] = pz
            if (v | u) & 1 == 0 and abs(px) <= opening[0] and abs(py) <= opening[1]:
                n_finite += 1
            if lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1] and lo[2] <= pz <= hi[2]:
                content[v, u] = True
    # pixels whose ray crosses the rim plane inside the opening (with or without depth); both
    # counts on every second pixel and row
    for v in range(0, h, 2):
        for u in range(0, w, 2):
            dx = (u - cx) / fx
            dy = (v - cy) / fy
            ox = R[0, 0] * dx + R[0, 1] * dy + R[0, 2]
            oy = R[1, 0] * dx + R[1, 1] * dy + R[1, 2]
            oz = R[2, 0] * dx + R[2, 1] * dy + R[2, 2]
            if oz >= 0.0:
                continue
            s = -t[2] / oz
            if s <= 0.0:
                continue
            if abs(t[0] + s * ox) <= opening[0] and abs(t[1] + s * oy) <= opening[1]:
                n_open += 1
    return n_finite, n_open


@njit(cache=True)
def _smooth_kernel(
    P: F32, content: B8, r: int, band: float, points: bool, S: F32, support: F32
) -> None:
    """Edge-preserving mean (h, w, 3) of content points over a (2 r + 1)² window, only over
    neighbours whose z is within ``band`` of the centre's (does not blend across hoses), and
    the share of the window's content neighbours inside that band (``support``, (h, w); low on
    flying pixels, which sit between a foreground and a background surface). With ``points``
    False only ``support`` is written (``S`` may be any (1, 1, 3) array)."""
    h, w = content.shape
    for v in range(h):
        for u in range(w):
            support[v, u] = 0.0
            if not content[v, u]:
                if points:
                    S[v, u, 0] = np.nan
                    S[v, u, 1] = np.nan
                    S[v, u, 2] = np.nan
                continue
            zc = P[v, u, 2]
            n = 0
            m = 0
            v0, v1, u0, u1 = max(0, v - r), min(h, v + r + 1), max(0, u - r), min(w, u + r + 1)
            if points:
                sx = 0.0
                sy = 0.0
                sz = 0.0
                for vv in range(v0, v1):
                    for uu in range(u0, u1):
                        if content[vv, uu]:
                            m += 1
                            if abs(P[vv, uu, 2] - zc) < band:
                                sx += P[vv, uu, 0]
                                sy += P[vv, uu, 1]
                                sz += P[vv, uu, 2]
                                n += 1
                S[v, u, 0] = sx / n
                S[v, u, 1] = sy / n
                S[v, u, 2] = sz / n
            else:  # counts only, without branches
                for vv in range(v0, v1):
                    for uu in range(u0, u1):
                        c = content[vv, uu]
                        m += c
                        n += c & (abs(P[vv, uu, 2] - zc) < band)
            support[v, u] = n / m


@njit(cache=True)
def _normals_kernel(P: F32, content: B8, k: int, cam: F64, N: F32) -> None:
    """Unit normals (h, w, 3) by central differences over ``k`` px (NaN where a neighbour is
    missing), oriented towards the camera position ``cam`` (3,)."""
    h, w = content.shape
    for v in range(h):
        for u in range(w):
            N[v, u, 0] = np.nan
            N[v, u, 1] = np.nan
            N[v, u, 2] = np.nan
            ul, ur, vu, vd = u - k, u + k, v - k, v + k
            if not content[v, u] or ul < 0 or ur >= w or vu < 0 or vd >= h:
                continue
            if not (content[v, ul] and content[v, ur] and content[vu, u] and content[vd, u]):
                continue
            ax = P[v, ur, 0] - P[v, ul, 0]
            ay = P[v, ur, 1] - P[v, ul, 1]
            az = P[v, ur, 2] - P[v, ul, 2]
            bx = P[vd, u, 0] - P[vu, u, 0]
            by = P[vd, u, 1] - P[vu, u, 1]
            bz = P[vd, u, 2] - P[vu, u, 2]
            nx = ay * bz - az * by
            ny = az * bx - ax * bz
            nz = ax * by - ay * bx
            nn = np.sqrt(nx * nx + ny * ny + nz * nz)
            if nn <= 0.0:
                continue
            to_cam = nx * (cam[0] - P[v, u, 0]) + ny * (cam[1] - P[v, u, 1])
            if to_cam + nz * (cam[2] - P[v, u, 2]) < 0.0:
                nn = -nn
            N[v, u, 0] = nx / nn
            N[v, u, 1] = ny / nn
            N[v, u, 2] = nz / nn


@njit(cache=True)
def _cluster_kernel(
    P: F32, content: B8, N: F32, win: int, link: float, concave_tol: float, labels: I32
) -> int:
    """Euclidean clustering of an organized cloud: neighbours in a (2 win + 1)² pixel window
    join when closer than ``link`` (m) and, where both have normals ``N`` (NaN: none), the step
    does not turn concave by more than ``concave_tol``: (n_b − n_a)·(p_b − p_a)/|p_b − p_a| ≥
    −concave_tol (a hose is convex, the crease between two touching hoses is not); with
    ``concave_tol`` > 0 a pixel without a normal links only within ``link`` / 2 (with
    ``concave_tol`` 0 the normals are not read: ``N`` may be any (1, 1, 3) array). Writes
    ``labels`` (−1 outside ``content``); returns the cluster count."""
    h, w = content.shape
    link2 = link * link
    stack = np.empty(h * w, np.int64)
    for v in range(h):
        for u in range(w):
            labels[v, u] = -1 if content[v, u] else -2  # −2: not content, while searching
    n = 0
    for v0 in range(h):
        for u0 in range(w):
            if labels[v0, u0] != -1:
                continue
            labels[v0, u0] = n
            stack[0] = v0 * w + u0
            top = 1
            while top > 0:
                top -= 1
                idx = stack[top]
                v = idx // w
                u = idx - v * w
                px, py, pz = P[v, u, 0], P[v, u, 1], P[v, u, 2]
                nx = ny = nz = np.float32(0.0)
                if concave_tol > 0.0:
                    nx, ny, nz = N[v, u, 0], N[v, u, 1], N[v, u, 2]
                for vv in range(max(0, v - win), min(h, v + win + 1)):
                    for uu in range(max(0, u - win), min(w, u + win + 1)):
                        if labels[vv, uu] != -1:  # labelled, or not content
                            continue
                        dx = P[vv, uu, 0] - px
                        dy = P[vv, uu, 1] - py
                        dz = P[vv, uu, 2] - pz
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 > link2:
                            continue
                        if concave_tol > 0.0:
                            mx = N[vv, uu, 0]
                            if not (nx == nx and mx == mx):
                                if d2 > 0.25 * link2:
                                    continue
                            elif d2 > 0.0:
                                turn = (mx - nx) * dx + (N[vv, uu, 1] - ny) * dy
                                turn += (N[vv, uu, 2] - nz) * dz
                                if turn < -concave_tol * np.sqrt(d2):
                                    continue
                        labels[vv, uu] = n
                        stack[top] = vv * w + uu
                        top += 1
            n += 1
    for v in range(h):
        for u in range(w):
            if labels[v, u] == -2:
                labels[v, u] = -1
    return n


@njit(cache=True)
def _grow_kernel(
    P: F32, content: B8, valid: B8, seeds: I32, link: float, max_steps: int, max_blind: int
) -> I32:
    """Labels (h, w) grown from ``seeds`` (−1: none) by a breadth-first search over 8-neighbours,
    all clusters at once (a pixel goes to the cluster that reaches it first): into ``content``
    pixels whose point ``P`` lies within ``link`` (m) of the pixel they are reached from, at
    most ``max_steps`` px from the seed, and through pixels without depth at most
    ``max_blind`` px from the last pixel with depth. Gives back the pixels that clustering
    left out (creases, flying pixels at the part's edge, dropouts) to the part they belong to."""
    h, w = content.shape
    out = seeds.copy()
    steps = np.zeros((h, w), np.int32)
    blind = np.zeros((h, w), np.int32)
    anchor = np.empty((h, w), np.int64)  # last pixel with depth on the way (flat index)
    queue = np.empty(h * w, np.int64)
    head = 0
    tail = 0
    for v in range(h):
        for u in range(w):
            if seeds[v, u] >= 0:
                queue[tail] = v * w + u
                anchor[v, u] = v * w + u
                tail += 1
    while head < tail:
        idx = queue[head]
        head += 1
        v = idx // w
        u = idx - v * w
        if steps[v, u] >= max_steps:
            continue
        a = anchor[v, u]
        av = a // w
        au = a - av * w
        reach = link * (blind[v, u] + 1)
        for dv in (-1, 0, 1):
            vv = v + dv
            if vv < 0 or vv >= h:
                continue
            for du in (-1, 0, 1):
                uu = u + du
                if uu < 0 or uu >= w or out[vv, uu] >= 0:
                    continue
                if valid[vv, uu]:
                    if not content[vv, uu]:
                        continue
                    dx = P[vv, uu, 0] - P[av, au, 0]
                    dy = P[vv, uu, 1] - P[av, au, 1]
                    dz = P[vv, uu, 2] - P[av, au, 2]
                    if dx * dx + dy * dy + dz * dz > reach * reach:
                        continue
                    blind[vv, uu] = 0
                    anchor[vv, uu] = vv * w + uu
                else:
                    if blind[v, u] >= max_blind:
                        continue
                    blind[vv, uu] = blind[v, u] + 1
                    anchor[vv, uu] = a
                out[vv, uu] = out[v, u]
                steps[vv, uu] = steps[v, u] + 1
                queue[tail] = vv * w + uu
                tail += 1
    return out


@njit(cache=True)
def _counting_sort_kernel(flat: I32, n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Flat indices of the pixels with a label 0 … n − 1, grouped by label in increasing index
    order, and the (n + 1,) start of each label's run."""
    starts = np.zeros(n + 1, np.int64)
    for i in range(len(flat)):
        if flat[i] >= 0:
            starts[flat[i] + 1] += 1
    for k in range(n):
        starts[k + 1] += starts[k]
    fill = starts[:-1].copy()
    order = np.empty(starts[n], np.int64)
    for i in range(len(flat)):
        k = flat[i]
        if k >= 0:
            order[fill[k]] = i
            fill[k] += 1
    return order, starts
