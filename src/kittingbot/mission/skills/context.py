"""What every skill of a mission shares: the robot and its models, the navigator, the arm's
motions, what was learned about the current task, and the moves several skills make (tuck,
drive, gripper)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.schema import Scenario
from kittingbot.core.events import BasePathPlanned, EventSink, NoEvents
from kittingbot.core.transforms import invert, se2_to_T, transform_points
from kittingbot.execution.arm_motion import ArmMotion, HeldModel, down_axis_constraint
from kittingbot.execution.interface import RobotInterface
from kittingbot.mission.fsm import MissionState
from kittingbot.mission.runner import charge_compute
from kittingbot.mission.skills.layout import layout_points
from kittingbot.mission.skills.params import SkillParams
from kittingbot.navigation import (
    LocalPlannerParams,
    Navigator,
    NavigatorParams,
    NavState,
    build_scenario_map,
)
from kittingbot.navigation.records import Footprint, MotionLimits
from kittingbot.perception.container_params import DetectorParams
from kittingbot.perception.grasps import Grasp, GraspParams
from kittingbot.perception.segmentation import PartSegment
from kittingbot.perception.variants.infer import VariantRecognizer, shipped_recognizer
from kittingbot.planning import HeldPart, JointGoal, Payload, spheres_along, warm_up
from kittingbot.planning.monitor import warm_up_monitor
from kittingbot.planning.robots import arm_model, kit_slots_in_base

F64 = NDArray[np.float64]
T = TypeVar("T")


@dataclass
class TaskMemory:
    """What the skills learned about the current task (reset when the task changes)."""

    task: int = -1
    """Index of the task in the plan."""
    T_world_box: F64 | None = None
    """The detected container's pose (4, 4), world."""
    grasps: tuple[Grasp, ...] = ()
    """The ranked grasps of the last observation."""
    parts: tuple[PartSegment, ...] = ()
    """The segment of each of those grasps."""
    grasp: Grasp | None = None
    """The grasp taken."""
    part: PartSegment | None = None
    """The segment of the part taken."""
    hang: float = 0.05
    """How far (m) the held part reaches below the grasp."""
    rejected: list[F64] = field(default_factory=list)
    """Grasp positions (3,) m, world, of parts put back: their places are skipped."""


class SkillContext:
    """The shared state of one mission's skills on ``robot`` in ``scenario``'s supermarket.

    The robot knows the scenario's layout (map of walls, tables and nominal container places,
    its start pose) and its own description; everything else it senses. ``rng`` seeds IK,
    planning and detection. ``events`` hears what the skills find (detections, segments,
    grasps, base paths); none by default.
    """

    def __init__(
        self,
        scenario: Scenario,
        robot: RobotInterface,
        rng: np.random.Generator,
        params: SkillParams | None = None,
        recognizer: VariantRecognizer | None = None,
        events: EventSink | None = None,
    ) -> None:
        self.scenario = scenario
        self.events: EventSink = events or NoEvents()
        self.robot = robot
        self.rng = rng
        self.p = params or SkillParams()
        self.recognizer = recognizer or shipped_recognizer()
        self.robot_description = scenario.robot.description
        self.model = arm_model(self.robot_description)
        warm_up(self.model)
        warm_up_monitor(self.model)
        self.T_base_slots = kit_slots_in_base(self.robot_description)
        self.scene_camera = self.robot_description.scene_camera
        self.wrist_camera = self.robot_description.wrist_camera
        smap = build_scenario_map(scenario)
        self.dt_nav = 1.0 / scenario.sensors.laser_rate_hz
        start = scenario.robot.start
        self.start_pose = np.array([start.x_m, start.y_m, np.radians(start.yaw_deg)])
        self.nav = Navigator(
            smap.grid,
            self.start_pose,
            np.diag([0.05**2, 0.05**2, np.radians(2.0) ** 2]),
            segments_world=smap.wall_segments,
            circles_world=smap.leg_circles,
            footprint=Footprint.of(self.robot_description.base),
            limits=MotionLimits.of(self.robot_description.base),
            planning_grid=smap.planning_grid,
            params=NavigatorParams(local=LocalPlannerParams(latency=self.dt_nav + 0.1)),
        )
        self.motion = ArmMotion(
            robot,
            self.model,
            rng,
            self.p.motion,
            self.T_world_base,
            layout_points(scenario, smap),
            self.nav.localizer.field,  # laser points it explains are not people
            self.scene_camera.name,
        )
        self.mem = TaskMemory()
        self.detector = DetectorParams()
        self.grasping = GraspParams(stroke=self.robot_description.gripper.stroke_m)

    def pose_estimate(self) -> F64:
        """The base pose estimate (x, y m, yaw rad) in the map (= world) frame."""
        return self.nav.localizer.estimate.pose.copy()

    def T_world_base(self) -> F64:
        """The base pose estimate as a (4, 4) transform."""
        return se2_to_T(*self.pose_estimate())

    def charged(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """``fn(*args, **kwargs)``, its compute time charged to the robot's clock."""
        return charge_compute(self.robot, self.p.motion.monitor.clock, fn, *args, **kwargs)

    def memory(self, ms: MissionState) -> TaskMemory:
        """The memory of the mission state's task (a fresh one when the task changed)."""
        if self.mem.task != ms.task:
            self.mem = TaskMemory(task=ms.task)
        return self.mem

    def held_model(self) -> HeldModel:
        """The part in the gripper as the planner models it (``held_sphere_tip``, a pipe's spheres
        along its fitted axis — grown by ``held_pad`` in the padded model — ``payload_kg``, kept
        upright within the motion's ``upright_max_angle``)."""

        def part(padded: bool) -> HeldPart:
            return HeldPart(
                np.vstack([self.p.held_sphere_tip, self.pipe_spheres_tip(padded)]),
                Payload.point(self.p.payload_kg),
                down_axis_constraint(self.p.motion.upright_max_angle),
            )

        return HeldModel(padded=part(True), bare=part(False))

    def pipe_spheres_tip(self, padded: bool = True) -> F64:
        """Spheres (A, 4: x, y, z, r m, tip frame) along the held pipe's cylinders as fitted
        before the grasp, each grown by ``held_pad`` if ``padded`` (none for other parts, or
        with nothing picked: the one sphere between the fingers holds them)."""
        g, part = self.mem.grasp, self.mem.part
        if g is None or part is None or not part.cylinders:
            return np.zeros((0, 4))
        cyl = part.cylinders
        T_tip_world = invert(g.T_world_grasp)
        return spheres_along(
            transform_points(T_tip_world, np.array([c.p0_world for c in cyl])),
            transform_points(T_tip_world, np.array([c.p1_world for c in cyl])),
            np.array([c.radius + (self.p.held_pad if padded else 0.0) for c in cyl]),
            self.p.held_spacing,
        )

    def gripper(self, width: float, seconds: float, force: float | None = None) -> None:
        """Command the fingers to ``width`` m (at ``force`` N, default ``grip_force``) and wait
        ``seconds`` of robot time."""
        self.robot.command_gripper(width, self.p.grip_force if force is None else force)
        self.robot.wait(seconds)

    @property
    def release_width(self) -> float:
        """Opening (m) at the kit: ``release_width`` or the gripper's full stroke."""
        w = self.p.release_width
        return self.robot_description.gripper.stroke_m if w is None else w

    def open_width(self) -> float:
        """Opening (m) that lets go of the held part: its grasp's opening."""
        g = self.mem.grasp
        return g.opening if g is not None else 0.08

    def tuck(self) -> str:
        """Move the arm to the driving configuration (planned against what the PTSS sees ahead);
        "" or why not."""
        goal = self.robot_description.arm.pose(self.p.tuck_pose)
        if np.max(np.abs(self.motion.q() - goal)) < 0.02:
            return ""
        self.point_ptu_ahead()
        self.motion.sense_scene((self.scene_camera.name,))
        return self.motion.move(JointGoal(goal))

    def point_ptu_ahead(self) -> None:
        """Point the PTSS ahead and down over the base and wait for it to settle."""
        self.robot.point_ptu(0.0, np.radians(35.0))
        self.robot.wait(1.0)

    def drive(self, goal: F64, dock: bool, approach: tuple[float, float] = (1.0, 0.0)) -> str:
        """Localize at rest, plan and drive to ``goal`` (x, y, yaw); "" or why not."""
        robot, nav, dt = self.robot, self.nav, self.dt_nav
        for _ in range(3):
            nav.step(robot.odometry(), robot.laser_scans(), robot.now(), dt)
            robot.wait(dt)
        r = self.charged(nav.set_goal, goal, dock=dock, approach_base=approach)
        if not r.ok or r.path is None:
            return f"planning: {r.reason}"
        self.events.emit(BasePathPlanned(robot.now(), r.path.poses))
        clock = self.p.motion.monitor.clock
        t0 = robot.now()
        state, reason = nav.state, ""
        while robot.now() - t0 < self.p.nav_time_limit_s:
            w0 = clock()
            st = nav.step(robot.odometry(), robot.laser_scans(), robot.now(), dt)
            robot.command_base_velocity(st.command.twist_base)
            state, reason = st.state, st.reason
            robot.wait(max(dt, clock() - w0))
            if state in (NavState.SUCCEEDED, NavState.FAILED):
                break
        robot.command_base_velocity(np.zeros(3))
        robot.wait(0.3)
        if state is NavState.SUCCEEDED:
            return ""
        return reason or f"not arrived within {self.p.nav_time_limit_s:.0f} s"
