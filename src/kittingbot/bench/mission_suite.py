"""Suite ``mission``: the whole kitting mission of the showcase on the twin, seed after seed.

Each run builds the showcase with a new seed (container placement jitter, part poses, sensor
noise, the skills' rng; the walker and the picker as the scenario has them) and runs the
mission to its end. Judged against the twin's ground truth afterwards: a compartment is right
when it holds exactly the part the plan wants. Metrics: ``mission_done_rate`` (the FSM reached
DONE), ``parts_kitted_rate`` (right compartments over all), ``claims_wrong`` (parts the robot
reported as kitted that are not in their compartment), ``handed_to_worker``, ``retries``
(failed steps that were retried), robot time of the mission (median, p95) and wall time per
mission (a machine shared with other jobs inflates it). ``--jobs J`` runs J missions at once in
separate processes. ``--replayable``: missions their seed alone decides, to replay a failure
(no compute charged to the robot's clock, so robot times are shorter than a real computer's;
the arm planners stop on iteration budgets).
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from rich.console import Console

from kittingbot.apps.twin_mission import MissionOutcome, TwinMission, Wrapper
from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config import load_scenario
from kittingbot.core.parallel import map_in_processes
from kittingbot.execution.interface import RobotInterface
from kittingbot.mission.fsm import MissionState, State
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import Skill, StepResult
from kittingbot.mission.skills import SkillParams
from kittingbot.sim.kit_check import kit_contents

DEFAULT_N = 3


def _recording(failures: list[str], placed: list[str], tm: TwinMission) -> Wrapper:
    """A skill wrapper that appends every failed step ("<robot time> s <state>: <reason>") to
    ``failures`` and, after each place the robot takes for done, what the twin has in that
    compartment then ("<robot time> s compartment <k>: <kinds>") to ``placed`` (a wrong claim
    is then either a check fooled at the release or a part lost afterwards)."""

    def wrap(state: State, skill: Skill) -> Skill:
        def run_skill(robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
            res = skill(robot, task, ms)
            if res.outcome.value != "ok":
                failures.append(f"{robot.now():.0f} s {state.value}: {res.reason}")
            elif state is State.PLACE and task is not None:
                kinds = ", ".join(kit_contents(tm.sim, tm.world).get(task.kit_slot, ()))
                at = f"{robot.now():.0f} s compartment {task.kit_slot}"
                placed.append(f"{at}: {kinds or 'empty'}")
            return res

        return run_skill

    return wrap


@dataclass(frozen=True)
class MissionRun:
    """One benchmarked mission: its outcome judged against the twin, the failed steps, the twin's
    compartment after each place taken for done and the wall time (s) of set-up and mission."""

    seed: int
    outcome: MissionOutcome
    failures: tuple[str, ...]
    placed: tuple[str, ...]
    wall_s: float

    def detail(self) -> dict[str, object]:
        """The run as JSON-ready details."""
        out = self.outcome
        return {
            "seed": self.seed,
            "state": out.report.state.value,
            "tasks": [t.result for t in out.report.tasks],
            "reasons": [t.reason for t in out.report.tasks],
            "contents": {str(s): list(v) for s, v in out.contents.items()},
            "robot_s": out.report.duration_s,
            "wall_s": self.wall_s,
            "failed_steps": list(self.failures),
            "placed": list(self.placed),
        }


def run_one(seed: int, replayable: bool = False) -> MissionRun:
    """The showcase mission with ``seed`` on a fresh twin, every failed step recorded
    (``replayable``: see :meth:`~kittingbot.mission.skills.SkillParams.replayable`)."""
    w0 = time.perf_counter()
    params = SkillParams().replayable() if replayable else None
    tm = TwinMission(load_scenario("showcase"), seed, params)
    failures: list[str] = []
    placed: list[str] = []
    try:
        out = tm.run(_recording(failures, placed, tm))
    finally:
        tm.close()
    return MissionRun(seed, out, tuple(failures), tuple(placed), time.perf_counter() - w0)


def run_many(seeds: Sequence[int], jobs: int = 1, replayable: bool = False) -> Iterator[MissionRun]:
    """Missions of ``seeds`` in order, over ``jobs`` processes; each mission depends on its seed
    only, up to the compute time charged to the robot clock (none if ``replayable``)."""
    return map_in_processes(partial(run_one, replayable=replayable), seeds, jobs)


def run(
    n: int | None,
    seed: int,
    console: Console,
    jobs: int = 1,
    partial_json: Path | None = None,
    replayable: bool = False,
) -> SuiteResult:
    """``n`` missions (default :data:`DEFAULT_N`, 3–10 min each) with seeds ``seed``,
    ``seed+1``… over ``jobs`` processes; after each mission the result so far is written to
    ``partial_json`` if given. ``replayable``: missions their seed alone decides (no compute
    charged to the robot; its robot times are then shorter than a real computer's)."""
    n = n or DEFAULT_N
    runs: list[MissionRun] = []
    for r in run_many(range(seed, seed + n), jobs, replayable):
        runs.append(r)
        out = r.outcome
        console.print(
            f"[{len(runs)}/{n}] seed {r.seed}: {out.report.state.value}, "
            f"{out.correct_compartments}/{len(out.plan.tasks)} right, claims "
            f"{'confirmed' if out.claims_confirmed else 'WRONG'}, {len(r.failures)} failed "
            f"steps, {out.report.duration_s:.0f} s robot, {r.wall_s:.0f} s wall; kit "
            f"{r.detail()['contents']}"
        )
        for line in r.failures:
            console.print(f"    {line}")
        if not out.claims_confirmed:
            console.print(f"    placed: {'; '.join(r.placed)}")
        if partial_json is not None and len(runs) < n:
            _result(runs, seed, jobs, replayable).write(partial_json)
    return _result(runs, seed, jobs, replayable)


def _result(runs: list[MissionRun], seed: int, jobs: int, replayable: bool) -> SuiteResult:
    outs = [r.outcome for r in runs]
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
        "retries": sum(len(r.failures) for r in runs),
        "mission_robot_s_median": robot_s["median"],
        "mission_robot_s_p95": robot_s["p95"],
        "mission_wall_s_median": summary([r.wall_s for r in runs])["median"],
    }
    details: dict[str, object] = {
        "missions": [r.detail() for r in runs],
        "jobs": jobs,
        "replayable": replayable,
    }
    return SuiteResult("mission", len(runs), seed, metrics, details=details)
