"""The mission's finite state machine: an enum of states and a pure transition function.

Per task the robot goes NAVIGATE → LOCATE_CONTAINER → OBSERVE_CONTENT → PICK → VERIFY_GRASP →
RECOGNIZE → PLACE; after the last task DELIVER → DONE. A failed step is retried within its
budget (re-observe after a lost grasp, a part lost on the way or a wrong variant, replan after a
blocked path); when the budget is spent the task is handed to a worker (collaborative kitting)
or the mission fails. A failed delivery is retried within the navigation budget, then fails
the mission (the kit stays with the robot).
DONE and FAILED are terminal: no event leaves them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum

from kittingbot.mission.plan import MissionPlan


class State(Enum):
    """Where the mission is."""

    NAVIGATE = "navigate"
    LOCATE_CONTAINER = "locate_container"
    OBSERVE_CONTENT = "observe_content"
    PICK = "pick"
    VERIFY_GRASP = "verify_grasp"
    RECOGNIZE = "recognize"
    PLACE = "place"
    RETURN_PART = "return_part"
    DELIVER = "deliver"
    DONE = "done"
    FAILED = "failed"


TERMINAL = frozenset({State.DONE, State.FAILED})


class Outcome(Enum):
    """What a step reported."""

    OK = "ok"
    FAILED = "failed"
    WRONG_VARIANT = "wrong_variant"
    NOTHING_LEFT = "nothing_left"
    PART_LOST = "part_lost"


# The step that follows a successful one.
_NEXT = {
    State.NAVIGATE: State.LOCATE_CONTAINER,
    State.LOCATE_CONTAINER: State.OBSERVE_CONTENT,
    State.OBSERVE_CONTENT: State.PICK,
    State.PICK: State.VERIFY_GRASP,
    State.VERIFY_GRASP: State.RECOGNIZE,
    State.RECOGNIZE: State.PLACE,
    State.RETURN_PART: State.OBSERVE_CONTENT,
}
# Where a failed step goes to try again, and which budget it spends.
_RETRY = {
    State.NAVIGATE: (State.NAVIGATE, "navigation"),
    State.LOCATE_CONTAINER: (State.LOCATE_CONTAINER, "perception"),
    State.OBSERVE_CONTENT: (State.OBSERVE_CONTENT, "perception"),
    State.PICK: (State.OBSERVE_CONTENT, "grasp"),
    State.VERIFY_GRASP: (State.OBSERVE_CONTENT, "grasp"),
    State.RECOGNIZE: (State.RECOGNIZE, "perception"),
    State.PLACE: (State.PLACE, "grasp"),
    State.RETURN_PART: (State.RETURN_PART, "grasp"),
}


@dataclass(frozen=True)
class TaskRecord:
    """How a task ended: ``"kitted"``, ``"handed_to_worker"`` or ``"failed"``, and why."""

    index: int
    result: str
    reason: str = ""


@dataclass(frozen=True)
class MissionState:
    """The FSM's whole state: current step, task index, spent budgets, finished tasks."""

    state: State
    task: int = 0
    spent: tuple[tuple[str, int], ...] = ()
    finished: tuple[TaskRecord, ...] = ()
    reason: str = ""

    def used(self, budget: str) -> int:
        """Failures charged to ``budget`` in the current task."""
        return dict(self.spent).get(budget, 0)

    @property
    def terminal(self) -> bool:
        """True in DONE or FAILED."""
        return self.state in TERMINAL


def start(plan: MissionPlan) -> MissionState:
    """Initial state: navigate to the first task's container (DELIVER if there is none)."""
    return MissionState(State.NAVIGATE if plan.tasks else State.DELIVER)


def _budget(plan: MissionPlan, name: str) -> int:
    r = plan.retries
    return {
        "navigation": r.navigation_attempts,
        "perception": r.perception_attempts,
        "grasp": r.grasp_attempts,
    }[name]


def _end_task(plan: MissionPlan, ms: MissionState, result: str, reason: str) -> MissionState:
    finished = (*ms.finished, TaskRecord(ms.task, result, reason))
    nxt = ms.task + 1
    if result == "failed":
        return replace(ms, state=State.FAILED, finished=finished, reason=reason)
    if nxt >= len(plan.tasks):
        return MissionState(State.DELIVER, nxt, (), finished)
    return MissionState(State.NAVIGATE, nxt, (), finished)


def transition(
    plan: MissionPlan, ms: MissionState, outcome: Outcome, reason: str = ""
) -> MissionState:
    """The state after the current step reported ``outcome`` (``reason`` says why it failed)."""
    if ms.terminal:
        return ms
    s = ms.state
    if s is State.DELIVER and outcome is not Outcome.OK:  # retried like a drive, no hand-over
        used = ms.used("navigation") + 1
        if used >= _budget(plan, "navigation"):
            why = f"deliver: {reason or 'failed'} ({used} attempts)"
            return replace(ms, state=State.FAILED, reason=why)
        spent = tuple(sorted({**dict(ms.spent), "navigation": used}.items()))
        return replace(ms, spent=spent, reason=reason)
    if s is State.DELIVER:
        return replace(ms, state=State.DONE)
    if outcome is Outcome.OK:
        if s is State.PLACE:
            return _end_task(plan, ms, "kitted", "")
        return replace(ms, state=_NEXT[s], reason="")
    if outcome is Outcome.NOTHING_LEFT:
        return _give_up(plan, ms, reason or "nothing left to pick")
    if outcome is Outcome.WRONG_VARIANT and s is State.RECOGNIZE:
        return replace(ms, state=State.RETURN_PART, reason=reason or "wrong variant in the gripper")
    # a part lost on the way (gripper closed on nothing): pick again from the container
    retry_state, budget = (
        (State.OBSERVE_CONTENT, "grasp") if outcome is Outcome.PART_LOST else _RETRY[s]
    )
    used = ms.used(budget) + 1
    if used >= _budget(plan, budget):
        return _give_up(plan, ms, f"{s.value}: {reason or 'failed'} ({used} attempts)")
    spent = tuple(sorted({**dict(ms.spent), budget: used}.items()))
    return replace(ms, state=retry_state, spent=spent, reason=reason)


def _give_up(plan: MissionPlan, ms: MissionState, reason: str) -> MissionState:
    if plan.retries.handoff_to_worker:
        return _end_task(plan, ms, "handed_to_worker", reason)
    return _end_task(plan, ms, "failed", reason)
