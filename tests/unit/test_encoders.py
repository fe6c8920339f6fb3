"""Joint encoder model, and the read → corrupt → filter → delay pipeline it plugs into."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kittingbot.sensors.encoders import (
    CLEAN_ENCODER,
    GRIPPER_ENCODER,
    IIWA_ENCODER,
    EncoderModel,
    EncoderParams,
    quantize,
)

NAMES = tuple(f"iiwa_joint_{i}" for i in range(1, 8))


def test_clean_encoder_is_identity() -> None:
    enc = EncoderModel(NAMES, CLEAN_ENCODER, np.random.default_rng(0))
    q = np.linspace(-1.0, 1.0, 7)
    qd = np.linspace(0.1, 0.7, 7)
    js = enc.read(q, 0.5, qd)
    assert np.array_equal(js.position, q) and np.array_equal(js.velocity, qd)
    assert js.names == NAMES and js.stamp == 0.5


def test_quantization_step() -> None:
    step = 2 * math.pi / 2**20
    noiseless = EncoderParams(step=step, noise_counts=0.0)
    enc = EncoderModel(NAMES, noiseless, np.random.default_rng(0))
    q = np.random.default_rng(1).uniform(-2.0, 2.0, 7)
    js = enc.read(q, 0.0)
    counts = js.position / step
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    assert np.abs(js.position - q).max() <= step / 2 + 1e-15
    # a sweep over one step: exactly two distinct readings, one step apart
    base = 1000.3 * step
    vals = {float(enc.read(np.full(7, base + d), 0.0).position[0])
            for d in np.linspace(0, 0.9 * step, 20)}  # fmt: skip
    assert len(vals) == 2 and max(vals) - min(vals) == pytest.approx(step)
    assert np.allclose(quantize(np.array([0.26, -0.26]), 0.1), [0.3, -0.3])


def test_noise_sigma_in_counts() -> None:
    p = EncoderParams(step=1e-3, noise_counts=3.0)
    enc = EncoderModel(NAMES, p, np.random.default_rng(2))
    q = np.full(7, 0.5)
    res = np.array([enc.read(q, 0.001 * k).position - q for k in range(400)]).ravel()
    expected = math.sqrt((3.0 * 1e-3) ** 2 + 1e-3**2 / 12)  # noise plus rounding
    assert abs(res.std() / expected - 1.0) < 0.05


def test_velocity_from_filtered_differences() -> None:
    enc = EncoderModel(NAMES, IIWA_ENCODER, np.random.default_rng(3))
    dt, v = 0.001, 0.4
    js = enc.read(np.zeros(7), 0.0)
    assert np.array_equal(js.velocity, np.zeros(7))
    for k in range(1, 300):  # constant velocity ramp: the filter converges to the slope
        js = enc.read(np.full(7, v * k * dt), k * dt)
    assert np.allclose(js.velocity, v, rtol=0.02)
    # lag: after a step in velocity the reading reaches 63 % after ≈ one time constant
    enc.reset()
    tau = 1 / (2 * math.pi * 50.0)
    q, vel = 0.0, []
    for k in range(100):
        q += v * dt
        vel.append(enc.read(np.full(7, q), k * dt).velocity[0])
    k63 = next(i for i, x in enumerate(vel) if x > 0.63 * v)
    assert abs(k63 * dt - tau) < 2 * dt


def test_per_joint_params_and_seeds() -> None:
    names = ("finger_left", "ptu_pan")
    enc = EncoderModel(names, (GRIPPER_ENCODER, IIWA_ENCODER), np.random.default_rng(4))
    js = enc.read(np.array([0.01234567, 0.5]), 0.0)
    assert js.position[0] == pytest.approx(round(js.position[0] / 1e-4) * 1e-4)
    with pytest.raises(ValueError, match="params"):
        EncoderModel(names, (GRIPPER_ENCODER,), np.random.default_rng(0))

    def run(seed: int) -> np.ndarray:
        e = EncoderModel(NAMES, IIWA_ENCODER, np.random.default_rng(seed))
        return np.array([e.read(np.full(7, 0.3), 0.001 * k).position for k in range(5)])

    assert np.array_equal(run(1), run(1)) and not np.array_equal(run(1), run(2))
