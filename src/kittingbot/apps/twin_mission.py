"""The kitting mission on the twin: world, simulated robot, skills and runner wired together
(the demo and the ``mission`` benchmark run it). The skills see sensor data only; the kit is
checked against the twin's ground truth afterwards."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from kittingbot.config import Scenario
from kittingbot.core.rng import make_rng
from kittingbot.execution.interface import RobotInterface
from kittingbot.execution.sim_robot import SimRobot
from kittingbot.io.mission_recorder import MissionRecorder, open_recording, report_steps
from kittingbot.io.recording_robot import RecordingRobot
from kittingbot.mission import Journal, MissionPlan, MissionReport, plan_from_scenario, run_mission
from kittingbot.mission.fsm import State
from kittingbot.mission.runner import Skill
from kittingbot.mission.skills import KittingSkills, SkillParams
from kittingbot.sim.kit_check import kit_contents
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.world import World, build_world

Wrapper = Callable[[State, Skill], Skill]
"""Wraps a skill (e.g. to print or picture each step)."""


@dataclass(frozen=True)
class MissionOutcome:
    """A finished mission: the robot's ``report``, the kit as the twin sees it (part kinds per
    compartment), set-up and mission wall times (s)."""

    plan: MissionPlan
    report: MissionReport
    contents: dict[int, tuple[str, ...]]
    setup_wall_s: float
    mission_wall_s: float

    @property
    def correct_compartments(self) -> int:
        """Compartments holding exactly the one part the plan wants."""
        return sum(self.contents.get(t.kit_slot, ()) == (t.part_kind,) for t in self.plan.tasks)

    @property
    def claims_confirmed(self) -> bool:
        """Every part the robot reports as kitted is in its compartment."""
        tasks = self.plan.tasks
        return all(
            tasks[r.index].part_kind in self.contents.get(tasks[r.index].kit_slot, ())
            for r in self.report.tasks
            if r.result == "kitted"
        )


class TwinMission:
    """One mission of ``scenario`` on a fresh twin (``seed``: world, sensors and the skills'
    rng); with ``record`` (a new folder) every reading, command and event of the mission goes
    into a ROS 2 bag there (:mod:`kittingbot.io.mission_recorder`)."""

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        params: SkillParams | None = None,
        record: Path | None = None,
    ) -> None:
        t0 = time.perf_counter()
        self.world: World = build_world(scenario, seed)
        self.sim = Simulation(self.world, seed=self.world.seed)
        self.robot = SimRobot(self.sim)
        self.recorder: MissionRecorder | None = None
        robot: RobotInterface = self.robot
        if record is not None:  # every reading, command and event into a ROS 2 bag
            self.recorder = open_recording(record, scenario, self.robot.now)
            robot = RecordingRobot(
                self.robot, self.recorder, lambda: self.skills.pose_estimate(),
                1.0 / scenario.sensors.laser_rate_hz,
            )  # fmt: skip
        self.mission_robot = robot
        self.skills = KittingSkills(
            scenario, robot, make_rng(self.world.seed), params, events=self.recorder
        )
        self.robot.base_pose_estimate = self.skills.pose_estimate
        self.plan = plan_from_scenario(scenario)
        self.setup_wall_s = time.perf_counter() - t0

    def run(self, wrap: Wrapper | None = None, journal_path: Path | None = None) -> MissionOutcome:
        """Run the mission to its end; ``wrap`` decorates every skill."""
        skills = self.skills.skills()
        if self.recorder is not None:
            rec = self.recorder
            skills = {s: report_steps(rec, s, f) for s, f in skills.items()}
        if wrap is not None:
            skills = {s: wrap(s, f) for s, f in skills.items()}
        journal = Journal(journal_path or ":memory:")
        w0 = time.perf_counter()
        report = run_mission(self.plan, skills, self.mission_robot, journal)
        wall = time.perf_counter() - w0
        journal.close()
        if self.recorder is not None:
            self.recorder.close()
        contents = kit_contents(self.sim, self.world)
        return MissionOutcome(self.plan, report, contents, self.setup_wall_s, wall)

    def close(self) -> None:
        """Free the renderer (and finish the recording of a mission that did not end)."""
        if self.recorder is not None and not self.recorder.closed:
            self.recorder.close()
        self.sim.close()
