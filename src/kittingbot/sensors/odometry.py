"""Wheel odometry of the Mecanum base (KMP 200 omniMove): it drifts.

The measured body twist is

    twist_meas = (1 + s) ⊙ twist_true + σ_slip(twist_true) ⊙ n(t) + g(twist_true) · b(t)

with s a per-robot scale (calibration) error drawn once per model, n(t) a unit Gauss–Markov slip
process (correlation time ``slip_tau_s``) whose σ grows with speed and yaw rate, and b(t) a slowly
varying Gauss–Markov bias (time constant ``bias_tau_s``) gated by g ∈ [0, 1], which is 0 when the
base stands still (encoders that do not turn report no motion). The pose is the exact SE(2)
integral of the measured twist, so the pose error accumulates with distance travelled and never
decreases by itself; with every σ zero the odometry equals the true pose.

The default magnitudes are assumptions typical of Mecanum platforms (roller slip makes lateral and
yaw errors larger than longitudinal ones); no KMP 200 odometry figure is published.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import InputError
from kittingbot.core.records import Odometry

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class OdometryParams:
    """Drift parameters; triples are per axis (vx, vy, wz) of the base frame.

    scale_sigma: σ of the relative scale error s (drawn once). slip_rel: slip σ per unit speed
    (translation axes: per m/s of planar speed; yaw: per rad/s of yaw rate). slip_from_yaw_m:
    extra translational slip σ (m/s) per rad/s of yaw rate; slip_from_speed_rad_per_m: extra yaw
    slip σ (rad/s) per m/s of speed. bias_sigma: stationary σ of the bias (m/s, m/s, rad/s).
    The bias gate reaches 1 at ``gate_speed_mps`` or ``gate_yaw_rate_radps``.
    """

    scale_sigma: tuple[float, float, float] = (0.01, 0.02, 0.015)
    slip_rel: tuple[float, float, float] = (0.02, 0.04, 0.03)
    slip_from_yaw_m: float = 0.01
    slip_from_speed_rad_per_m: float = 0.01
    slip_tau_s: float = 0.2
    bias_sigma: tuple[float, float, float] = (0.002, 0.002, 0.003)
    bias_tau_s: float = 60.0
    gate_speed_mps: float = 0.05
    gate_yaw_rate_radps: float = 0.05


KMP200_ODOMETRY = OdometryParams()
"""Default drift of the KMR iiwa's Mecanum base (assumptions, see module doc)."""

CLEAN_ODOMETRY = OdometryParams(
    scale_sigma=(0.0, 0.0, 0.0),
    slip_rel=(0.0, 0.0, 0.0),
    slip_from_yaw_m=0.0,
    slip_from_speed_rad_per_m=0.0,
    bias_sigma=(0.0, 0.0, 0.0),
)
"""No drift: the odometry pose is the true pose integrated from the true twist."""

ODOMETRY_MODELS: dict[str, OdometryParams] = {"kmp200": KMP200_ODOMETRY}
"""The odometry drift models a robot description can name."""


def odometry_model(name: str) -> OdometryParams:
    """The odometry model called ``name`` (one line naming the known ones if there is none)."""
    if name not in ODOMETRY_MODELS:
        raise InputError(f"unknown odometry model '{name}' (known: {', '.join(ODOMETRY_MODELS)})")
    return ODOMETRY_MODELS[name]


def wrap_angle(a: float) -> float:
    """Angle in (−π, π]."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


def integrate_se2(pose: F64, twist_base: F64, dt: float) -> F64:
    """Pose (x, y, yaw) after moving with a constant body twist (vx, vy, wz) for ``dt`` s."""
    x, y, yaw = pose
    vx, vy, wz = twist_base
    phi = wz * dt
    if abs(phi) < 1e-9:
        dx, dy = vx * dt, vy * dt
    else:
        s, c = math.sin(phi), math.cos(phi)
        dx = (vx * s + vy * (c - 1.0)) / wz
        dy = (vx * (1.0 - c) + vy * s) / wz
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([x + cy * dx - sy * dy, y + sy * dx + cy * dy, wrap_angle(yaw + phi)])


@dataclass
class OdometryModel:
    """Stateful drifting odometry. ``update`` once per control step with the true body twist.

    The pose is in the odometry frame, which coincides with the world at the pose given to
    ``reset`` (or at construction). State: pose, stamp, slip process, bias (the scale error is a
    property of the robot and survives ``reset``).
    """

    params: OdometryParams
    rng: np.random.Generator
    pose: F64 = field(default_factory=lambda: np.zeros(3))
    stamp: float = 0.0

    def __post_init__(self) -> None:
        p = self.params
        self.pose = np.asarray(self.pose, np.float64).copy()
        self._scale = np.asarray(p.scale_sigma) * self.rng.standard_normal(3)
        self._slip = self.rng.standard_normal(3)  # unit Gauss–Markov state, stationary start
        self._bias = np.asarray(p.bias_sigma) * self.rng.standard_normal(3)
        self.distance_m = 0.0

    def reset(self, pose: F64) -> None:
        """Restart the odometry at ``pose`` (x, y, yaw); distance travelled restarts at 0."""
        self.pose = np.asarray(pose, np.float64).copy()
        self.distance_m = 0.0

    def update(self, true_twist_base: F64, dt: float) -> Odometry:
        """Advance by ``dt`` s with the true body twist (vx, vy, wz) (3,); returns the reading."""
        v = np.asarray(true_twist_base, np.float64)
        if v.shape != (3,) or not np.isfinite(v).all():
            raise ValueError(f"true_twist_base must be 3 finite numbers, got {v}")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}")
        p = self.params
        speed = math.hypot(v[0], v[1])
        yaw_rate = abs(v[2])
        slip_sigma = np.array([
            p.slip_rel[0] * speed + p.slip_from_yaw_m * yaw_rate,
            p.slip_rel[1] * speed + p.slip_from_yaw_m * yaw_rate,
            p.slip_rel[2] * yaw_rate + p.slip_from_speed_rad_per_m * speed,
        ])  # fmt: skip
        self._slip = _gauss_markov(self._slip, 1.0, p.slip_tau_s, dt, self.rng)
        self._bias = _gauss_markov(self._bias, np.asarray(p.bias_sigma), p.bias_tau_s, dt, self.rng)
        gate = min(1.0, max(speed / p.gate_speed_mps, yaw_rate / p.gate_yaw_rate_radps))
        meas = (1.0 + self._scale) * v + slip_sigma * self._slip + gate * self._bias
        self.pose = integrate_se2(self.pose, meas, dt)
        self.stamp += dt
        self.distance_m += speed * dt
        return Odometry(pose=self.pose.copy(), twist_base=meas, stamp=self.stamp)


def _gauss_markov(
    x: F64, sigma: float | F64, tau: float, dt: float, rng: np.random.Generator
) -> F64:
    """Exact step of a stationary first-order Gauss–Markov process of σ ``sigma`` (draws 3)."""
    a = math.exp(-dt / tau)
    return np.asarray(a * x + np.asarray(sigma) * math.sqrt(1.0 - a * a) * rng.standard_normal(3))
