"""Suite ``grasp``: does the twin's gripper hold the parts? Physics check with a free gripper.

Each trial builds a seeded :class:`FreeGripperWorld` (a KLT with its parts settled), takes a
ground-truth grasp, approaches from the top, closes with the full grip force, lifts the part
``LIFT_HEIGHT`` and holds it ``HOLD_TIME``. Success: both pads still touch the part and the part
moved with the gripper (its origin's drift in the TCP frame since closing ≤ ``MAX_DRIFT``).
Targets of the issue: each support variant held ≥ 49/50 from its slot; the pipe held near its
middle and slipping measurably more often at its widest bend (the paper's failed run 1).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import Enum

import numpy as np
from rich.console import Console

from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config.robot import load_robot
from kittingbot.core.rng import make_rng
from kittingbot.core.transforms import invert, rotation_angle
from kittingbot.sim.free_gripper import (
    FreeGripperWorld,
    GripStatus,
    PartTruth,
    TrueGrasp,
    pipe_grasp_candidates,
    pipe_of,
    support_grasp,
)

ROBOT = load_robot()
"""The robot the suite measures (the showcase's)."""

LIFT_HEIGHT = 0.20
"""m, straight up after closing."""
HOLD_TIME = 5.0
"""s held in the air."""
MAX_DRIFT = 0.01
"""m, largest drift of the part's origin in the TCP frame that still counts as held."""
SLIP_DRIFT = 0.001
"""m: a part whose origin moved this much in the TCP frame (held or not) has slipped."""
APPROACH_HEIGHT = 0.10
"""m above the grasp of the pre-grasp pose (along −approach)."""
APPROACH_SPEED = 0.08
LIFT_SPEED = 0.10
"""m/s of the TCP on the final approach and on the lift."""
SUPPORT_CLEARANCES = (0.004, 0.003, 0.002)
"""m per side between a pad and a support when the open fingers descend, widest that fits first
(beside a 55 mm ES2 flange at 80 mm pitch only 0–5 mm per side are free)."""
PIPE_CLEARANCE = 0.010
"""m per side between a pad and the hose when the open fingers descend."""
CHECK_MARGIN = 0.0015
"""m per side added to the opening when checking that the fingers fit (covers tracking lag)."""
PIPE_COUNT = 3
"""pipes in the pile of a pipe trial (fewer than the showcase's 6: keeps trials fast)."""
VARIANTS = ("es1", "es2")
PIPE_SITES = ("middle", "bend")


class Failure(Enum):
    """Why a trial did not hold its part (``NONE`` when it did)."""

    NONE = ""
    NO_ROOM = "no_room"
    APPROACH_BLOCKED = "approach_blocked"
    NOT_CLOSED = "not_closed"
    LEFT_FINGERS = "left_fingers"
    DRIFTED = "drifted"


@dataclass(frozen=True)
class HoldTrial:
    """One grasp-lift-hold trial.

    ``held``: success (see module docstring); otherwise ``failure`` and ``reason`` say why.
    ``grip_width`` (m) and ``grip_status`` after closing (gripper feedback only). Measured in the
    TCP frame from closing to the end of the hold: ``drift`` (m) of the part's origin,
    ``rotation`` (rad) of the part; ``slip`` (m): drift of the grasped material point during the
    hold only. ``in_fingers``: both pads touch the part at the end (truth); ``feedback_held``:
    the gripper's own verdict then. ``wall_s`` wall time of the trial (build included), ``sim_s``
    its simulated time. NaN where the trial stopped before the quantity existed.
    """

    label: str
    seed: int
    held: bool
    failure: Failure
    reason: str
    grip_width: float = float("nan")
    grip_status: str = ""
    drift: float = float("nan")
    rotation: float = float("nan")
    slip: float = float("nan")
    in_fingers: bool = False
    feedback_held: bool = False
    wall_s: float = 0.0
    sim_s: float = 0.0


def _above(T: np.ndarray, dz: float) -> np.ndarray:
    out = T.copy()
    out[2, 3] += dz
    return out


def _pre_grasp(T_world_tcp: np.ndarray, distance: float) -> np.ndarray:
    out = T_world_tcp.copy()
    out[:3, 3] -= distance * T_world_tcp[:3, 2]
    return out


def grasp_lift_hold(
    world: FreeGripperWorld,
    part: PartTruth,
    grasp: TrueGrasp,
    clearance: float,
    force: float | None = None,
    hold_time: float = HOLD_TIME,
    seed: int = 0,
    t_wall: float | None = None,
) -> HoldTrial:
    """Approach ``grasp`` from above with ``clearance`` (m per side), close with ``force`` (N),
    lift ``LIFT_HEIGHT`` straight up and hold ``hold_time`` (s); measure how the part moved.

    ``t_wall``: ``time.perf_counter()`` at the start of the trial (default: now).
    """
    t0 = time.perf_counter() if t_wall is None else t_wall
    sim0 = world.data.time

    def done(failure: Failure, reason: str = "", **kw: float | str | bool) -> HoldTrial:
        return HoldTrial(
            grasp.label,
            seed,
            failure is Failure.NONE,
            failure,
            reason,
            wall_s=time.perf_counter() - t0,
            sim_s=world.data.time - sim0,
            **kw,  # type: ignore[arg-type]
        )

    world.open(min(grasp.width + 2 * clearance, ROBOT.gripper.stroke_m))
    T_pre = _pre_grasp(grasp.T_world_tcp, APPROACH_HEIGHT)
    world.move_tcp_to(_above(T_pre, 0.05), speed=0.5, pos_tol=0.01, rot_tol=0.05)
    world.move_tcp_to(T_pre, speed=0.2)
    approach = world.move_tcp_to(grasp.T_world_tcp, speed=APPROACH_SPEED, pos_tol=0.005)
    if not approach.reached:
        return done(Failure.APPROACH_BLOCKED, approach.reason)
    fb = world.close(force)
    grip = {"grip_width": fb.width, "grip_status": fb.status.value}
    if fb.status is not GripStatus.HELD:
        return done(Failure.NOT_CLOSED, f"{fb.status.value}: {fb.reason}", **grip)
    T_tcp_part0 = invert(world.T_world_tcp()) @ world.T_world_body(part.body)
    world.move_tcp_to(
        _above(world.T_world_tcp_target(), LIFT_HEIGHT), speed=LIFT_SPEED, pos_tol=0.01
    )
    p_tcp_point0 = _point_in_tcp(world, grasp)
    world.step(hold_time)
    T_tcp_part1 = invert(world.T_world_tcp()) @ world.T_world_body(part.body)
    drift = float(np.linalg.norm(T_tcp_part1[:3, 3] - T_tcp_part0[:3, 3]))
    measured = {
        **grip,
        "drift": drift,
        "rotation": rotation_angle(T_tcp_part1[:3, :3], T_tcp_part0[:3, :3]),
        "slip": float(np.linalg.norm(_point_in_tcp(world, grasp) - p_tcp_point0)),
        "in_fingers": world.holds(part),
        "feedback_held": world.feedback().status is GripStatus.HELD,
    }
    if not measured["in_fingers"]:
        return done(Failure.LEFT_FINGERS, "part left the fingers", **measured)
    if drift > MAX_DRIFT:
        return done(Failure.DRIFTED, f"part moved {drift * 1e3:.1f} mm in the fingers", **measured)
    return done(Failure.NONE, "", **measured)


def _point_in_tcp(world: FreeGripperWorld, grasp: TrueGrasp) -> np.ndarray:
    p_world = world.T_world_body(grasp.body) @ np.append(grasp.point_in_part, 1.0)
    return (invert(world.T_world_tcp()) @ p_world)[:3]


def support_trial(variant: str, seed: int) -> HoldTrial:
    """A seeded support trial: a full 6-slot container; the first support, in seeded order,
    beside which the open fingers fit with the widest of ``SUPPORT_CLEARANCES`` (checked on the
    true scene, with ``CHECK_MARGIN``, as a grasp planner would)."""
    t_wall = time.perf_counter()
    world = FreeGripperWorld.build(variant, seed)
    order = make_rng(seed).permutation(len(world.parts))
    for i in order:
        part = world.parts[int(i)]
        grasp = support_grasp(world, part)
        for c in SUPPORT_CLEARANCES:
            width = grasp.width + 2 * (c + CHECK_MARGIN)
            if not world.approach_obstacles(grasp.T_world_tcp, width, APPROACH_HEIGHT):
                return grasp_lift_hold(world, part, grasp, c, seed=seed, t_wall=t_wall)
    reason = "no support with room for the fingers"
    return HoldTrial(
        "top", seed, False, Failure.NO_ROOM, reason, wall_s=time.perf_counter() - t_wall
    )


def pipe_trial(where: str, seed: int) -> HoldTrial:
    """A seeded pipe trial: a pile of ``PIPE_COUNT`` pipes; the highest grasp at ``where`` whose
    open fingers do not touch another pipe or the container."""
    t_wall = time.perf_counter()
    world = FreeGripperWorld.build("pipe", seed, count=PIPE_COUNT)
    for grasp in pipe_grasp_candidates(world, where):
        part = world.part(pipe_of(world, grasp.body).body_name)
        width = grasp.width + 2 * (PIPE_CLEARANCE + CHECK_MARGIN)
        if not world.approach_obstacles(grasp.T_world_tcp, width, APPROACH_HEIGHT):
            return grasp_lift_hold(world, part, grasp, PIPE_CLEARANCE, seed=seed, t_wall=t_wall)
    reason = f"no {where} grasp with room for the fingers"
    return HoldTrial(
        where, seed, False, Failure.NO_ROOM, reason, wall_s=time.perf_counter() - t_wall
    )


def _mm(values: list[float], stat: str) -> float:
    return 1e3 * summary([v for v in values if np.isfinite(v)])[stat]


def _deg(values: list[float], stat: str) -> float:
    return float(np.rad2deg(summary([v for v in values if np.isfinite(v)])[stat]))


def run(n: int | None, seed: int, console: Console) -> SuiteResult:
    """``n`` seeds (default 50), seed … seed + n − 1, per support variant and pipe grasp site."""
    n = n or 50
    trials: dict[str, list[HoldTrial]] = {}
    for label in (*VARIANTS, *(f"pipe_{w}" for w in PIPE_SITES)):
        runs = []
        for k in range(n):
            if label in VARIANTS:
                runs.append(support_trial(label, seed + k))
            else:
                runs.append(pipe_trial(label.removeprefix("pipe_"), seed + k))
        trials[label] = runs
        console.print(f"grasp {label}: held {sum(t.held for t in runs)}/{n}")
    metrics: dict[str, float | int] = {}
    for v in VARIANTS:
        ts = trials[v]
        metrics[f"support_hold_success_{v}"] = sum(t.held for t in ts)
        metrics[f"support_no_room_{v}"] = sum(t.failure is Failure.NO_ROOM for t in ts)
        metrics[f"support_drift_mm_max_{v}"] = _mm([t.drift for t in ts], "max")
        metrics[f"support_rotation_deg_max_{v}"] = _deg([t.rotation for t in ts], "max")
    for w in PIPE_SITES:
        ts = trials[f"pipe_{w}"]
        metrics[f"pipe_hold_rate_{w}"] = sum(t.held for t in ts) / n
        metrics[f"pipe_slip_rate_{w}"] = sum(bool(t.drift >= SLIP_DRIFT) for t in ts) / n
        metrics[f"pipe_no_room_{w}"] = sum(t.failure is Failure.NO_ROOM for t in ts)
        metrics[f"pipe_drift_mm_median_{w}"] = _mm([t.drift for t in ts], "median")
        metrics[f"pipe_drift_mm_p95_{w}"] = _mm([t.drift for t in ts], "p95")
        metrics[f"pipe_rotation_deg_median_{w}"] = _deg([t.rotation for t in ts], "median")
        metrics[f"pipe_slip_mm_median_{w}"] = _mm([t.slip for t in ts], "median")
    closed = [t for ts in trials.values() for t in ts if np.isfinite(t.drift)]
    metrics["feedback_agrees_rate"] = (
        sum(t.feedback_held == t.in_fingers for t in closed) / len(closed)
        if closed
        else float("nan")
    )
    wall = summary([t.wall_s for ts in trials.values() for t in ts])
    metrics["trial_wall_s_median"] = wall["median"]
    metrics["trial_wall_s_max"] = wall["max"]
    details: dict[str, object] = {
        "n_per_case": n,
        "lift_m": LIFT_HEIGHT,
        "hold_s": HOLD_TIME,
        "max_drift_m": MAX_DRIFT,
        "grip_force_n": ROBOT.gripper.max_force_n,
        "pipes_in_pile": PIPE_COUNT,
        "failures": {
            label: [
                {"seed": t.seed, "failure": t.failure.value, "reason": t.reason}
                for t in ts
                if not t.held
            ]
            for label, ts in trials.items()
        },
        "drift_mm": {label: [1e3 * t.drift for t in ts] for label, ts in trials.items()},
        "rotation_deg": {
            label: [float(np.rad2deg(t.rotation)) for t in ts] for label, ts in trials.items()
        },
    }
    return SuiteResult("grasp", n, seed, metrics, details)


__all__ = ["Failure", "HoldTrial", "grasp_lift_hold", "pipe_trial", "run", "support_trial"]
