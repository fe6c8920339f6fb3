"""Runs a mission plan on a robot: each FSM state is carried out by a skill.

A skill is a callable ``skill(robot, task, state) -> StepResult``; ``state`` tells it, e.g., how
many grasps already failed in this task (``state.used("grasp")``: take the next-ranked one). It
drives the robot through
the :class:`~kittingbot.execution.RobotInterface` and charges its own compute time to the robot
clock with :func:`charge_compute` (the robot waits while it thinks).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from kittingbot.core.clock import ComputeClock
from kittingbot.execution.interface import RobotInterface
from kittingbot.mission.fsm import MissionState, Outcome, State, TaskRecord, start, transition
from kittingbot.mission.journal import Journal
from kittingbot.mission.plan import MissionPlan, PickTask

T = TypeVar("T")


@dataclass(frozen=True)
class StepResult:
    """What a skill reports: outcome and, on failure, a reason."""

    outcome: Outcome
    reason: str = ""


Skill = Callable[[RobotInterface, PickTask | None, MissionState], StepResult]


def charge_compute(
    robot: RobotInterface,
    clock: ComputeClock,
    fn: Callable[..., T],
    *args: Any,
    **kwargs: Any,
) -> T:
    """Run ``fn`` and let the robot's clock advance by the compute time it took on ``clock``
    (:func:`~kittingbot.core.clock.cpu_clock`: this process's CPU time)."""
    t0 = clock()
    out = fn(*args, **kwargs)
    robot.wait(clock() - t0)
    return out


@dataclass(frozen=True)
class MissionReport:
    """How a mission ended: final state, per-task records, robot time (s), journal id."""

    state: State
    tasks: tuple[TaskRecord, ...]
    duration_s: float
    mission_id: int
    reason: str

    @property
    def kitted(self) -> int:
        """Parts placed in the kit by the robot."""
        return sum(t.result == "kitted" for t in self.tasks)


def run_mission(
    plan: MissionPlan,
    skills: Mapping[State, Skill],
    robot: RobotInterface,
    journal: Journal | None = None,
    max_steps: int = 1000,
) -> MissionReport:
    """Run ``plan`` until DONE or FAILED (or ``max_steps`` steps, which fails the mission)."""
    missing = [s.value for s in State if s not in skills and s not in (State.DONE, State.FAILED)]
    if missing:
        raise ValueError(f"no skill for state(s): {', '.join(missing)}")
    journal = journal or Journal()
    mission = journal.begin(plan.name)
    t_start = robot.now()
    ms: MissionState = start(plan)
    for _ in range(max_steps):
        if ms.terminal:
            break
        task = plan.tasks[ms.task] if ms.task < len(plan.tasks) else None
        result = skills[ms.state](robot, task, ms)
        nxt = transition(plan, ms, result.outcome, result.reason)
        journal.record(
            mission,
            robot.now(),
            ms.task,
            ms.state.value,
            nxt.state.value,
            result.outcome.value,
            result.reason,
        )
        ms = nxt
    else:
        ms = MissionState(State.FAILED, ms.task, ms.spent, ms.finished, "step limit reached")
    return MissionReport(ms.state, ms.finished, robot.now() - t_start, mission, ms.reason)
