"""Arm motion on any :class:`~kittingbot.execution.RobotInterface`: planned and monitored moves
(SMTO, then the monitored executor), straight-line tool moves, and the escape of a held part
straight up out of a collision — against a known scene sensed from the robot's cameras.

The compute of planning and sensing is charged to the robot's clock (the robot waits while it
thinks), on the clock of :attr:`ArmMotionParams.monitor`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.clock import frozen_clock
from kittingbot.core.errors import SimulationError
from kittingbot.core.records import JointTrajectory
from kittingbot.execution.arm_executor import (
    ROBOT_PADDING_M,
    depth_points,
    execute_arm_motion,
    follow_within_limits,
    known_scene,
)
from kittingbot.execution.interface import RobotInterface
from kittingbot.navigation.localization import LikelihoodField
from kittingbot.planning import (
    DistanceField,
    EndEffectorConstraint,
    HeldPart,
    JointGoal,
    PlanResult,
    PlanStatus,
    PoseGoal,
    RobotModel,
    SMTOConfig,
    build_problem,
    check_trajectory,
    fk_tip,
    remove_robot_points,
    solve,
    time_parametrize,
)
from kittingbot.planning.kinematics import track_poses
from kittingbot.planning.monitor import MonitorConfig
from kittingbot.planning.safety import PersonTracker

F64 = NDArray[np.float64]

REPLAY_PLAN_ITERATIONS = 1500
REPLAY_REPLAN_ITERATIONS = 50
"""SMTO iteration budgets of replayable runs (the plans, the executor's replans): about what their
time budgets (3 s, 0.1 s) allow on one core."""


def _iteration_budget(cfg: SMTOConfig, iterations: int) -> SMTOConfig:
    """``cfg`` stopping after ``iterations`` phase-1 iterations, not on time."""
    return replace(cfg, time_budget_s=float("inf"), max_iters_phase1=iterations)


@dataclass(frozen=True)
class ArmMotionParams:
    """How the arm moves (SI units, angles in rad)."""

    linear_speed_scale: float = 0.25
    """Fraction of the joint speed and acceleration limits for straight-line tool moves."""
    upright_max_angle: float = float(np.radians(30.0))
    """Largest angle (rad) of the tool axis from straight down while a part is held."""
    escape_step: float = 0.05
    """Step (m) of the straight move up out of a collision of the held part."""
    escape_max: float = 0.15
    """Largest total rise (m) of that escape."""
    field_resolution: float = 0.04
    """Cell size (m) of the known scene's distance field."""
    field_half_extent: float = 3.0
    """Half side (m) of the known scene's square around the base."""
    field_height: float = 2.2
    """Top (m, world z) of the known scene."""
    planner: SMTOConfig = field(default_factory=SMTOConfig)
    """The arm planner's settings (SMTO)."""
    monitor: MonitorConfig = field(default_factory=MonitorConfig)
    """The monitored executor's settings; its ``clock`` is the one compute is charged on."""

    def replayable(self) -> ArmMotionParams:
        """These settings for a run that its seed alone decides: no compute charged
        (:func:`~kittingbot.core.clock.frozen_clock`), the planners on iteration budgets
        (``REPLAY_*_ITERATIONS``) instead of time budgets."""
        mon = self.monitor
        replan = _iteration_budget(mon.replan, REPLAY_REPLAN_ITERATIONS)
        return replace(
            self,
            planner=_iteration_budget(self.planner, REPLAY_PLAN_ITERATIONS),
            monitor=replace(mon, clock=frozen_clock, replan=replan),
        )


@dataclass(frozen=True)
class HeldModel:
    """A held part as the planner models it: ``padded`` (its spheres grown by a margin for the
    part's sag and fit errors) and ``bare`` (the same without that margin)."""

    padded: HeldPart
    bare: HeldPart


def down_axis_constraint(max_angle: float) -> EndEffectorConstraint:
    """The tool's z axis within ``max_angle`` rad of straight down (world −z)."""
    return EndEffectorConstraint(
        axis_tip=np.array([0.0, 0.0, 1.0]),
        axis_world=np.array([0.0, 0.0, -1.0]),
        max_angle=max_angle,
    )


class ArmMotion:
    """The arm's moves on ``robot`` with planning model ``model``.

    ``T_world_base`` gives the base pose estimate (4, 4) when called; ``layout`` (k, 3) m, world,
    are points of what the robot knows of its surroundings (walls, tables), added to every sensed
    scene; ``laser_map`` is the laser localizer's field (the executor's person tracking ignores
    what it explains); ``scene_camera`` is the camera that senses the scene when none was sensed.
    """

    def __init__(
        self,
        robot: RobotInterface,
        model: RobotModel,
        rng: np.random.Generator,
        params: ArmMotionParams,
        T_world_base: Callable[[], F64],
        layout: F64,
        laser_map: LikelihoodField | None,
        scene_camera: str,
    ) -> None:
        self.robot = robot
        self.model = model
        self.rng = rng
        self.p = params
        self.T_world_base = T_world_base
        self.layout = layout
        self.laser_map = laser_map
        self.scene_camera = scene_camera
        self.field: DistanceField | None = None
        self.tracker = PersonTracker(model)  # one for every arm motion: no new warm-up

    def q(self) -> F64:
        """The arm's encoders (rad), clipped to the limits (noise may read a joint resting at its
        limit as just beyond it)."""
        return self.model.clip(self.robot.arm_state().position)

    def sense_scene(self, cameras: tuple[str, ...]) -> None:
        """Rebuild the known scene from the cameras' current frames
        (:func:`~kittingbot.execution.arm_executor.known_scene`) plus the known layout."""
        t0 = self.p.monitor.clock()
        T_wb = self.T_world_base()
        pts = [depth_points(self.robot, cam) for cam in cameras]
        p = remove_robot_points(self.model, self.q(), T_wb, np.concatenate(pts), ROBOT_PADDING_M)
        mount = T_wb[:2, 3]
        h = self.p.field_half_extent
        lo = np.r_[mount - h, -0.1]
        hi = np.r_[mount + h, self.p.field_height]
        fld = known_scene(p, lo, hi, self.p.field_resolution)
        fld.add_points(self.layout)  # what the robot knows of the layout, also where it is hidden
        self.field = fld
        self.robot.wait(self.p.monitor.clock() - t0)

    def forget_scene(self) -> None:
        """Drop the known scene (the base moved): the next motion senses it anew."""
        self.field = None

    def scene(self) -> DistanceField:
        """The known scene, sensed with ``scene_camera`` if there is none."""
        if self.field is None:
            self.sense_scene((self.scene_camera,))
        assert self.field is not None
        return self.field

    def move(self, goal: JointGoal | PoseGoal, held: HeldModel | None = None) -> str:
        """Plan (SMTO) and execute (monitored) an arm motion; "" or why it failed. Holding a
        part, the tool stays within ``upright_max_angle`` of straight down (in the plan and in
        every replan of the executor); a motion that starts tilted further first turns the tool
        upright where it is, and one whose start is in collision first goes straight up out of it
        (:meth:`escape_up`), or if that does not free it, is planned with the part's bare model
        (the pad is the model's margin, not the part)."""
        T_wb = self.T_world_base()
        if held is not None and self.tilt() > self.p.upright_max_angle:
            why = self.move(PoseGoal(self.upright_here()))
            if why:
                return f"turning the part upright: {why}"
        part = held.padded if held is not None else None
        res = self.plan(goal, part)
        if isinstance(res, str):
            return res
        if held is not None and part is not None and res.status is PlanStatus.START_IN_COLLISION:
            if not self.escape_up(part):
                res = self.plan(goal, part)
            if not isinstance(res, str) and res.status is PlanStatus.START_IN_COLLISION:
                part = held.bare
                res = self.plan(goal, part)
            if isinstance(res, str):
                return res
        if not res.success or res.trajectory is None:
            return f"planning: {res.reason}"
        try:
            ex = execute_arm_motion(
                self.robot, self.model, res.trajectory, self.scene(), T_wb, self.rng,
                config=self.p.monitor, tracker=self.tracker, laser_map=self.laser_map, held=part,
            )  # fmt: skip
        except SimulationError as e:  # the controller refused a command
            return f"execution: the arm refused the motion: {e}"
        return "" if ex.success else f"execution: {ex.reason}"

    def plan(self, goal: JointGoal | PoseGoal, part: HeldPart | None) -> PlanResult | str:
        """An SMTO plan from the arm's configuration (with the held ``part``), or why its goal
        failed ("goal: …"); the compute is charged to the robot's clock."""
        t0 = self.p.monitor.clock()
        pb = build_problem(
            self.model, self.q(), goal, self.rng, T_world_root=self.T_world_base(),
            field=self.scene(), held=part, config=self.p.planner,
        )  # fmt: skip
        res = solve(pb, self.rng) if pb.goal_status.value == "success" else None
        self.robot.wait(self.p.monitor.clock() - t0)
        return f"goal: {pb.goal_reason}" if res is None else res

    def clearance(self, q: F64, part: HeldPart) -> float:
        """Least clearance (m) of the arm and the held ``part`` at ``q`` (rad) to the scene; the
        compute is charged to the robot's clock."""
        t0 = self.p.monitor.clock()
        pb = build_problem(
            self.model, q, JointGoal(q), T_world_root=self.T_world_base(), field=self.scene(),
            held=part, config=self.p.planner,
        )  # fmt: skip
        z = np.zeros((1, q.shape[0]))
        at_q = JointTrajectory(self.model.joint_names, np.zeros(1), q[None], z, z.copy())
        clear = check_trajectory(pb, at_q).min_clearance
        self.robot.wait(self.p.monitor.clock() - t0)
        return clear

    def escape_up(self, part: HeldPart) -> str:
        """Move straight up, ``escape_step`` at a time and at most ``escape_max``, while that
        raises the clearance of the held ``part``'s model, until it is clear; "" or why not (a
        part lifted from a deep box can still touch the scene as sensed before the pick)."""
        T_wb = self.T_world_base()
        clear = self.clearance(self.q(), part)
        for _ in range(round(self.p.escape_max / self.p.escape_step)):
            if clear >= 0.0:
                return ""
            T_up = fk_tip(self.model, self.q(), T_wb)
            T_up[2, 3] += self.p.escape_step
            Q, why = self.line(self.q(), T_up)
            if why:
                return why
            nxt = self.clearance(Q[-1], part)
            if nxt <= clear:
                return f"the clearance does not grow going up ({clear * 1e3:.0f} mm)"
            why = self.move_linear(T_up)
            if why:
                return why
            clear = self.clearance(self.q(), part)
        return "" if clear >= 0.0 else f"still in collision {self.p.escape_max * 1e2:.0f} cm up"

    def tilt(self) -> float:
        """Angle (rad) of the tool axis from straight down."""
        z = fk_tip(self.model, self.q(), self.T_world_base())[:3, 2]
        return float(np.arccos(np.clip(-z[2], -1.0, 1.0)))

    def upright_here(self) -> F64:
        """The TCP pose at the current position with the tool straight down, its heading kept."""
        T = fk_tip(self.model, self.q(), self.T_world_base())
        x = np.r_[T[:2, 0], 0.0]
        x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
        z = np.array([0.0, 0.0, -1.0])
        T_up = np.eye(4)
        T_up[:3, 0], T_up[:3, 1], T_up[:3, 2], T_up[:3, 3] = x, np.cross(z, x), z, T[:3, 3]
        return T_up

    def line(self, q0: F64, T_world_goal: F64, steps: int = 12) -> tuple[F64, str]:
        """Configurations (steps, n) rad taking the TCP from where ``q0`` puts it along a straight
        line to ``T_world_goal`` (4, 4) with the goal's orientation, and "" — or why they do not
        (IK error over 2 mm or 0.02 rad, or beyond the joint limits)."""
        T_wb = self.T_world_base()
        T0 = fk_tip(self.model, q0, T_wb)
        s = np.linspace(0.0, 1.0, steps + 1)[1:]
        poses = np.repeat(T_world_goal[None], steps, axis=0)
        poses[:, :3, 3] = T0[:3, 3] + s[:, None] * (T_world_goal[:3, 3] - T0[:3, 3])
        Q, ep, er = track_poses(self.model, q0, poses, T_wb)
        if ep.max() > 2e-3 or er.max() > 2e-2 or not self.model.within_limits(Q):
            return Q, f"no straight-line IK (error {ep.max() * 1e3:.1f} mm, {er.max():.3f} rad)"
        return Q, ""

    def move_linear(self, T_world_goal: F64, steps: int = 12) -> str:
        """Move the TCP along a straight line to ``T_world_goal`` (4, 4) with fixed orientation
        (Cartesian, not checked against the scene: the short approach and retreat moves whose
        clearance the caller checked). "" or why it failed."""
        q0 = self.q()
        Q, why = self.line(q0, T_world_goal, steps)
        if why:
            return why
        m = self.model
        traj = time_parametrize(
            np.vstack([q0, Q]),
            m.v_max * self.p.linear_speed_scale,
            m.a_max * self.p.linear_speed_scale,
            m.joint_names,
        )
        try:  # the spline through IK points on a joint limit overshoots it by a few mrad
            follow_within_limits(self.robot, m, traj)
        except SimulationError as e:  # the controller refused the command
            return f"the arm refused the motion: {e}"
        self.robot.wait(float(traj.times[-1]) + 0.2)
        return ""
