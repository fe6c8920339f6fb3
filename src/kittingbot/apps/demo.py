"""The main job (``make demo``): the kitting mission of a scenario (the showcase by default) on
the twin.

The robot starts where the scenario puts it, knowing the layout (map, nominal container places,
the kit to collect) and its own description; it senses everything else. Every FSM transition
goes to the journal (``journal.sqlite``) with a picture of the scene (``steps/``); at the end
the twin checks the kit against its ground truth (the verdict only, never the robot's
decisions).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import cv2
from rich.console import Console
from rich.table import Table

from kittingbot.apps.twin_mission import MissionOutcome, TwinMission, Wrapper
from kittingbot.config import Scenario
from kittingbot.execution.interface import RobotInterface
from kittingbot.mission import PickTask
from kittingbot.mission.fsm import MissionState, State
from kittingbot.mission.runner import Skill, StepResult
from kittingbot.mission.skills import SkillParams
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.snapshot import hero_image


def _save(sim: Simulation, path: Path) -> None:
    cv2.imwrite(str(path), cv2.cvtColor(hero_image(sim), cv2.COLOR_RGB2BGR))


def _recorder(sim: Simulation, steps: Path, console: Console) -> Wrapper:
    """A skill wrapper that prints each step's outcome and saves a picture after it."""

    def wrap(state: State, skill: Skill) -> Skill:
        def run(robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
            t0, w0 = robot.now(), time.perf_counter()
            res = skill(robot, task, ms)
            _save(sim, steps / f"{len(list(steps.glob('*.png'))):03d}_{state.value}.png")
            what = f"task {ms.task + 1} ({task.part_kind})" if task is not None else "kit"
            colour = "green" if res.outcome.value == "ok" else "yellow"
            console.print(
                f"  {robot.now():7.1f} s  {state.value:17s} {what:14s} "
                f"[{colour}]{res.outcome.value}[/{colour}]  ({robot.now() - t0:5.1f} s robot, "
                f"{time.perf_counter() - w0:5.1f} s wall)  {res.reason}"
            )
            return res

        return run

    return wrap


def _table(out: MissionOutcome) -> Table:
    table = Table(title="the kit")
    for col in ("compartment", "wanted", "the robot says", "the twin's ground truth"):
        table.add_column(col)
    said = {r.index: r.result for r in out.report.tasks}
    for i, t in enumerate(out.plan.tasks):
        truth = ", ".join(out.contents.get(t.kit_slot, ())) or "empty"
        table.add_row(str(t.kit_slot), t.part_kind, said.get(i, "not reached"), truth)
    return table


BAG_DIR = "mission_bag"
"""Folder (in the output folder) of a recorded mission's ROS 2 bag."""


def run_demo(
    sc: Scenario,
    seed: int | None,
    out_dir: Path,
    console: Console,
    replayable: bool = False,
    record: bool = False,
) -> int:
    """Run the kitting mission of ``sc`` and write its files to ``out_dir`` (``replayable``: see
    :meth:`~kittingbot.mission.skills.SkillParams.replayable`; ``record``: the mission as a ROS 2
    bag in ``out_dir/mission_bag/``); exit code 0 when the mission is done and every part the
    robot reports as kitted is in its compartment."""
    console.print(
        f"[bold]kittingbot[/bold] demo — scenario [bold]{sc.name}[/bold]: {sc.description}"
    )
    steps = out_dir / "steps"
    steps.mkdir(parents=True, exist_ok=True)
    for old in steps.glob("*.png"):
        old.unlink()
    bag = out_dir / BAG_DIR if record else None
    if bag is not None and bag.exists():
        shutil.rmtree(bag)
    tm = TwinMission(sc, seed, SkillParams().replayable() if replayable else None, bag)
    console.print(f"world built and planners warmed up in {tm.setup_wall_s:.1f} s")
    console.print(
        "kit: " + ", ".join(f"{t.part_kind} from {t.container} → compartment {t.kit_slot}"
                            for t in tm.plan.tasks)
    )  # fmt: skip
    journal = out_dir / "journal.sqlite"
    journal.unlink(missing_ok=True)
    out = tm.run(_recorder(tm.sim, steps, console), journal)
    _save(tm.sim, out_dir / "overview.png")
    tm.close()
    console.print(_table(out))
    if tm.recorder is not None:
        f = tm.recorder.close()
        n = sum(tm.recorder.counts.values())
        console.print(
            f"recorded {n} messages on {len(tm.recorder.counts)} topics: {f} "
            f"({f.stat().st_size / 1e6:.0f} MB; open it in Foxglove with docs/foxglove_layout.json)"
        )
    rep = out.report
    handed = sum(t.result == "handed_to_worker" for t in rep.tasks)
    console.print(
        f"mission {rep.state.value}: {rep.kitted} of {len(out.plan.tasks)} parts kitted by the "
        f"robot, {handed} left to a worker; {rep.duration_s:.0f} s robot time in "
        f"{out.mission_wall_s:.0f} s wall. Files: {journal}, {steps}/, {out_dir}/overview.png"
    )
    return 0 if rep.state is State.DONE and out.claims_confirmed else 1
