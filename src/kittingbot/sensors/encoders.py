"""Joint encoders: quantized, slightly noisy positions and velocities from filtered differences.

Position: the true joint value plus Gaussian noise (σ in counts), rounded to the encoder step.
Velocity: finite differences of the measured positions through a first-order low-pass filter of
cut-off ``velocity_cutoff_hz`` (the first reading reports zero velocity); with
``velocity_cutoff_hz=None`` the true velocity is passed through (clean preset only).

Resolution: KUKA does not publish the LBR iiwa's joint encoder resolution; 2^20 counts per
revolution at the joint output (≈ 6 µrad) is an assumption in the range of the absolute
encoders used on such arms. The pan-tilt unit assumes 2^14 counts/rev and the gripper fingers
0.1 mm steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import InputError
from kittingbot.core.records import JointState

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class EncoderParams:
    """step: quantization step in joint units (rad or m; 0 = none). noise_counts: σ of the
    position noise in steps (so no noise without a step). velocity_cutoff_hz: low-pass cut-off
    of the differenced velocity (None = pass the true velocity through)."""

    step: float = 2.0 * math.pi / 2**20
    noise_counts: float = 0.5
    velocity_cutoff_hz: float | None = 50.0


IIWA_ENCODER = EncoderParams()
PTU_ENCODER = EncoderParams(step=2.0 * math.pi / 2**14, noise_counts=0.3, velocity_cutoff_hz=20.0)
GRIPPER_ENCODER = EncoderParams(step=1e-4, noise_counts=0.3, velocity_cutoff_hz=20.0)
CLEAN_ENCODER = EncoderParams(step=0.0, noise_counts=0.0, velocity_cutoff_hz=None)
"""No quantization, no noise, true velocity: output == input."""

ENCODER_MODELS: dict[str, EncoderParams] = {"iiwa": IIWA_ENCODER, "ptu": PTU_ENCODER}
"""The joint encoder models a robot description can name."""


def encoder_model(name: str) -> EncoderParams:
    """The encoder model called ``name`` (one line naming the known ones if there is none)."""
    if name not in ENCODER_MODELS:
        raise InputError(f"unknown encoder model '{name}' (known: {', '.join(ENCODER_MODELS)})")
    return ENCODER_MODELS[name]


def quantize(q: F64, step: float | F64) -> F64:
    """Round joint values (n,) to multiples of ``step`` (scalar or (n,)); step 0 = identity."""
    q = np.asarray(q, np.float64)
    st = np.broadcast_to(np.asarray(step, np.float64), q.shape)
    return np.where(st > 0, np.round(q / np.where(st > 0, st, 1.0)) * st, q)


@dataclass
class EncoderModel:
    """Stateful encoder bank for the joints ``names`` (one params record per joint, or one
    shared by all). ``read`` once per sample with the true positions (and velocities)."""

    names: tuple[str, ...]
    params: EncoderParams | tuple[EncoderParams, ...]
    rng: np.random.Generator
    _q_prev: F64 | None = field(default=None, init=False, repr=False)
    _t_prev: float = field(default=0.0, init=False, repr=False)
    _qd: F64 = field(default_factory=lambda: np.zeros(0), init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        per = self.params if isinstance(self.params, tuple) else (self.params,) * n
        if len(per) != n:
            raise ValueError(f"{len(per)} encoder params for {n} joints")
        self._step = np.array([p.step for p in per])
        self._sigma = np.array([p.noise_counts * p.step for p in per])
        self._cutoff = np.array(
            [np.nan if p.velocity_cutoff_hz is None else p.velocity_cutoff_hz for p in per]
        )
        self._qd = np.zeros(n)

    def reset(self) -> None:
        """Forget the previous sample (the next reading reports zero differenced velocity)."""
        self._q_prev = None
        self._qd = np.zeros(len(self.names))

    def read(self, q_true: F64, stamp: float, qd_true: F64 | None = None) -> JointState:
        """Encoder reading at ``stamp`` (s) of the true positions (n,) (rad or m).

        ``qd_true`` (n,) is required only for joints whose velocity is passed through.
        """
        q = np.asarray(q_true, np.float64)
        n = len(self.names)
        if q.shape != (n,) or not np.isfinite(q).all():
            raise ValueError(f"q_true must be {n} finite joint values, got shape {q.shape}")
        noise = self._sigma * self.rng.standard_normal(n)
        q_meas = quantize(q + noise, self._step)
        passthrough = np.isnan(self._cutoff)
        if passthrough.any() and qd_true is None:
            raise ValueError("qd_true is needed for joints whose velocity is passed through")
        if self._q_prev is not None and stamp > self._t_prev:
            dt = stamp - self._t_prev
            raw = (q_meas - self._q_prev) / dt
            tau = 1.0 / (2.0 * np.pi * np.where(passthrough, 1.0, self._cutoff))
            alpha = dt / (dt + tau)
            self._qd = self._qd + alpha * (raw - self._qd)
        vel = np.where(passthrough, np.asarray(qd_true if qd_true is not None else 0.0), self._qd)
        self._q_prev, self._t_prev = q_meas, stamp
        return JointState(
            names=self.names, position=q_meas, velocity=np.asarray(vel, np.float64), stamp=stamp
        )
