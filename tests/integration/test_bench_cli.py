"""``kittingbot bench`` options that load the suites (which load the twin)."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.integration


def test_jobs_are_refused_for_a_suite_that_runs_in_one_process(capsys) -> None:
    from kittingbot.cli import main

    assert main(["bench", "containers", "--n", "1", "--jobs", "2"]) != 0
    err = capsys.readouterr()
    assert "suite 'containers' runs in one process only" in err.out + err.err


def test_the_replanning_and_mission_suites_take_jobs() -> None:
    from kittingbot.bench.runner import takes_jobs

    assert takes_jobs("replanning") and takes_jobs("mission") and not takes_jobs("navigation")


def test_the_mission_suite_records_the_twins_compartment_after_each_place_taken_for_done(
    monkeypatch,
) -> None:
    from types import SimpleNamespace

    import kittingbot.bench.mission_suite as suite
    from kittingbot.mission.fsm import MissionState, Outcome, State
    from kittingbot.mission.plan import PickTask
    from kittingbot.mission.runner import StepResult

    kit: dict[int, tuple[str, ...]] = {}
    monkeypatch.setattr(suite, "kit_contents", lambda sim, world: kit)
    failures: list[str] = []
    placed: list[str] = []
    wrap = suite._recording(failures, placed, SimpleNamespace(sim=None, world=None))
    robot = SimpleNamespace(now=lambda: 12.0)
    task = PickTask("es1", "es1_box", 1)
    ok = wrap(State.PLACE, lambda r, t, m: StepResult(Outcome.OK))
    ok(robot, task, MissionState(State.PLACE))  # the check was fooled: nothing there
    kit[1] = ("es1",)
    ok(robot, task, MissionState(State.PLACE))
    wrap(State.PLACE, lambda r, t, m: StepResult(Outcome.FAILED, "lowering: no IK"))(
        robot, task, MissionState(State.PLACE)
    )
    wrap(State.PICK, lambda r, t, m: StepResult(Outcome.OK))(robot, task, MissionState(State.PICK))
    assert placed == ["12 s compartment 1: empty", "12 s compartment 1: es1"]
    assert failures == ["12 s place: lowering: no IK"]
