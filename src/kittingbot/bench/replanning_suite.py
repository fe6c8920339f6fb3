"""Suite ``replanning``: the replanning experiment (:mod:`kittingbot.apps.replan_experiment`:
execution monitoring, replanning and speed & separation monitoring on the twin with unforeseen
obstacles) over seeded episodes.

Metrics (ground truth from the twin, checked every control period): ``success_rate`` (goal
reached, no contact), ``replan_ms_median``/``p95`` (detection to a valid, checked switch, CPU
time of the process that runs the episode (``time.process_time``: unaffected by other processes
on the machine, the same with ``--jobs``), which the robot clock is charged; plans switched to
while moving and after a stop alike), ``detection_latency_ms_median`` (obstacle appears → first
predicted collision, sim time; boxes and arms on the path), ``collisions`` (episodes with any
contact of the robot with an obstacle or person), ``separation_violations`` (control periods in
which a person — the walker, the worker's arm or one of the twin's own workers — was closer to
the arm than the protective distance S while the arm moved faster than ``MOVING_RAD_S``, more
than the stopping time T after that person came within S: the system failed to stop in time;
``separation_violations_obstacles`` those of the inserted walker and worker, the rest are the
twin's own workers'; ``separation_breaches`` counts them without the T of grace — a hand that
appears inside S cannot be stopped for at once), ``stops``, ``min_clearance_m_median`` (smallest
true distance from the arm's collision spheres to the obstacle, per episode), and
``stopping_time_s`` measured once: a full-speed brake of the arm to rest, plus the person
classification latency (``SSMParams.min_track_frames`` monitor periods); episodes not run:
``no_initial_plan``, ``no_fair_placement`` (no place for the box that a monitoring camera
sees when it appears).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from rich.console import Console

from kittingbot.apps.replan_experiment import (
    DEFAULT_N,
    KINDS,
    NO_FAIR_PLACE,
    NO_PLAN,
    PARTIAL_EVERY,
    STOP_STREAM,
    Episode,
    episode_rng,
    make_context,
    measure_stopping_time,
    run_episodes,
)
from kittingbot.bench.results import SuiteResult, summary
from kittingbot.planning.safety import SSMParams, protective_distance


def run(
    n: int | None,
    seed: int,
    console: Console,
    jobs: int = 1,
    partial_json: Path | None = None,
) -> SuiteResult:
    """``n`` seeded episodes (default ``DEFAULT_N``), obstacle kinds in turn, over ``jobs``
    processes; every ``PARTIAL_EVERY`` episodes the result of those done so far (episodes
    0 … k) is written to ``partial_json`` if given."""
    n = n or DEFAULT_N
    w0 = time.perf_counter()
    ctx = make_context(seed)
    stop_t = measure_stopping_time(ctx, episode_rng(seed, STOP_STREAM))
    episodes: list[tuple[int, Episode]] = []
    skipped: dict[str, int] = {NO_PLAN: 0, NO_FAIR_PLACE: 0}
    for k, ep in run_episodes(ctx, seed, range(n), jobs):
        kind = KINDS[k % len(KINDS)]
        if partial_json is not None and k > 0 and k % PARTIAL_EVERY == 0:
            wall = time.perf_counter() - w0
            _result(k, seed, ctx.ssm, episodes, skipped, stop_t, wall, jobs).write(partial_json)
        if isinstance(ep, str):
            skipped[ep] += 1
            console.print(f"episode {k} {kind}: not run ({ep})")
            continue
        episodes.append((k, ep))
        r = ep.result
        if not (r.success and not ep.collided):
            for ev in r.events:
                console.print(f"    t = {ev.t:.2f} s {ev.action} {ev.reason[:100]}")
        console.print(
            f"episode {k} {kind}: {'ok' if r.success and not ep.collided else 'FAIL'} "
            f"({r.reason[:60]}) replans {len(r.replan_s)} stops {r.stops} "
            f"clearance {ep.min_clearance_m:.3f} m viol {ep.violations} "
            f"{r.duration_s:.1f} s sim"
        )
    wall = time.perf_counter() - w0
    return _result(n, seed, ctx.ssm, episodes, skipped, stop_t, wall, jobs)


def _result(
    n: int,
    seed: int,
    ssm: SSMParams,
    indexed: list[tuple[int, Episode]],
    skipped: dict[str, int],
    stop_t: float,
    wall: float,
    jobs: int,
) -> SuiteResult:
    """The suite's result over the first ``n`` episodes (``indexed``: (index, episode) of
    the episodes that ran; ``skipped`` counts those that did not, by reason)."""
    episodes = [e for _, e in indexed]
    ok = [e.result.success and not e.collided for e in episodes]
    replan_ms = [1e3 * s for e in episodes for s in e.result.replan_s]
    det = [1e3 * e.detection_latency_s for e in episodes if np.isfinite(e.detection_latency_s)]
    rep_sum, det_sum = summary(replan_ms), summary(det)
    clear = summary([e.min_clearance_m for e in episodes])
    metrics: dict[str, float | int] = {
        "episodes": len(episodes),
        "success_rate": float(np.mean(ok)) if ok else float("nan"),
        "replans": len(replan_ms),
        "replans_while_moving": int(sum(e.result.switches_moving for e in episodes)),
        "replan_ms_median": rep_sum["median"],
        "replan_ms_p95": rep_sum["p95"],
        "replan_ms_max": rep_sum["max"],
        "detection_latency_ms_median": det_sum["median"],
        "collisions": int(sum(e.collided for e in episodes)),
        "separation_violations": int(sum(e.violations for e in episodes)),
        "separation_violations_obstacles": int(
            sum(v for e in episodes for k, v in e.violations_by.items() if k in KINDS)
        ),
        "separation_violation_episodes": int(sum(e.violations > 0 for e in episodes)),
        "separation_breaches": int(sum(e.breaches for e in episodes)),
        "stops": int(sum(e.result.stops for e in episodes)),
        "min_clearance_m_median": clear["median"],
        "stopping_time_s": stop_t,
        "protective_distance_m": protective_distance(ssm),
        "no_initial_plan": skipped[NO_PLAN],
        "no_fair_placement": skipped[NO_FAIR_PLACE],
        "wall_s": wall,
    }
    details: dict[str, object] = {
        "episodes": [
            {
                "index": k,
                "kind": e.kind,
                "success": e.result.success,
                "reason": e.result.reason,
                "collided": e.collided,
                "replan_ms": [1e3 * s for s in e.result.replan_s],
                "stops": e.result.stops,
                "violations": e.violations,
                "violations_by": e.violations_by,
                "min_clearance_m": e.min_clearance_m,
                "detection_latency_ms": 1e3 * e.detection_latency_s,
                "duration_s": e.result.duration_s,
                "events": [(ev.t, ev.action, ev.reason) for ev in e.result.events],
            }
            for k, e in indexed
        ],
        "ssm": dict(ssm.__dict__),
        "jobs": jobs,
        "projected_wall_s_for_200": wall / max(n, 1) * 200,
    }
    return SuiteResult("replanning", n, seed, metrics, details)
