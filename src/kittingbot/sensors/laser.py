"""Planar safety laser scanner model after the SICK S300 (the KMR iiwa's corner scanners).

The simulator casts one ray per beam along :func:`beam_directions_laser` from the scanner site and
passes the clean ranges (and optionally per-beam reflectivity) to :func:`corrupt_scan`, which adds
range noise, drops returns from dark surfaces at range and returns NaN beyond the range limits.

SICK S300 figures (operating instructions 8010948): 270° scan field, 0.5° angular resolution,
measurement data up to about 30 m, protective field range up to 3 m (S300 Expert) specified for
targets of 1.8 % remission (black), general safety supplement 100 mm. The range noise σ and the
scan period are assumptions consistent with those figures, not datasheet values.

Dark surfaces: for a Lambertian target the returned power falls as ρ / r², so the detection range
grows as √ρ; a beam is detected with probability 1 / (1 + exp((r − r_det(ρ)) / w)), with
r_det(ρ) = ``dark_range_ref_m`` · √(ρ / ``dark_reflectivity_ref``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import InputError
from kittingbot.core.records import LaserScan

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]


@dataclass(frozen=True)
class LaserParams:
    """Scanner geometry and noise (m, rad, s).

    Beams span ``fov_rad`` centred on the scanner's x axis at ``resolution_rad`` steps (both ends
    included). ``reflectivity_by_material`` gives the diffuse reflectivity at the laser wavelength
    per :class:`kittingbot.sensors.depth_noise.Material` id (OTHER, METAL, RUBBER, PLASTIC), used
    when the simulator reports materials rather than reflectivities. ``dark_range_ref_m = inf``
    turns dark-surface dropouts off.
    """

    fov_rad: float = math.radians(270.0)
    resolution_rad: float = math.radians(0.5)
    range_min_m: float = 0.1
    range_max_m: float = 30.0
    range_sigma_m: float = 0.02
    dropout: float = 0.0
    dark_reflectivity_ref: float = 0.018
    dark_range_ref_m: float = 3.0
    dark_edge_width_m: float = 0.3
    scan_period_s: float = 0.04
    # assumptions: painted walls/furniture ≈ 0.5, machined metal diffuse part ≈ 0.3, black
    # rubber ≈ 0.03, grey plastic (KLT boxes) ≈ 0.4
    reflectivity_by_material: tuple[float, ...] = (0.5, 0.3, 0.03, 0.4)

    @property
    def n_beams(self) -> int:
        """Number of beams (541 for 270° at 0.5°)."""
        return round(self.fov_rad / self.resolution_rad) + 1

    @property
    def angle_min(self) -> float:
        """Angle of the first beam (rad) about the scanner z axis."""
        return -0.5 * (self.n_beams - 1) * self.resolution_rad


SICK_S300 = LaserParams(
    fov_rad=math.radians(270.0),
    resolution_rad=math.radians(0.5),
    range_min_m=0.05,
    range_max_m=30.0,
    range_sigma_m=0.02,
    scan_period_s=0.08,
)
"""SICK S300 Expert: 270°, 0.5° (541 beams), 80 ms scan, 30 m distance-measuring range (its
datasheet, robots/kmr_iiwa/SOURCES.md [S5]); the 0.05 m minimum range and σ = 20 mm are
assumptions."""

CLEAN_LASER = LaserParams(
    range_min_m=0.0, range_max_m=math.inf, range_sigma_m=0.0, dark_range_ref_m=math.inf
)
"""Same geometry, no noise, no dropouts, no range limits: output == input."""


LASER_MODELS: dict[str, LaserParams] = {"sick_s300": SICK_S300}
"""The scanner models a robot description can name."""


def laser_model(name: str) -> LaserParams:
    """The scanner model called ``name`` (one line naming the known ones if there is none)."""
    if name not in LASER_MODELS:
        raise InputError(f"unknown laser model '{name}' (known: {', '.join(LASER_MODELS)})")
    return LASER_MODELS[name]


def beam_angles(params: LaserParams) -> F64:
    """Beam angles (n,) in rad about the scanner z axis, 0 along its x axis, increasing CCW."""
    return params.angle_min + params.resolution_rad * np.arange(params.n_beams, dtype=np.float64)


def beam_directions_laser(params: LaserParams) -> F64:
    """Unit beam directions (n, 3) in the scanner frame (x = beam angle 0, z up)."""
    a = beam_angles(params)
    return np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)


def reflectivity_from_material(material: NDArray[np.integer], params: LaserParams) -> F64:
    """Per-beam reflectivity (n,) from material ids (n,) (unknown ids count as OTHER)."""
    table = np.asarray(params.reflectivity_by_material, np.float64)
    m = np.asarray(material, np.int64)
    known = (m >= 0) & (m < table.size)
    return np.asarray(np.where(known, table[np.clip(m, 0, table.size - 1)], table[0]), np.float64)


def detection_probability(ranges_m: F64, reflectivity: F64, params: LaserParams) -> F64:
    """Probability (n,) that a beam returns from a target at ``ranges_m`` of ``reflectivity``."""
    if not math.isfinite(params.dark_range_ref_m):
        return np.ones_like(np.asarray(ranges_m, np.float64))
    r_det = params.dark_range_ref_m * np.sqrt(
        np.maximum(reflectivity, 0.0) / params.dark_reflectivity_ref
    )
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp((ranges_m - r_det) / params.dark_edge_width_m))


def corrupt_scan(
    ranges_true: F64 | F32,
    rng: np.random.Generator,
    params: LaserParams,
    T_base_laser: F64,
    stamp: float,
    reflectivity: F64 | None = None,
    name: str = "",
) -> LaserScan:
    """A realistic scan from clean ranges (n,) in m (inf, NaN or negative = no hit).

    ``reflectivity`` (n,) in [0, 1] per beam (None: ``reflectivity_by_material[OTHER]``).
    Same generator state → same scan.
    """
    r = np.asarray(ranges_true, np.float64)
    if r.shape != (params.n_beams,):
        raise ValueError(f"ranges {r.shape} do not match the {params.n_beams} beams of the scanner")
    rho = (
        np.full(r.shape, params.reflectivity_by_material[0])
        if reflectivity is None
        else np.asarray(reflectivity, np.float64)
    )
    if rho.shape != r.shape:
        raise ValueError(f"reflectivity {rho.shape} does not match ranges {r.shape}")
    hit = np.isfinite(r) & (r >= 0.0)
    r_hit = np.where(hit, r, 0.0)
    noise = rng.standard_normal(r.shape)
    u = rng.random(r.shape)
    detected = hit & (u < (1.0 - params.dropout) * detection_probability(r_hit, rho, params))
    meas = r_hit + params.range_sigma_m * noise
    in_range = (r_hit >= params.range_min_m) & (r_hit <= params.range_max_m)  # optics: true r
    ok = detected & in_range & (meas > 0.0)
    ranges = np.where(ok, meas, np.nan).astype(np.float32)
    return LaserScan(
        ranges=ranges,
        angle_min=params.angle_min,
        angle_increment=params.resolution_rad,
        range_min=params.range_min_m,
        range_max=params.range_max_m,
        T_base_laser=np.asarray(T_base_laser, np.float64).copy(),
        stamp=stamp,
        name=name,
    )
