"""Suite ``sim``: speed of the twin — scene build, physics real-time factor, RGB-D frame cost.

Figures of the foundation issue: real-time factor ≥ 20 headless on one core, one 640×480 RGB-D
frame rendered and corrupted ≤ 100 ms, scene build ≤ 3 s. Every number is measured here, on the
showcase scenario, with fixed seeds.
"""

from __future__ import annotations

import time

import numpy as np
from rich.console import Console

from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config import load_scenario
from kittingbot.core.records import JointTrajectory
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.world import build_world

RTF_SIM_SECONDS = 10.0
FRAMES_PER_CAMERA = 20


def _arm_sweep(sim: Simulation, duration: float) -> JointTrajectory:
    """A slow sinusoidal sweep of every arm joint about its current position (keeps it busy)."""
    q0 = sim.arm.position(sim.data)
    t = np.linspace(0.0, duration, 200)
    amp = np.deg2rad(np.array([20, 10, 20, 10, 20, 10, 20.0]))
    w = 2 * np.pi / duration
    pos = q0 + amp * np.sin(w * t)[:, None]
    vel = amp * w * np.cos(w * t)[:, None]
    return JointTrajectory(sim.arm.joints, t, pos, vel)


def run(n: int | None, seed: int, console: Console) -> SuiteResult:
    """Build time over ``n`` seeds (default 5), then RTF and frame times on seed ``seed``."""
    n = n or 5
    sc = load_scenario("showcase")
    build = []
    world = None
    for k in range(n):
        world = build_world(sc, seed + k)
        build.append(world.build_seconds)
    assert world is not None
    world = build_world(sc, seed)
    sim = Simulation(world, seed=seed)
    sim.step(0.2)  # warm-up
    sim.arm.follow(_arm_sweep(sim, RTF_SIM_SECONDS), sim.time)
    sim.base.set_command(np.array([0.3, 0.0, 0.1]))
    t0 = time.perf_counter()
    sim.step(RTF_SIM_SECONDS)
    wall = time.perf_counter() - t0
    rtf = RTF_SIM_SECONDS / wall
    frame_ms: dict[str, list[float]] = {}
    for cam in sim.cameras:
        sim.rgbd(cam)  # warm-up (GL context, numba kernels)
        times = []
        for _ in range(FRAMES_PER_CAMERA):
            sim.step(0.05)
            t0 = time.perf_counter()
            sim.rgbd(cam)
            times.append((time.perf_counter() - t0) * 1e3)
        frame_ms[cam] = times
    sim.close()
    b, p, w = summary(build), summary(frame_ms["ptss_rgbd"]), summary(frame_ms["wrist_rgbd"])
    metrics: dict[str, float | int] = {
        "scene_build_s_median": b["median"],
        "scene_build_s_max": b["max"],
        "real_time_factor": rtf,
        "ptss_frame_ms_median": p["median"],
        "ptss_frame_ms_p95": p["p95"],
        "wrist_frame_ms_median": w["median"],
        "wrist_frame_ms_p95": w["p95"],
    }
    details: dict[str, object] = {
        "scenario": "showcase",
        "rtf_sim_seconds": RTF_SIM_SECONDS,
        "rtf_load": "arm sweeping all joints, base driving at 0.3 m/s + 0.1 rad/s, workers walking",
        "frames_per_camera": FRAMES_PER_CAMERA,
        "nbody": world.model.nbody,
        "ngeom": world.model.ngeom,
        "nv": world.model.nv,
    }
    return SuiteResult("sim", n, seed, metrics, details)
