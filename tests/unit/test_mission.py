"""The mission FSM, plan and runner against hand-worked sequences (no simulator)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from kittingbot.config import load_scenario
from kittingbot.execution.fake_robot import FakeRobot
from kittingbot.mission import (
    Journal,
    MissionPlan,
    Outcome,
    PickTask,
    RetryPolicy,
    State,
    StepResult,
    plan_from_scenario,
    run_mission,
    transition,
)
from kittingbot.mission.fsm import TERMINAL, MissionState, TaskRecord, start

HAPPY = [
    State.NAVIGATE,
    State.LOCATE_CONTAINER,
    State.OBSERVE_CONTENT,
    State.PICK,
    State.VERIFY_GRASP,
    State.RECOGNIZE,
    State.PLACE,
]


def two_tasks(handoff: bool = True) -> MissionPlan:
    return MissionPlan(
        "t",
        (PickTask("es1", "a", 1), PickTask("pipe", "b", 3)),
        RetryPolicy(grasp_attempts=2, handoff_to_worker=handoff),
    )


def test_plan_from_the_showcase_follows_the_kit() -> None:
    plan = plan_from_scenario(load_scenario("showcase"))
    assert [(t.part_kind, t.container, t.kit_slot) for t in plan.tasks] == [
        ("es1", "es1_box", 1),
        ("es2", "es2_box", 2),
        ("pipe", "pipe_box", 3),
    ]


def test_happy_path_visits_every_step_of_every_task() -> None:
    plan = two_tasks()
    ms = start(plan)
    seen = []
    while not ms.terminal:
        seen.append(ms.state)
        ms = transition(plan, ms, Outcome.OK)
    assert seen == HAPPY + HAPPY + [State.DELIVER]
    assert ms.state is State.DONE and [t.result for t in ms.finished] == ["kitted", "kitted"]


def test_lost_grasp_reobserves_then_hands_over_when_the_budget_is_spent() -> None:
    plan = two_tasks()
    ms = MissionState(State.VERIFY_GRASP)
    ms = transition(plan, ms, Outcome.FAILED, "slipped")
    assert ms.state is State.OBSERVE_CONTENT and ms.used("grasp") == 1
    ms = transition(plan, MissionState(State.PICK, 0, ms.spent), Outcome.FAILED, "no plan")
    assert ms.state is State.NAVIGATE and ms.task == 1  # second failure: next task
    assert ms.finished[0].result == "handed_to_worker" and "no plan" in ms.finished[0].reason
    assert ms.used("grasp") == 0  # budgets are per task


def test_without_handoff_a_spent_budget_fails_the_mission() -> None:
    plan = two_tasks(handoff=False)
    ms = MissionState(State.PICK, 0, (("grasp", 1),))
    ms = transition(plan, ms, Outcome.FAILED, "collision predicted")
    assert ms.state is State.FAILED and "collision predicted" in ms.reason


def test_wrong_variant_is_returned_and_the_container_reobserved() -> None:
    plan = two_tasks()
    ms = transition(plan, MissionState(State.RECOGNIZE), Outcome.WRONG_VARIANT, "es2 in es1 box")
    assert ms.state is State.RETURN_PART
    assert transition(plan, ms, Outcome.OK).state is State.OBSERVE_CONTENT


def test_a_part_lost_on_the_way_to_the_kit_is_picked_again() -> None:
    """Regression: a part dropped while carried was released over the kit and reported kitted;
    placing now reports it lost and the task picks again from the container."""
    plan = two_tasks()
    ms = transition(plan, MissionState(State.PLACE), Outcome.PART_LOST, "closed on nothing")
    assert ms.state is State.OBSERVE_CONTENT and ms.used("grasp") == 1
    assert transition(plan, MissionState(State.PLACE), Outcome.FAILED).state is State.PLACE


def test_a_failed_delivery_is_retried_within_the_navigation_budget() -> None:
    """Regression (mission seed 7): all three parts kitted, then the tuck before the drive home
    waited out people for the 60 s motion limit, and the whole mission failed at once."""
    plan = two_tasks()
    done = (TaskRecord(0, "kitted", ""), TaskRecord(1, "kitted", ""))
    ms = MissionState(State.DELIVER, 2, (), done)
    ms = transition(plan, ms, Outcome.FAILED, "tucking the arm: did not finish within 60 s")
    assert ms.state is State.DELIVER and ms.used("navigation") == 1
    assert transition(plan, ms, Outcome.OK).state is State.DONE
    for _ in range(plan.retries.navigation_attempts - 1):
        ms = transition(plan, ms, Outcome.FAILED, "blocked")
    assert ms.state is State.FAILED and "deliver: blocked (3 attempts)" in ms.reason
    assert ms.finished == done  # the parts stay kitted


def test_terminal_states_are_never_left() -> None:
    plan = two_tasks()
    for state, outcome in itertools.product(TERMINAL, Outcome):
        assert transition(plan, MissionState(state), outcome).state is state


def test_runner_on_a_fake_robot_journals_every_transition() -> None:
    plan = two_tasks()
    failures = {State.VERIFY_GRASP: 1}  # the first grasp slips once

    def skill_for(state: State):
        def skill(robot, task, ms):
            robot.wait(1.0)
            if failures.get(state, 0) > 0:
                failures[state] -= 1
                return StepResult(Outcome.FAILED, "slipped")
            return StepResult(Outcome.OK)

        return skill

    skills = {s: skill_for(s) for s in State if s not in TERMINAL}
    robot = FakeRobot()
    journal = Journal()
    report = run_mission(plan, skills, robot, journal)
    assert report.state is State.DONE and report.kitted == 2
    entries = journal.entries(report.mission_id)
    assert len(entries) == 7 + 3 + 7 + 1  # task 1 re-observes after the slip
    assert np.allclose([e.sim_time for e in entries], np.arange(1, len(entries) + 1))
    assert report.duration_s == pytest.approx(len(entries))


def test_runner_refuses_a_missing_skill() -> None:
    with pytest.raises(ValueError, match="no skill"):
        run_mission(two_tasks(), {}, FakeRobot())


def test_compute_is_charged_to_the_robot_clock_on_the_clock_given() -> None:
    """The measured CPU time of a busy loop advances the robot's clock; the frozen clock of a
    replayable run charges nothing."""
    from kittingbot.core.clock import cpu_clock, frozen_clock
    from kittingbot.mission import charge_compute
    from kittingbot.mission.skills import SkillParams

    def busy(n: int) -> int:
        return sum(i * i for i in range(n))

    robot = FakeRobot(dt=1e-4)
    assert charge_compute(robot, cpu_clock, busy, 300_000) == busy(300_000)
    assert robot.now() > 5e-3  # tens of ms of CPU
    t = robot.now()
    charge_compute(robot, frozen_clock, busy, 300_000)
    assert robot.now() == t
    p = SkillParams().replayable().motion
    assert p.monitor.clock is frozen_clock
    assert p.planner.time_budget_s == p.monitor.replan.time_budget_s == float("inf")
    assert 0 < p.monitor.replan.max_iters_phase1 < p.planner.max_iters_phase1
