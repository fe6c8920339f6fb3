"""RGB-D edge points (paper §4.1, after Choi et al.): colour, occluding, convex and concave edges.

Three detectors run on one registered frame and their union becomes a set of 3-D edge points:

* colour edges: Canny on the grey image; at a depth discontinuity the pixel takes the nearer
  depth of its 3 × 3 neighbourhood, so a colour edge on a silhouette lies on the object, not on
  the background behind it;
* occluding edges: neighbouring pixels whose depths differ by more than τ(z) = a + b z²; only the
  nearer pixel is kept;
* convex and concave edges: the covariance of the points in a (2r + 1)² window, from running
  window sums (integral images) of the coordinates and their products; curvature
  λ_min / (λ_0 + λ_1 + λ_2) above a threshold marks a crease. The sign of (p − μ)·v, with μ the
  window's centroid and v the unit vector from p towards the camera, tells convex (p in front of
  its neighbours) from concave.
  Windows touching a depth discontinuity are left to the occluding-edge detector.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntFlag

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray

from kittingbot.core.records import CameraInfo, RGBDFrame
from kittingbot.core.transforms import invert, transform_points

F64 = NDArray[np.float64]
BoolImage = NDArray[np.bool_]


class EdgeKind(IntFlag):
    """Which detector(s) found an edge point (a bit mask)."""

    COLOR = 1
    OCCLUDING = 2
    CONVEX = 4
    CONCAVE = 8


@dataclass(frozen=True)
class EdgeParams:
    """Edge detector settings.

    ``canny_low``/``canny_high``: hysteresis thresholds on the 8-bit grey image.
    ``jump_abs`` (m) and ``jump_quad`` (1/m): depth discontinuity threshold τ(z) = a + b z².
    ``curvature_radius`` (px): half size r of the covariance window. ``curvature_threshold``:
    minimum λ_min / trace for a crease. ``smooth_radius`` (px): half size of the box filter
    applied to the depth before the covariances. ``min_valid_fraction``: share of valid depths
    a window needs. ``crease_stride``: creases are evaluated on this pixel grid.
    ``z_min``/``z_max`` (m): depths outside are ignored. ``depth_fit_radius`` (px) and
    ``depth_fit_min``: window half size and least number of depths of :func:`smoothed_points`.
    """

    canny_low: float = 30.0
    canny_high: float = 90.0
    jump_abs: float = 0.02
    jump_quad: float = 0.01
    curvature_radius: int = 2
    curvature_threshold: float = 0.04
    smooth_radius: int = 1
    crease_stride: int = 2
    min_valid_fraction: float = 0.7
    z_min: float = 0.2
    z_max: float = 5.0
    depth_fit_radius: int = 3
    depth_fit_min: int = 8


@dataclass(frozen=True)
class EdgePoints:
    """Edge points of one frame.

    points_world (n, 3) float64 in m in world; pixels (n, 2) int64 as (u, v); kinds (n,) uint8,
    a bit mask of :class:`EdgeKind`. ``T_world_cam`` (4, 4) is the frame's camera pose.
    """

    points_world: F64
    pixels: NDArray[np.int64]
    kinds: NDArray[np.uint8]
    T_world_cam: F64

    def of_kind(self, kind: EdgeKind) -> NDArray[np.bool_]:
        """Mask (n,) of points found by ``kind``."""
        return (self.kinds & np.uint8(kind)) != 0


@njit(cache=True)
def _jump_kernel(
    z: NDArray[np.floating], a: float, b: float, near: BoolImage, touch: BoolImage
) -> None:
    """Mark 4-neighbour discontinuities |z_p − z_q| > a + b min(z_p, z_q)² (NaN never jumps)."""
    h, w = z.shape
    for i in range(h):
        for j in range(w):
            zp = z[i, j]
            if not np.isfinite(zp):
                continue
            for di, dj in ((0, 1), (1, 0)):
                ii, jj = i + di, j + dj
                if ii >= h or jj >= w:
                    continue
                zq = z[ii, jj]
                if not np.isfinite(zq):
                    continue
                zn = min(zp, zq)
                if abs(zp - zq) > a + b * zn * zn:
                    touch[i, j] = True
                    touch[ii, jj] = True
                    if zp < zq:
                        near[i, j] = True
                    else:
                        near[ii, jj] = True


def occluding_edges(depth: NDArray[np.floating], params: EdgeParams) -> tuple[BoolImage, BoolImage]:
    """Near side of depth discontinuities, and all pixels touching one (both (h, w) bool).

    A pixel pair (4-neighbourhood) is a discontinuity when both depths (m) are valid and differ by
    more than τ of the nearer one; the nearer pixel is the occluding edge.
    """
    near = np.zeros(depth.shape, dtype=np.bool_)
    touch = np.zeros(depth.shape, dtype=np.bool_)
    _jump_kernel(np.ascontiguousarray(depth), params.jump_abs, params.jump_quad, near, touch)
    return near, touch


def color_edges(color: NDArray[np.uint8], params: EdgeParams) -> BoolImage:
    """Canny edges (h, w) bool of the grey image of an RGB colour image (h, w, 3)."""
    grey = cv2.cvtColor(color, cv2.COLOR_RGB2GRAY)
    return cv2.Canny(grey, params.canny_low, params.canny_high, L2gradient=True) > 0


@njit(cache=True)
def _crease_kernel(
    z: F64,
    valid: NDArray[np.bool_],
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    z0: float,
    r: int,
    min_count: float,
    thresh: float,
    crease: NDArray[np.bool_],
    side: F64,
) -> None:
    """Crease mask (curvature λ_min / trace > ``thresh``) and convexity sign per pixel.

    Window sums of 1, x, y, z and their products come from running column and row sums (the
    integral-image idea without storing the (h, w, 10) table); z is centred on ``z0`` for
    conditioning. λ_min > thresh · trace is tested with Sylvester's criterion on C − thresh·tr·I.
    """
    h, w = valid.shape
    col = np.zeros((w, 10))
    m = np.zeros(10)
    for i in range(-r, h):
        # Add row i + r, drop row i − r − 1 from the column sums.
        for sgn, ii in ((1.0, i + r), (-1.0, i - r - 1)):
            if ii < 0 or ii >= h:
                continue
            for j in range(w):
                if valid[ii, j]:
                    zz = z[ii, j]
                    x = (j - cx) / fx * zz
                    y = (ii - cy) / fy * zz
                    zc = zz - z0
                    col[j, 0] += sgn
                    col[j, 1] += sgn * x
                    col[j, 2] += sgn * y
                    col[j, 3] += sgn * zc
                    col[j, 4] += sgn * x * x
                    col[j, 5] += sgn * x * y
                    col[j, 6] += sgn * x * zc
                    col[j, 7] += sgn * y * y
                    col[j, 8] += sgn * y * zc
                    col[j, 9] += sgn * zc * zc
        if i < 0:
            continue
        m[:] = 0.0
        for j in range(min(r, w)):
            for k in range(10):
                m[k] += col[j, k]
        for j in range(w):
            if j + r < w:
                for k in range(10):
                    m[k] += col[j + r, k]
            if j - r - 1 >= 0:
                for k in range(10):
                    m[k] -= col[j - r - 1, k]
            crease[i, j] = False
            side[i, j] = 0.0
            n = m[0]
            if not valid[i, j] or n < min_count:
                continue
            mx, my, mz = m[1] / n, m[2] / n, m[3] / n
            cxx = m[4] / n - mx * mx
            cxy = m[5] / n - mx * my
            cxz = m[6] / n - mx * mz
            cyy = m[7] / n - my * my
            cyz = m[8] / n - my * mz
            czz = m[9] / n - mz * mz
            c = thresh * (cxx + cyy + czz)
            a, b, d = cxx - c, cyy - c, czz - c
            if a <= 0.0 or a * b - cxy * cxy <= 0.0:
                continue
            det = (
                a * (b * d - cyz * cyz) - cxy * (cxy * d - cyz * cxz) + cxz * (cxy * cyz - b * cxz)
            )
            if det <= 0.0:
                continue
            crease[i, j] = True
            zz = z[i, j]
            px, py, pz = (j - cx) / fx * zz, (i - cy) / fy * zz, zz
            norm = np.sqrt(px * px + py * py + pz * pz)
            side[i, j] = -((px - mx) * px + (py - my) * py + (pz - z0 - mz) * pz) / norm


def crease_edges(
    depth: NDArray[np.floating], info: CameraInfo, params: EdgeParams
) -> tuple[BoolImage, BoolImage]:
    """Convex and concave crease masks (h, w) from the local covariance of the depth points.

    Evaluated on every ``crease_stride``-th pixel of every ``crease_stride``-th row (window and
    smoothing sizes count those pixels); the other pixels are never creases. The depth (m, NaN
    invalid) is first smoothed with a normalized (2s + 1)² box filter so that independent pixel
    noise does not swamp the curvature of flat surfaces.
    """
    shape = depth.shape
    s = params.crease_stride
    depth = depth[::s, ::s]
    info = CameraInfo(
        depth.shape[1], depth.shape[0], info.fx / s, info.fy / s, info.cx / s, info.cy / s
    )
    valid = np.isfinite(depth)
    z = np.where(valid, depth, 0.0).astype(np.float32)
    k = 2 * params.smooth_radius + 1
    num = cv2.boxFilter(z, -1, (k, k), normalize=False, borderType=cv2.BORDER_CONSTANT)
    den = cv2.boxFilter(
        valid.astype(np.float32), -1, (k, k), normalize=False, borderType=cv2.BORDER_CONSTANT
    )
    zs = (num / np.maximum(den, 1.0)).astype(np.float64)
    r = params.curvature_radius
    crease = np.empty(valid.shape, dtype=bool)
    side = np.empty(valid.shape)
    z0 = float(zs[valid].mean()) if np.any(valid) else 0.0
    _crease_kernel(
        zs,
        valid,
        info.fx,
        info.fy,
        info.cx,
        info.cy,
        z0,
        r,
        params.min_valid_fraction * (2 * r + 1) ** 2,
        params.curvature_threshold,
        crease,
        side,
    )
    full = np.zeros((crease.shape[0] * s, crease.shape[1] * s), dtype=bool)
    convex, concave = full.copy(), full
    convex[::s, ::s] = crease & (side > 0)
    concave[::s, ::s] = crease & (side <= 0)
    h, w = shape
    return convex[:h, :w], concave[:h, :w]


@njit(cache=True)
def _plane_at_centre(
    du: F64, dv: F64, zz: F64, keep: NDArray[np.bool_], n: int, min_count: int
) -> tuple[bool, float, float, float]:
    """Least-squares plane zz = c0 + c1 du + c2 dv over the kept samples; (ok, c0, c1, c2)."""
    s00 = s01 = s02 = s11 = s12 = s22 = t0 = t1 = t2 = 0.0
    for q in range(n):
        if keep[q]:
            s00 += 1.0
            s01 += du[q]
            s02 += dv[q]
            s11 += du[q] * du[q]
            s12 += du[q] * dv[q]
            s22 += dv[q] * dv[q]
            t0 += zz[q]
            t1 += du[q] * zz[q]
            t2 += dv[q] * zz[q]
    if s00 < min_count:
        return False, 0.0, 0.0, 0.0
    # Cramer's rule on the symmetric 3 × 3 normal equations.
    m00 = s11 * s22 - s12 * s12
    m01 = s02 * s12 - s01 * s22
    m02 = s01 * s12 - s02 * s11
    det = s00 * m00 + s01 * m01 + s02 * m02
    if abs(det) < 1e-9:
        return False, 0.0, 0.0, 0.0
    c0 = (t0 * m00 + t1 * m01 + t2 * m02) / det
    c1 = (t0 * m01 + t1 * (s00 * s22 - s02 * s02) + t2 * (s01 * s02 - s00 * s12)) / det
    c2 = (t0 * m02 + t1 * (s02 * s01 - s00 * s12) + t2 * (s00 * s11 - s01 * s01)) / det
    return True, c0, c1, c2


@njit(cache=True)
def _fit_depth_kernel(
    z: NDArray[np.floating],
    z_min: float,
    z_max: float,
    vs: NDArray[np.int64],
    us: NDArray[np.int64],
    z_ref: F64,
    r: int,
    a: float,
    b: float,
    min_count: int,
    out: F64,
) -> None:
    """Depth of each pixel (vs[k], us[k]) from a least-squares plane z = c0 + c1 du + c2 dv over
    the valid window depths (in (z_min, z_max)) within τ(z_ref) = a + b z_ref² of ``z_ref[k]``,
    refitted once without residuals beyond 2.5 × their RMS; ``out[k]`` keeps ``z_ref[k]`` with
    too few."""
    h, w = z.shape
    nmax = (2 * r + 1) ** 2
    du = np.empty(nmax)
    dv = np.empty(nmax)
    zz = np.empty(nmax)
    keep = np.empty(nmax, dtype=np.bool_)
    for k in range(vs.size):
        out[k] = z_ref[k]
        zr = z_ref[k]
        if not np.isfinite(zr):
            continue
        tau = a + b * zr * zr
        n = 0
        for i in range(max(vs[k] - r, 0), min(vs[k] + r + 1, h)):
            for j in range(max(us[k] - r, 0), min(us[k] + r + 1, w)):
                zij = np.float64(z[i, j])
                if z_min < zij < z_max and abs(zij - zr) < tau:
                    du[n] = j - us[k]
                    dv[n] = i - vs[k]
                    zz[n] = zij - zr
                    keep[n] = True
                    n += 1
        ok, c0, c1, c2 = _plane_at_centre(du, dv, zz, keep, n, min_count)
        if not ok:
            continue
        ss = 0.0
        for q in range(n):
            e = zz[q] - c0 - c1 * du[q] - c2 * dv[q]
            ss += e * e
        lim = 6.25 * ss / n
        for q in range(n):
            e = zz[q] - c0 - c1 * du[q] - c2 * dv[q]
            keep[q] = e * e <= lim
        ok, c0, c1, c2 = _plane_at_centre(du, dv, zz, keep, n, min_count)
        if ok:
            out[k] = zr + c0


def smoothed_points(
    frame: RGBDFrame, edges: EdgePoints, idx: NDArray[np.int64], params: EdgeParams
) -> F64:
    """Edge points ``idx`` (k,) of ``edges`` (world, m) with their depth taken from a plane
    fitted to the valid depths of their own surface: those within τ(z) of the point's measured
    depth z in its (2r + 1)² window (r = ``depth_fit_radius``), one trimmed refit; points with
    fewer than ``depth_fit_min`` such depths keep theirs. Returns (k, 3) in world.

    Beyond the paper: at 1.5–2 m a Kinect-class depth has σ_z ≈ 6 mm and disparity steps of
    about 1 cm, so single edge pixels scatter far more than the RANSAC inlier distance; the fit
    averages a few dozen pixels. Where the surface folds (a convex rim edge) the plane is biased
    by a few mm, so the smoothed points serve line finding and the measured ones the scoring.
    """
    T_cam_world = invert(frame.T_world_cam)
    z_ref = transform_points(T_cam_world, edges.points_world[idx])[:, 2]
    uv = edges.pixels[idx]
    zz = np.empty(idx.size)
    _fit_depth_kernel(
        np.ascontiguousarray(frame.depth),
        params.z_min,
        params.z_max,
        np.ascontiguousarray(uv[:, 1]),
        np.ascontiguousarray(uv[:, 0]),
        np.ascontiguousarray(z_ref),
        params.depth_fit_radius,
        params.jump_abs,
        params.jump_quad,
        params.depth_fit_min,
        zz,
    )
    info = frame.info
    p_cam = np.stack(
        [(uv[:, 0] - info.cx) / info.fx * zz, (uv[:, 1] - info.cy) / info.fy * zz, zz], axis=1
    )
    return transform_points(frame.T_world_cam, p_cam)


@njit(cache=True)
def _colour_depth_kernel(
    z: F64, touch: BoolImage, vs: NDArray[np.int64], us: NDArray[np.int64], out: F64
) -> None:
    """Depth of each colour edge pixel (vs[k], us[k]): its own, or the nearest valid depth of
    its 3 × 3 neighbourhood (inf if none) when it has none or a discontinuity touches that
    neighbourhood (z: (h, w) in m, NaN invalid)."""
    h, w = z.shape
    for k in range(vs.size):
        v, u = vs[k], us[k]
        v0, v1, u0, u1 = max(v - 1, 0), min(v + 2, h), max(u - 1, 0), min(u + 2, w)
        snap = not np.isfinite(z[v, u])
        for i in range(v0, v1):
            for j in range(u0, u1):
                snap = snap or touch[i, j]
        if not snap:
            out[k] = z[v, u]
            continue
        best = np.inf
        for i in range(v0, v1):
            for j in range(u0, u1):
                if np.isfinite(z[i, j]) and z[i, j] < best:
                    best = z[i, j]
        out[k] = best


def detect_edges(frame: RGBDFrame, params: EdgeParams) -> EdgePoints:
    """Union of colour, occluding, convex and concave edges of ``frame`` as 3-D points in world."""
    depth = frame.depth
    valid = np.isfinite(depth) & (depth > params.z_min) & (depth < params.z_max)
    z = np.where(valid, depth, np.nan).astype(np.float64)
    near, touch = occluding_edges(z, params)
    canny = color_edges(frame.color, params)
    # A colour edge beside a discontinuity (or on a hole) takes the nearest depth around it.
    vc, uc = np.nonzero(canny)
    zc = np.empty(vc.size)
    _colour_depth_kernel(z, touch, vc, uc, zc)
    color_ok = zc < params.z_max  # no valid depth around
    convex, concave = crease_edges(z, frame.info, params)
    k = 2 * params.crease_stride * (params.curvature_radius + params.smooth_radius) + 1
    near_jump = cv2.dilate(touch.view(np.uint8), np.ones((k, k), np.uint8)).view(np.bool_)
    kinds = (
        near.view(np.uint8) * np.uint8(EdgeKind.OCCLUDING)
        | (convex & ~near_jump).view(np.uint8) * np.uint8(EdgeKind.CONVEX)
        | (concave & ~near_jump).view(np.uint8) * np.uint8(EdgeKind.CONCAVE)
    )
    kinds[vc[color_ok], uc[color_ok]] |= np.uint8(EdgeKind.COLOR)
    z[vc[color_ok], uc[color_ok]] = zc[color_ok]  # z is ours: colour edges take their depth
    v, u = np.nonzero(kinds)
    zz = z[v, u]
    info = frame.info
    p_cam = np.stack([(u - info.cx) / info.fx * zz, (v - info.cy) / info.fy * zz, zz], axis=1)
    return EdgePoints(
        points_world=transform_points(frame.T_world_cam, p_cam),
        pixels=np.stack([u, v], axis=1).astype(np.int64),
        kinds=kinds[v, u],
        T_world_cam=frame.T_world_cam,
    )
