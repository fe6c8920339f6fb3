"""RGB-D sensor model: turns a clean rendered depth/colour image into what a real camera returns.

Stages (each controlled by a field of :class:`DepthNoiseParams`; a zero/``None`` field turns the
stage off, and :data:`CLEAN_CAMERA` turns every stage off so that the output equals the input):

1. geometry: surface normals and incidence angle from the clean depth (:func:`surface_geometry`),
   depth discontinuities with their fore- and background depth (:func:`depth_edges`);
2. ToF multipath: a depth bias (farther) in concave corners (:func:`multipath_bias`);
3. lateral noise: depth edges jitter by σ_L px (:func:`jitter_edges`);
4. flying pixels: a pixel at a discontinuity returns a depth between fore- and background;
5. axial noise σ_z(z, θ) (:func:`axial_sigma`), scaled per material;
6. interreflection outliers (farther) on materials that have them (shiny metal);
7. quantization in disparity and/or in metric steps;
8. holes (NaN): out of range, grazing incidence, random, per material (random and specular
   highlight), texture-less areas for passive stereo.

Axial noise model (Nguyen, Izadi, Lovell, "Modeling Kinect Sensor Noise for Improved 3D
Reconstruction and Tracking", 3DIMPVT 2012), generalized with a stereo z² term::

    σ_z(z, θ) = a + b (z − z0)² + c z² + d / √z · θ² / (π/2 − θ)²

Nguyen's Kinect fit is a = 0.0012 m, b = 0.0019 m⁻¹, z0 = 0.4 m, c = 0, d = 0.0001 m^1.5, with a
lateral σ_L ≈ 0.8 px. For active/passive stereo the RMS error is σ_d z² / (f B) (Intel,
"Tuning depth cameras for best performance"), i.e. c = σ_d / (f B) for a subpixel RMS σ_d in px,
focal length f in px and baseline B in m. θ is the angle between the surface normal and the
viewing ray of the pixel.

Material ids (:class:`Material`) come per pixel from the renderer (segmentation → material).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from enum import IntEnum

import cv2
import numba
import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import InputError
from kittingbot.core.records import CameraInfo, RGBDFrame

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]
B8 = NDArray[np.bool_]

_MAX_THETA = math.radians(85.0)  # incidence cap of the angle term (θ → π/2 diverges)
# fast math without the no-NaN/no-inf assumptions: the kernels test for NaN and inf
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


class Material(IntEnum):
    """Per-pixel material id of the renderer's material image (uint8)."""

    OTHER = 0
    METAL = 1
    RUBBER = 2
    PLASTIC = 3


@dataclass(frozen=True)
class MaterialResponse:
    """How one material changes the depth return.

    dropout: probability of a hole on any pixel of the material. specular_dropout: extra hole
    probability at normal incidence, falling off as 1 / (1 + (θ / specular_lobe_rad)²) (a
    Lorentzian lobe, the shape of GGX-like specular highlights) — a shiny surface facing the
    camera reflects the illuminator straight back and saturates the sensor.
    outlier: probability of an interreflection outlier, which returns a depth farther by an
    extra path uniform in [0, 2 ``outlier_mean_m``]. noise_scale multiplies σ_z (dark,
    low-reflectivity surfaces > 1).
    """

    dropout: float = 0.0
    specular_dropout: float = 0.0
    specular_lobe_rad: float = 0.15
    outlier: float = 0.0
    outlier_mean_m: float = 0.0
    noise_scale: float = 1.0

    def __post_init__(self) -> None:
        _check_probabilities(self, ("dropout", "specular_dropout", "outlier"))
        if self.specular_lobe_rad <= 0 or self.outlier_mean_m < 0 or self.noise_scale < 0:
            raise ValueError(f"{self}: lobe must be > 0, outlier mean and noise scale ≥ 0")


def _check_probabilities(obj: object, names: tuple[str, ...]) -> None:
    for n in names:
        if not 0.0 <= getattr(obj, n) <= 1.0:
            raise ValueError(f"{type(obj).__name__}.{n} = {getattr(obj, n)} is not in [0, 1]")


_NEUTRAL = MaterialResponse()


@dataclass(frozen=True)
class DepthNoiseParams:
    """Parameters of the depth model (lengths in m, angles in rad, pixels in px).

    ``materials`` is indexed by :class:`Material` value (at most one per Material; missing ones
    are neutral); unknown ids behave like OTHER.
    Quantization: ``quant_fb_px_m`` = f·B (px·m) and ``quant_disparity_px`` the disparity step
    (0 = off); then ``quant_step_m`` rounds the depth to a metric step (0 = off).
    ``grazing_angle_rad`` is the incidence angle with 50 % holes; the hole probability rises as a
    smoothstep from 0 at ``grazing_angle_rad − 2 grazing_width_rad`` to 1 at ``… + 2 …``
    (``None`` = off). Edge detection: a pixel is on a depth discontinuity
    when the depth range of its 3×3 neighbourhood exceeds ``edge_jump_m + edge_jump_rel · z``.
    Multipath: bias = gain · max(0, z − z_local) where z_local is the depth implied by the mean
    inverse depth over a (2r+1)² window (zero on planes, positive in concave corners), capped at
    ``multipath_max_m``, only where the window holds no discontinuity.
    Texture-less holes (passive stereo): probability ``textureless_dropout · (1 − g / texture_ref)``
    where g is the local mean colour gradient magnitude (grey levels per px).
    """

    z_min_m: float = 0.0
    z_max_m: float = math.inf
    axial_a_m: float = 0.0
    axial_b_per_m: float = 0.0
    axial_z0_m: float = 0.0
    axial_c_per_m: float = 0.0
    axial_d_m15: float = 0.0
    lateral_px: float = 0.0
    edge_jump_m: float = 0.005
    edge_jump_rel: float = 0.02
    flying_pixel_prob: float = 0.0
    dropout: float = 0.0
    grazing_angle_rad: float | None = None
    grazing_width_rad: float = math.radians(3.0)
    materials: tuple[MaterialResponse, ...] = ()
    multipath_gain: float = 0.0
    multipath_radius_px: int = 6
    multipath_max_m: float = 0.02
    textureless_dropout: float = 0.0
    texture_ref: float = 8.0
    quant_fb_px_m: float = 0.0
    quant_disparity_px: float = 0.0
    quant_step_m: float = 0.0

    def __post_init__(self) -> None:
        _check_probabilities(self, ("flying_pixel_prob", "dropout", "textureless_dropout"))
        if not 0.0 <= self.z_min_m < self.z_max_m:
            raise ValueError(f"depth range [{self.z_min_m}, {self.z_max_m}] m is empty")
        if self.multipath_radius_px < 1 or self.grazing_width_rad <= 0 or self.texture_ref <= 0:
            raise ValueError("multipath_radius_px ≥ 1, grazing_width_rad > 0, texture_ref > 0")
        if len(self.materials) > len(Material):
            raise ValueError(f"{len(self.materials)} material responses for {len(Material)} ids")
        if self.quant_disparity_px > 0 and self.quant_fb_px_m <= 0:
            raise ValueError("disparity quantization needs quant_fb_px_m = f·B > 0")


@dataclass(frozen=True)
class ColorNoiseParams:
    """Colour model: additive Gaussian noise σ in grey levels (0–255), a per-frame exposure gain
    drawn as 1 + N(0, exposure_sigma), and a linear motion blur of ``blur_px`` px in a random
    direction (0 = off)."""

    sigma_levels: float = 0.0
    exposure_sigma: float = 0.0
    blur_px: float = 0.0


@dataclass(frozen=True)
class CameraNoiseParams:
    """Depth and colour parameters of one RGB-D camera."""

    name: str
    depth: DepthNoiseParams = field(default_factory=DepthNoiseParams)
    color: ColorNoiseParams = field(default_factory=ColorNoiseParams)


@dataclass(frozen=True)
class SurfaceGeometry:
    """Per-pixel geometry of a depth image.

    normals_cam: (h, w, 3) float32 (a view of planar storage) unit normals in the optical frame,
    facing the camera (NaN where undefined). incidence_rad: (h, w) float32 angle between the
    normal and the reversed viewing ray, in [0, π/2] (NaN where undefined).
    """

    normals_cam: F32
    incidence_rad: F32


@dataclass(frozen=True)
class DepthEdges:
    """Depth discontinuities: edge (h, w) bool, and the 3×3 neighbourhood's fore- (min) and
    background (max) depth z_fg, z_bg (h, w) float32 in m (valid where ``edge``)."""

    edge: B8
    z_fg: F32
    z_bg: F32


# ------------------------------------------------------------------------------------------------
# Presets

CLEAN_CAMERA = CameraNoiseParams(name="clean")
"""Every stage off: output == input."""

PTSS_CAMERA = CameraNoiseParams(
    name="ptss",
    depth=DepthNoiseParams(
        # Nguyen et al. 2012 axial/lateral fit (REFERENCE.md); the PTSS fuses stereo and ToF, so
        # ToF multipath is added (gain: assumption). Range: Kinect-class sensors return depth
        # from 0.4 m to beyond 5 m with σ of several cm there (Khoshelham & Elberink 2012
        # measured to 5 m); 6 m lets the PTSS see across the 10 × 5 m supermarket.
        z_min_m=0.4,
        z_max_m=6.0,
        axial_a_m=0.0012,
        axial_b_per_m=0.0019,
        axial_z0_m=0.4,
        axial_d_m15=0.0001,
        lateral_px=0.8,
        flying_pixel_prob=0.3,  # assumption: a third of the edge pixels mix fore/background
        dropout=0.002,  # assumption: sparse random holes
        grazing_angle_rad=math.radians(75.0),  # assumption: returns fail beyond ≈ 70–80°
        materials=(
            _NEUTRAL,  # OTHER
            # shiny metal (REFERENCE.md): holes and farther outliers; magnitudes are assumptions
            MaterialResponse(
                dropout=0.08,
                specular_dropout=0.8,
                specular_lobe_rad=0.12,
                outlier=0.03,
                outlier_mean_m=0.02,
                noise_scale=1.5,
            ),
            # black rubber: low reflectivity → more noise and holes (assumption)
            MaterialResponse(dropout=0.03, noise_scale=2.0),
            _NEUTRAL,  # PLASTIC
        ),
        multipath_gain=0.5,
        multipath_radius_px=6,
        multipath_max_m=0.02,
        # Kinect v1 disparity: f ≈ 580 px, B ≈ 0.075 m, 1/8 px steps (Khoshelham 2011 report mm
        # to cm depth resolution over 0.5–5 m, matching z² · step / (f B)); output in mm.
        quant_fb_px_m=580.0 * 0.075,
        quant_disparity_px=1.0 / 8.0,
        quant_step_m=0.001,
    ),
    color=ColorNoiseParams(sigma_levels=2.0, exposure_sigma=0.02),
)
"""Pan-tilt sensor system camera: Kinect-class structured light plus ToF multipath."""

_D405_FB = 0.018 * 674.0  # Intel RealSense D405: baseline 18 mm; f ≈ 674 px at 1280×720, 87° HFOV
WRIST_CAMERA = CameraNoiseParams(
    name="wrist",
    depth=DepthNoiseParams(
        # Intel RealSense D405 (short-range passive stereo): ideal range 7–50 cm; RMS error
        # σ_d z² / (f B) with subpixel RMS σ_d ≈ 0.08 px (Intel tuning white paper); a 0.2 mm
        # floor and the angle term (scaled from Nguyen's) are assumptions.
        z_min_m=0.07,
        z_max_m=1.0,
        axial_a_m=0.0002,
        axial_c_per_m=0.08 / _D405_FB,
        axial_d_m15=0.00003,
        # assumptions: edge jitter, flying pixels, random holes, grazing limit, metal/rubber
        lateral_px=0.5,
        flying_pixel_prob=0.2,
        dropout=0.001,
        grazing_angle_rad=math.radians(78.0),
        materials=(
            _NEUTRAL,
            MaterialResponse(
                dropout=0.05,
                specular_dropout=0.6,
                specular_lobe_rad=0.12,
                outlier=0.02,
                outlier_mean_m=0.005,
                noise_scale=1.5,
            ),
            MaterialResponse(dropout=0.02, noise_scale=1.5),
            _NEUTRAL,
        ),
        # no IR projector on the D405: untextured areas lose matches. Mild on purpose: the twin's
        # surfaces are flat-shaded, far less textured than real parts, boxes and tables.
        textureless_dropout=0.1,
        texture_ref=6.0,
        quant_fb_px_m=_D405_FB,
        quant_disparity_px=1.0 / 32.0,  # D4 stereo ASIC subpixel step
        quant_step_m=0.0001,  # depth unit 0.1 mm
    ),
    color=ColorNoiseParams(sigma_levels=2.5, exposure_sigma=0.03),
)
"""Wrist camera: short-range passive stereo after the Intel RealSense D405."""

CAMERA_MODELS: dict[str, CameraNoiseParams] = {p.name: p for p in (PTSS_CAMERA, WRIST_CAMERA)}
"""The camera noise models a robot description can name."""


def camera_model(name: str) -> CameraNoiseParams:
    """The camera noise model called ``name`` (one line naming the known ones if there is
    none)."""
    if name not in CAMERA_MODELS:
        raise InputError(f"unknown camera noise model '{name}' (known: {', '.join(CAMERA_MODELS)})")
    return CAMERA_MODELS[name]


# ------------------------------------------------------------------------------------------------
# Geometry


@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _geometry_kernel(z: F32, xn_row: F32, yn_col: F32, normals: F32, theta: F32) -> None:
    """Planar normals (3, h, w) and incidence (h, w); written so that LLVM vectorizes the loop."""
    h, w = z.shape
    inf = np.float32(np.inf)
    nan = np.float32(np.nan)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for v in range(h):
        yn = yn_col[v]
        for u in range(w):
            zc = z[v, u]
            theta[v, u] = nan
            normals[0, v, u] = nan
            normals[1, v, u] = nan
            normals[2, v, u] = nan
            if not (zc > zero and zc < inf):
                continue
            # one-sided differences towards the neighbour with the smaller jump (exact on planes)
            jl = abs(z[v, u - 1] - zc) if u > 0 else inf
            jr = abs(z[v, u + 1] - zc) if u < w - 1 else inf
            ju = abs(z[v - 1, u] - zc) if v > 0 else inf
            jd = abs(z[v + 1, u] - zc) if v < h - 1 else inf
            xn = xn_row[u]
            if jl < jr:
                zu = z[v, u - 1]
                ax = xn * zc - xn_row[u - 1] * zu
                az = zc - zu
            elif jr < inf:
                zu = z[v, u + 1]
                ax = xn_row[u + 1] * zu - xn * zc
                az = zu - zc
            else:
                continue
            ay = yn * az
            if ju < jd:
                zv = z[v - 1, u]
                by = yn * zc - yn_col[v - 1] * zv
                bz = zc - zv
            elif jd < inf:
                zv = z[v + 1, u]
                by = yn_col[v + 1] * zv - yn * zc
                bz = zv - zc
            else:
                continue
            bx = xn * bz
            nx = ay * bz - az * by
            ny = az * bx - ax * bz
            nz = ax * by - ay * bx
            n2 = nx * nx + ny * ny + nz * nz
            if not (n2 > zero and n2 < inf):
                continue
            s = one / math.sqrt(n2)
            c = -(nx * xn + ny * yn + nz) * s / math.sqrt(xn * xn + yn * yn + one)
            if c < zero:  # orient towards the camera
                s = -s
                c = -c
            x = min(c, one)
            normals[0, v, u] = nx * s
            normals[1, v, u] = ny * s
            normals[2, v, u] = nz * s
            # acos on [0, 1] after Abramowitz & Stegun 4.4.46 (|error| ≤ 2e-8 rad): a polynomial
            # vectorizes, the libm call does not
            p = np.float32(-0.0012624911)
            p = np.float32(0.0066700901) + x * p
            p = np.float32(-0.0170881256) + x * p
            p = np.float32(0.0308918810) + x * p
            p = np.float32(-0.0501743046) + x * p
            p = np.float32(0.0889789874) + x * p
            p = np.float32(-0.2145988016) + x * p
            p = np.float32(1.5707963050) + x * p
            theta[v, u] = math.sqrt(one - x) * p


_K3 = np.ones((3, 3), np.uint8)


@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _prep_kernel(z: F32, lo: F32, hi: F32, cnt: F32, inv: F32) -> None:
    """Per pixel: depth or ±inf for the min/max filters, validity and inverse depth."""
    h, w = z.shape
    inf = np.float32(np.inf)
    for v in range(h):
        for u in range(w):
            zc = z[v, u]
            ok = zc > 0.0 and zc < inf
            lo[v, u] = zc if ok else inf
            hi[v, u] = zc if ok else -inf
            cnt[v, u] = 1.0 if ok else 0.0
            inv[v, u] = np.float32(1.0) / zc if ok else 0.0


@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _edge_kernel(
    z: F32, z_fg: F32, z_bg: F32, jump_m: float, jump_rel: float, edge: B8, bad: F32
) -> None:
    h, w = z.shape
    inf = np.float32(np.inf)
    for v in range(h):
        for u in range(w):
            zc = z[v, u]
            ok = zc > 0.0 and zc < inf
            e = ok and z_bg[v, u] - z_fg[v, u] > jump_m + jump_rel * z_fg[v, u]
            edge[v, u] = e
            bad[v, u] = 1.0 if (e or not ok) else 0.0


@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _bias_kernel(
    z: F32, s_cnt: F32, s_inv: F32, s_bad: F32, full: float, gain: float, cap: float, bias: F32
) -> None:
    h, w = z.shape
    for v in range(h):
        for u in range(w):
            # a full window of one continuous surface: compare with its harmonic mean depth
            d = gain * (z[v, u] - s_cnt[v, u] / s_inv[v, u])
            ok = s_cnt[v, u] > full - 0.5 and s_bad[v, u] < 0.5 and d > 0.0
            bias[v, u] = min(d, cap) if ok else 0.0


class _Workspace:
    """Scratch images of one size, reused between frames: fresh multi-MB arrays are mmapped and
    page-faulted on every frame, which costs more than the arithmetic."""

    def __init__(self, h: int, w: int) -> None:
        def f32() -> F32:
            return np.empty((h, w), np.float32)

        self.normals = np.empty((3, h, w), np.float32)
        self.theta, self.lo, self.hi, self.cnt, self.inv, self.bad = (f32() for _ in range(6))
        self.s_cnt, self.s_inv, self.s_bad, self.bias, self.z_mp, self.z_work = (
            f32() for _ in range(6)
        )
        self.gauss, self.uni = f32(), f32()
        self.edges = DepthEdges(edge=np.empty((h, w), np.bool_), z_fg=f32(), z_bg=f32())
        self.band = np.empty((h, w), np.uint8)
        self.gray = np.empty((h, w), np.uint8)
        self.extra = f32()
        self.material = np.zeros((h, w), np.uint8)
        self.zeros = np.zeros((h, w), np.float32)


_LOCAL = threading.local()


def _workspace(h: int, w: int) -> _Workspace:
    """This thread's workspace for images of h × w px."""
    cache: dict[tuple[int, int], _Workspace] = _LOCAL.__dict__.setdefault("ws", {})
    if (h, w) not in cache:
        cache[(h, w)] = _Workspace(h, w)
    return cache[(h, w)]


def _rays(info: CameraInfo) -> tuple[F32, F32]:
    """Normalized image coordinates: x_n (w,) = (u − cx) / fx and y_n (h,) = (v − cy) / fy."""
    xn = ((np.arange(info.width) - info.cx) / info.fx).astype(np.float32)
    yn = ((np.arange(info.height) - info.cy) / info.fy).astype(np.float32)
    return xn, yn


def surface_geometry(depth: F32, info: CameraInfo) -> SurfaceGeometry:
    """Normals and incidence angles of a depth image (h, w) in m, from back-projected neighbours.

    Exact on planes; at a discontinuity the neighbour on the same surface (smaller jump) is used.
    """
    z = _as_depth(depth, info)
    h, w = z.shape
    planes = np.empty((3, h, w), np.float32)
    theta = np.empty((h, w), np.float32)
    _geometry_kernel(z, *_rays(info), planes, theta)
    return SurfaceGeometry(normals_cam=np.moveaxis(planes, 0, -1), incidence_rad=theta)


def _edges_into(z: F32, ws: _Workspace, jump_m: float, jump_rel: float) -> DepthEdges:
    e = ws.edges
    _prep_kernel(z, ws.lo, ws.hi, ws.cnt, ws.inv)
    cv2.erode(ws.lo, _K3, dst=e.z_fg, borderType=cv2.BORDER_REPLICATE)
    cv2.dilate(ws.hi, _K3, dst=e.z_bg, borderType=cv2.BORDER_REPLICATE)
    _edge_kernel(z, e.z_fg, e.z_bg, jump_m, jump_rel, e.edge, ws.bad)
    return e


def depth_edges(depth: F32, jump_m: float, jump_rel: float) -> DepthEdges:
    """Pixels whose 3×3 neighbourhood spans a depth jump > ``jump_m + jump_rel · z_fg``.

    z_fg/z_bg are the min/max valid depth of the neighbourhood (±inf where it has none).
    """
    z = np.ascontiguousarray(depth, np.float32)
    e = _edges_into(z, _workspace(*z.shape), jump_m, jump_rel)
    return DepthEdges(edge=e.edge.copy(), z_fg=e.z_fg.copy(), z_bg=e.z_bg.copy())


def axial_sigma(z: F32, theta: F32, p: DepthNoiseParams) -> F32:
    """Axial σ_z (m) at depth z (m) and incidence θ (rad) (arrays of one shape; see module doc)."""
    zz = np.asarray(z, np.float32)
    th = np.minimum(np.nan_to_num(np.asarray(theta, np.float32), nan=0.0), _MAX_THETA)
    s = p.axial_a_m + p.axial_b_per_m * (zz - p.axial_z0_m) ** 2 + p.axial_c_per_m * zz**2
    if p.axial_d_m15 != 0.0:
        s = s + p.axial_d_m15 / np.sqrt(zz) * th**2 / (np.pi / 2 - th) ** 2
    return np.asarray(s, np.float32)


def _multipath_into(z: F32, ws: _Workspace, p: DepthNoiseParams) -> F32:
    """Needs ``_edges_into`` first (it fills cnt, inv and bad)."""
    k = 2 * p.multipath_radius_px + 1
    for src, dst in ((ws.cnt, ws.s_cnt), (ws.inv, ws.s_inv), (ws.bad, ws.s_bad)):
        # zero padding: border windows come up short of k² valid pixels and are skipped
        cv2.boxFilter(src, -1, (k, k), dst=dst, normalize=False, borderType=cv2.BORDER_CONSTANT)
    _bias_kernel(z, ws.s_cnt, ws.s_inv, ws.s_bad, float(k * k), p.multipath_gain,
                 p.multipath_max_m, ws.bias)  # fmt: skip
    return ws.bias


def multipath_bias(depth: F32, p: DepthNoiseParams) -> F32:
    """ToF multipath depth bias (h, w) in m (≥ 0): light bouncing between the faces of a concave
    corner travels farther. Zero on planes (inverse depth is affine in pixels there) and within
    ``multipath_radius_px`` of a discontinuity, a hole or the image border."""
    z = np.ascontiguousarray(depth, np.float32)
    ws = _workspace(*z.shape)
    _edges_into(z, ws, p.edge_jump_m, p.edge_jump_rel)
    return _multipath_into(z, ws, p).copy()


@numba.njit(cache=True)
def _jitter_fly_kernel(
    z_in: F32,
    z_out: F32,
    idx: NDArray[np.int64],
    shift: F32,
    uni: F32,
    z_fg: F32,
    z_bg: F32,
    edge: B8,
    p_fly: float,
) -> None:
    h, w = z_in.shape
    for k in range(idx.shape[0]):
        v = idx[k] // w
        u = idx[k] % w
        vv = min(max(round(v + shift[k, 1]), 0), h - 1)
        uu = min(max(round(u + shift[k, 0]), 0), w - 1)
        zs = z_in[vv, uu]
        if zs > 0.0 and zs < np.inf:
            z_out[v, u] = zs
        if edge[v, u] and uni[k, 0] < p_fly:
            z_out[v, u] = z_fg[v, u] + uni[k, 1] * (z_bg[v, u] - z_fg[v, u])


def _jitter_into(
    z: F32, ws: _Workspace, rng: np.random.Generator, lateral_px: float, p_fly: float
) -> F32:
    out = ws.z_work
    np.copyto(out, z)
    if lateral_px <= 0.0 and p_fly <= 0.0:
        return out
    e = ws.edges
    cv2.dilate(e.edge.view(np.uint8), _K3, dst=ws.band)
    idx = np.flatnonzero(ws.band)
    shift = rng.standard_normal((idx.size, 2), dtype=np.float32) * np.float32(lateral_px)
    uni = rng.random((idx.size, 2), dtype=np.float32)
    _jitter_fly_kernel(z, out, idx, shift, uni, e.z_fg, e.z_bg, e.edge, p_fly)
    return out


def jitter_edges(depth: F32, rng: np.random.Generator, p: DepthNoiseParams) -> F32:
    """Lateral noise and flying pixels near discontinuities (a new float32 image).

    Pixels within 2 px of an edge take the depth of a neighbour offset by N(0, σ_L²) px per axis
    (the edge moves); then each edge pixel becomes, with probability ``flying_pixel_prob``, a
    flying pixel z_fg + λ (z_bg − z_fg), λ ~ U(0, 1).
    """
    z = np.ascontiguousarray(depth, np.float32)
    ws = _workspace(*z.shape)
    _edges_into(z, ws, p.edge_jump_m, p.edge_jump_rel)
    return _jitter_into(z, ws, rng, p.lateral_px, p.flying_pixel_prob).copy()


# ------------------------------------------------------------------------------------------------
# Per-pixel noise, quantization and holes


@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _pick(m: int, t: F32, i: int) -> np.float32:
    """Row ``i`` of the material table t (6, 4) for material m (unknown ids: OTHER), as selects
    rather than a gather, so that the caller's loop vectorizes."""
    return t[i, 1] if m == 1 else (t[i, 2] if m == 2 else (t[i, 3] if m == 3 else t[i, 0]))


@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _apply_kernel(
    z_clean: F32,
    z_work: F32,
    theta: F32,
    mat: U8,
    tab: F32,
    extra_drop: F32,
    gauss: F32,
    uni: F32,
    coef: F32,
    out: F32,
) -> None:
    """Per-pixel noise, outliers, quantization and holes; written branch-free so that it
    vectorizes. tab (6, 4): dropout, specular, 1/lobe², outlier, 2·outlier mean, σ scale per
    material; coef: a, b, z0, c, d, keep_random, graze_mid, 1/graze_w, f·B, disparity step,
    metric step, z_min, z_max (see DepthNoiseParams)."""
    h, w = z_clean.shape
    one = np.float32(1.0)
    zero = np.float32(0.0)
    half = np.float32(0.5)
    inf = np.float32(np.inf)
    a, b, z0, c, d = coef[0], coef[1], coef[2], coef[3], coef[4]
    keep_rand, g_mid, g_inv = coef[5], coef[6], coef[7]
    fb, ds, qs, lo, hi = coef[8], coef[9], coef[10], coef[11], coef[12]
    inv_ds = one / ds if ds > zero else zero
    inv_qs = one / qs if qs > zero else zero
    t_cap = np.float32(_MAX_THETA)
    half_pi = np.float32(0.5 * math.pi)
    for v in range(h):
        for u in range(w):
            zc = z_clean[v, u]
            valid = zc > zero and zc < inf
            zs = zc if valid else one
            th = theta[v, u]
            th = th if th >= zero else zero  # NaN (no normal) counts as facing the camera
            m = int(mat[v, u])
            # hole probability from independent causes
            keep = keep_rand * (one - _pick(m, tab, 0)) * (one - extra_drop[v, u])
            keep *= one - _pick(m, tab, 1) / (one + th * th * _pick(m, tab, 2))
            t = min(max((th - g_mid) * g_inv * np.float32(0.25) + half, zero), one)
            keep *= one - t * t * (np.float32(3.0) - np.float32(2.0) * t) if g_inv > zero else one
            q = one - keep
            r = uni[v, u]
            # axial noise
            tc = min(th, t_cap)
            ang = tc * tc / ((half_pi - tc) * (half_pi - tc))
            s = a + b * (zs - z0) * (zs - z0) + c * zs * zs + d / math.sqrt(zs) * ang
            zm = z_work[v, u] + s * _pick(m, tab, 5) * gauss[v, u]
            # outlier: the uniform's remainder (r − q) / p_out is again uniform
            po = _pick(m, tab, 3)
            extra = _pick(m, tab, 4) * (r - q) / po
            zm = zm + extra if (r >= q and r < q + po) else zm
            # quantization in disparity, then in metric steps (a step of 0 is off)
            disp = math.floor(fb / zm * inv_ds + half) * ds
            zm = fb / disp if inv_ds > zero else zm
            zq = math.floor(zm * inv_qs + half) * qs
            zm = zq if inv_qs > zero else zm
            ok = valid and r >= q and zm >= lo and zm <= hi and zm > zero
            out[v, u] = zm if ok else np.float32(np.nan)


def _texture_into(color: U8, p: DepthNoiseParams, ws: _Workspace) -> F32:
    """Hole probability (h, w) of passive stereo on texture-less colour regions."""
    cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY, dst=ws.gray)
    cv2.Sobel(ws.gray, cv2.CV_32F, 1, 0, dst=ws.lo, ksize=3, scale=0.125)  # grey levels per px
    cv2.Sobel(ws.gray, cv2.CV_32F, 0, 1, dst=ws.hi, ksize=3, scale=0.125)
    np.abs(ws.lo, out=ws.lo)
    np.abs(ws.hi, out=ws.hi)
    np.add(ws.lo, ws.hi, out=ws.lo)
    cv2.boxFilter(ws.lo, -1, (7, 7), dst=ws.extra)
    ws.extra *= np.float32(-1.0 / p.texture_ref)
    ws.extra += np.float32(1.0)
    np.clip(ws.extra, 0.0, 1.0, out=ws.extra)
    ws.extra *= np.float32(p.textureless_dropout)
    return ws.extra


def _as_depth(depth: F32, info: CameraInfo) -> F32:
    z = np.ascontiguousarray(depth, dtype=np.float32)
    if z.shape != (info.height, info.width):
        raise ValueError(f"depth {z.shape} does not match camera info {info.height}×{info.width}")
    return z


def _tables(p: DepthNoiseParams) -> tuple[F32, F32]:
    """Material table (6, 4) and coefficients (13,) of the apply kernel."""
    mats = p.materials + (_NEUTRAL,) * (len(Material) - len(p.materials))
    tab = np.array(
        [
            [r.dropout for r in mats],
            [r.specular_dropout for r in mats],
            [1.0 / r.specular_lobe_rad**2 for r in mats],
            [r.outlier for r in mats],
            [2.0 * r.outlier_mean_m for r in mats],
            [r.noise_scale for r in mats],
        ],
        np.float32,
    )
    graze = p.grazing_angle_rad is not None
    coef = np.array(
        [
            p.axial_a_m, p.axial_b_per_m, p.axial_z0_m, p.axial_c_per_m, p.axial_d_m15,
            1.0 - p.dropout, p.grazing_angle_rad if graze else 0.0,
            1.0 / p.grazing_width_rad if graze else 0.0,
            p.quant_fb_px_m, p.quant_disparity_px, p.quant_step_m, p.z_min_m, p.z_max_m,
        ],
        np.float32,
    )  # fmt: skip
    return tab, coef


def corrupt_depth(
    depth: F32,
    info: CameraInfo,
    rng: np.random.Generator,
    params: DepthNoiseParams,
    material: U8 | None = None,
    color: U8 | None = None,
) -> F32:
    """Realistic depth (h, w) float32 in m, NaN for no return, from a clean depth (h, w) in m.

    ``material`` (h, w) uint8 holds :class:`Material` ids (None: all OTHER). ``color`` (h, w, 3)
    uint8 RGB is needed only for texture-less holes (``params.textureless_dropout > 0``).
    Non-finite or non-positive clean depth means "nothing there" and stays NaN.
    """
    z = _as_depth(depth, info)
    h, w = z.shape
    p = params
    ws = _workspace(h, w)
    if material is None:
        mat = ws.material
    else:
        mat = np.ascontiguousarray(material, dtype=np.uint8)
        if mat.shape != (h, w):
            raise ValueError(f"material {mat.shape} does not match depth {z.shape}")
    _geometry_kernel(z, *_rays(info), ws.normals, ws.theta)
    z_work = z
    if p.multipath_gain > 0.0 or p.lateral_px > 0.0 or p.flying_pixel_prob > 0.0:
        _edges_into(z, ws, p.edge_jump_m, p.edge_jump_rel)
        if p.multipath_gain > 0.0:
            z_work = np.add(z, _multipath_into(z, ws, p), out=ws.z_mp)
        z_work = _jitter_into(z_work, ws, rng, p.lateral_px, p.flying_pixel_prob)
    extra = ws.zeros
    if p.textureless_dropout > 0.0:
        if color is None:
            raise ValueError("texture-less holes need the colour image (color=None given)")
        extra = _texture_into(color, p, ws)
    rng.standard_normal(dtype=np.float32, out=ws.gauss)
    rng.random(dtype=np.float32, out=ws.uni)
    out = np.empty((h, w), np.float32)
    tab, coef = _tables(p)
    _apply_kernel(z, z_work, ws.theta, mat, tab, extra, ws.gauss, ws.uni, coef, out)
    return out


@numba.njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _color_kernel(c: U8, gain: float, sigma: float, noise: F32, out: U8) -> None:
    """out = clip(round(gain · c + σ · n), 0, 255), one noise sample per pixel for all channels."""
    h, w, _ = c.shape
    g = np.float32(gain)
    s = np.float32(sigma)
    for v in range(h):
        for u in range(w):
            n = s * noise[v, u] + np.float32(0.5)
            for k in range(3):
                x = g * np.float32(c[v, u, k]) + n
                out[v, u, k] = np.uint8(min(max(x, np.float32(0.0)), np.float32(255.0)))


def corrupt_color(color: U8, rng: np.random.Generator, params: ColorNoiseParams) -> U8:
    """Noisy colour (h, w, 3) uint8 from a clean render: exposure gain, motion blur, noise.

    The noise is luminance noise: one sample per pixel, added to the three channels.
    """
    c = np.asarray(color)
    if c.ndim != 3 or c.shape[2] != 3 or c.dtype != np.uint8:
        raise ValueError(f"color must be (h, w, 3) uint8, got {c.shape} {c.dtype}")
    p = params
    if p.sigma_levels <= 0.0 and p.exposure_sigma <= 0.0 and p.blur_px <= 0.0:
        return c.copy()
    gain = 1.0 + p.exposure_sigma * rng.standard_normal() if p.exposure_sigma > 0.0 else 1.0
    if p.blur_px > 0.0:
        n = max(round(p.blur_px), 1)
        k = np.zeros((2 * n + 1, 2 * n + 1), np.float32)
        a = rng.uniform(0.0, np.pi)
        t = np.linspace(-n / 2, n / 2, 2 * n + 1)
        k[np.round(n + t * np.sin(a)).astype(int), np.round(n + t * np.cos(a)).astype(int)] = 1.0
        c = np.asarray(cv2.filter2D(c, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT), np.uint8)
    ws = _workspace(c.shape[0], c.shape[1])
    if p.sigma_levels > 0.0:
        rng.standard_normal(dtype=np.float32, out=ws.gauss)
    noise = ws.gauss if p.sigma_levels > 0.0 else ws.zeros
    out = np.empty_like(c)
    _color_kernel(np.ascontiguousarray(c), gain, p.sigma_levels, noise, out)
    return out


def corrupt_rgbd(
    color: U8,
    depth: F32,
    info: CameraInfo,
    rng: np.random.Generator,
    params: CameraNoiseParams,
    material: U8 | None = None,
) -> tuple[U8, F32]:
    """Noisy (color (h, w, 3) uint8, depth (h, w) float32 m with NaN holes) from a clean render.

    Texture-less holes are decided on the clean colour. Same generator state → same output.
    """
    d = corrupt_depth(depth, info, rng, params.depth, material=material, color=color)
    c = corrupt_color(color, rng, params.color)
    return c, d


def corrupt_frame(
    frame: RGBDFrame, rng: np.random.Generator, params: CameraNoiseParams,
    material: U8 | None = None,
) -> RGBDFrame:  # fmt: skip
    """:func:`corrupt_rgbd` on a clean frame; pose, stamp and camera name are kept."""
    color, depth = corrupt_rgbd(frame.color, frame.depth, frame.info, rng, params, material)
    return RGBDFrame(color=color, depth=depth, info=frame.info, T_world_cam=frame.T_world_cam,
                     stamp=frame.stamp, camera=frame.camera)  # fmt: skip
