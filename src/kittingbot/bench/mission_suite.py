"""Suite ``mission``: the whole kitting mission of the showcase on the twin, seed after seed.

Each run builds the showcase with a new seed (container placement jitter, part poses, sensor
noise, the skills' rng; the walker and the picker as the scenario has them) and runs the
mission to its end. Judged against the twin's ground truth afterwards: a compartment is right
when it holds exactly the part the plan wants. Metrics: ``mission_done_rate`` (the FSM reached
DONE), ``parts_kitted_rate`` (right compartments over all), ``claims_wrong`` (parts the robot
reported as kitted that are not in their compartment), ``handed_to_worker``, ``retries``
(failed steps that were retried), robot time of the mission (median, p95) and wall time per
mission (a machine shared with other jobs inflates it).
"""

from __future__ import annotations

import time

import numpy as np
from rich.console import Console

from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config import load_scenario
from kittingbot.execution.interface import RobotInterface
from kittingbot.mission.fsm import MissionState, State
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import Skill, StepResult
from kittingbot.twin_mission import MissionOutcome, TwinMission, Wrapper

DEFAULT_N = 3


def _recording(failures: list[str]) -> Wrapper:
    """A skill wrapper that appends every failed step ("<robot time> s <state>: <reason>")."""

    def wrap(state: State, skill: Skill) -> Skill:
        def run_skill(robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
            res = skill(robot, task, ms)
            if res.outcome.value != "ok":
                failures.append(f"{robot.now():.0f} s {state.value}: {res.reason}")
            return res

        return run_skill

    return wrap


def run(n: int | None, seed: int, console: Console) -> SuiteResult:
    """``n`` missions (default :data:`DEFAULT_N`, 3–6 min each) with seeds ``seed``, ``seed+1``…"""
    n = n or DEFAULT_N
    sc = load_scenario("showcase")
    outs: list[MissionOutcome] = []
    walls: list[float] = []
    retries: list[int] = []
    details = []
    for k in range(n):
        w0 = time.perf_counter()
        tm = TwinMission(sc, seed + k)
        failures: list[str] = []
        try:
            out = tm.run(_recording(failures))
        finally:
            tm.close()
        outs.append(out)
        walls.append(time.perf_counter() - w0)
        failed = len(failures)
        retries.append(failed)
        claims_ok = out.claims_confirmed
        details.append(
            {
                "seed": seed + k,
                "state": out.report.state.value,
                "tasks": [t.result for t in out.report.tasks],
                "reasons": [t.reason for t in out.report.tasks],
                "contents": {str(s): list(v) for s, v in out.contents.items()},
                "robot_s": out.report.duration_s,
                "wall_s": walls[-1],
                "failed_steps": failures,
            }
        )
        console.print(
            f"[{k + 1}/{n}] seed {seed + k}: {out.report.state.value}, "
            f"{out.correct_compartments}/{len(out.plan.tasks)} right, claims "
            f"{'confirmed' if claims_ok else 'WRONG'}, {failed} failed steps, "
            f"{out.report.duration_s:.0f} s robot, {walls[-1]:.0f} s wall; kit "
            f"{details[-1]['contents']}"
        )
        for line in failures:
            console.print(f"    {line}")
    total = sum(len(o.plan.tasks) for o in outs)
    robot_s = summary([o.report.duration_s for o in outs])
    metrics: dict[str, float | int] = {
        "missions": len(outs),
        "mission_done_rate": sum(o.report.state is State.DONE for o in outs) / max(len(outs), 1),
        "parts_kitted_rate": sum(o.correct_compartments for o in outs) / max(total, 1),
        "claims_wrong": sum(not o.claims_confirmed for o in outs),
        "handed_to_worker": sum(
            t.result == "handed_to_worker" for o in outs for t in o.report.tasks
        ),
        "retries": int(np.sum(retries)),
        "mission_robot_s_median": robot_s["median"],
        "mission_robot_s_p95": robot_s["p95"],
        "mission_wall_s_median": summary(walls)["median"],
    }
    return SuiteResult("mission", n, seed, metrics, details={"missions": details})
