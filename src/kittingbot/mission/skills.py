"""The mission's skills: each FSM state carried out with perception, planning, navigation and the
monitored arm executor, on any :class:`~kittingbot.execution.RobotInterface` — sensor data only.

Per task (one part into one kit compartment):

- NAVIGATE: tuck the arm over the base (planned and monitored), localize at rest, drive to the
  container's picking pose and dock at the table (laser localization against the map).
- LOCATE_CONTAINER: point the PTSS at the container's nominal place (the scenario's layout),
  detect it (edges → lines → tuples → ICP) and keep the detection closest to that place; the
  PTSS frame becomes the arm planner's known scene.
- OBSERVE_CONTENT: move the wrist camera to the observation pose above the box, segment the
  content and rank the grasps (the wrist frame joins the known scene).
- PICK: open, move to the pre-grasp (planned), descend straight, close, lift straight; the n-th
  attempt of a task takes the n-th ranked grasp.
- VERIFY_GRASP: the fingers stopped on something (opening above a minimum).
- RECOGNIZE: the PTSS looks at the gripper (the part turned about the tool axis between views), the
  recognizer names the variant from the views' averaged probabilities and median feature distance
  and outline (size check); a support must be the task's variant, any other part must come out
  "unknown". A wrong or unrecognizable part is put back (RETURN_PART) and its place is skipped by
  later grasps; a view blocked by someone in front of the part is waited out, and when every view
  stays blocked the step fails and is retried.
- PLACE: carry the part upright above the task's kit compartment (payload, attached sphere,
  tool-axis constraint), lower it, release, retreat, and look into the compartment with the
  wrist camera: only a part seen there counts as kitted (an empty one: pick again).
- DELIVER: tuck and drive back to the start pose (the line side where the kit is delivered).

Compute time (planning, perception, navigation) is charged to the robot clock: the robot waits
while it thinks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.containers import klt, slotted_insert
from kittingbot.assets.parts import SUPPORTS
from kittingbot.assets.robot import (
    GRIPPER,
    KLT_FLOOR_BELOW_RIM,
    KLT_INNER,
    PTSS_CAMERA,
    WRIST_CAMERA,
)
from kittingbot.config.schema import Scenario
from kittingbot.core.clock import frozen_clock
from kittingbot.core.errors import SimulationError
from kittingbot.core.records import JointTrajectory, RGBDFrame
from kittingbot.core.transforms import invert, rot_z, se2_to_T, transform_points
from kittingbot.execution.arm_executor import (
    ROBOT_PADDING_M,
    depth_points,
    execute_arm_motion,
    follow_within_limits,
    known_scene,
    look_at,
)
from kittingbot.execution.interface import RobotInterface
from kittingbot.mission.fsm import MissionState, Outcome, State
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import Skill, StepResult, charge_compute
from kittingbot.navigation import (
    LocalPlannerParams,
    Navigator,
    NavigatorParams,
    NavState,
    ScenarioMap,
    build_scenario_map,
    picking_pose,
)
from kittingbot.navigation.records import KMR_LIMITS
from kittingbot.perception.container_params import DetectorParams
from kittingbot.perception.containers import detect_containers
from kittingbot.perception.grasps import Grasp, plan_grasps
from kittingbot.perception.kit_compartment import CompartmentParams, look_into_compartment
from kittingbot.perception.observation import observation_pose
from kittingbot.perception.segmentation import PartKind, PartSegment, segment_content
from kittingbot.perception.variants.crop import Crop, tcp_pixel, window_depth
from kittingbot.perception.variants.infer import (
    UNKNOWN,
    VariantPrediction,
    VariantRecognizer,
    shipped_recognizer,
)
from kittingbot.planning import (
    DistanceField,
    EndEffectorConstraint,
    HeldPart,
    JointGoal,
    Payload,
    PlanResult,
    PlanStatus,
    PoseGoal,
    SMTOConfig,
    build_problem,
    check_trajectory,
    fk_tip,
    remove_robot_points,
    solve,
    spheres_along,
    time_parametrize,
    warm_up,
)
from kittingbot.planning.kinematics import track_poses
from kittingbot.planning.monitor import MonitorConfig, warm_up_monitor
from kittingbot.planning.robots import kit_slots_in_base, kmr_iiwa_arm
from kittingbot.planning.safety import PersonTracker

F64 = NDArray[np.float64]
T = TypeVar("T")


@dataclass(frozen=True)
class SkillParams:
    """How the skills act (SI units, angles in rad unless the name says deg).

    ``tuck_arm_deg``: arm configuration while driving (over the base, inside the footprint).
    ``nav_time_limit_s``: robot time one drive may take. ``detect_max_offset_m``: a detection
    farther than this from the container's nominal place is another box. ``grip_force`` N;
    ``close_s`` / ``open_s``: robot time for the fingers. ``min_held_width``: an opening below
    this after closing means the fingers met nothing. ``linear_speed_scale``: fraction of the
    joint limits for the straight approach, lift and place moves. ``place_clearance``: the held
    part's lowest point above the kit floor at release. ``retreat``: straight up after release.
    ``payload_kg``, ``held_sphere_tip`` (1, 4) and ``upright_max_angle`` model the held part for
    planning; a pipe adds spheres along the cylinders fitted to it before the grasp, at most
    ``held_spacing`` apart, grown by ``held_pad`` (its ends sag once lifted).
    ``field_*``: the arm planner's distance field around the base.
    ``pregrasp_raises`` (m): a pre-grasp pose the arm's coarser scene model finds in collision
    is tried this much higher on its approach line (the grasp planner checked the line).
    ``release_width``: opening (m) at the kit — wide: a part opened on only as far as its grasp
    stayed wedged between the fingers. ``skip_radius``: grasps this close to a part that was
    put back are not tried again.
    ``show_tcp_base`` (m, base frame): where the part is shown to the PTSS;
    ``show_turns_deg``: the views of it, each turned about the tool axis (joint 7) by this
    much from the show pose, taken until the views' averaged class probabilities name the
    task's variant (a second look from the same pose would only resample the noise); a view
    of a support with more than ``max_occluded`` of the crop window in front of the part
    (someone between the PTSS and the gripper) is taken again each second for up to
    ``occlusion_wait_s`` while it reads unknown. ``escape_step``/``escape_max`` (m): a held
    motion whose start is in collision first goes straight up by these steps while that raises
    the clearance (at most ``escape_max``). ``planner``: the arm planner's settings (SMTO);
    ``monitor``: the arm executor's, whose ``clock`` every skill's compute is charged on.
    """

    tuck_arm_deg: tuple[float, ...] = (165.0, 0.0, 0.0, -90.0, 0.0, 90.0, 0.0)
    nav_time_limit_s: float = 120.0
    detect_max_offset_m: float = 0.15
    grip_force: float = 40.0
    close_s: float = 0.8
    open_s: float = 0.5
    min_held_width: float = 0.004
    linear_speed_scale: float = 0.25
    place_clearance: float = 0.02
    retreat: float = 0.12
    release_width: float = GRIPPER.stroke
    payload_kg: float = 0.6
    held_sphere_tip: tuple[float, float, float, float] = (0.0, 0.0, 0.03, 0.05)
    held_spacing: float = 0.03
    held_pad: float = 0.015
    pregrasp_raises: tuple[float, ...] = (0.0, 0.05)
    upright_max_angle: float = float(np.radians(30.0))
    field_resolution: float = 0.04
    field_half_extent: float = 3.0
    field_height: float = 2.2
    skip_radius: float = 0.04
    show_tcp_base: tuple[float, float, float] = (0.55, 0.30, 1.20)
    show_turns_deg: tuple[float, ...] = (0.0, 45.0, -45.0)
    max_occluded: float = 0.1
    occlusion_wait_s: float = 10.0
    escape_step: float = 0.05
    escape_max: float = 0.15
    planner: SMTOConfig = field(default_factory=SMTOConfig)
    monitor: MonitorConfig = field(default_factory=MonitorConfig)

    def replayable(self) -> SkillParams:
        """These settings for a run that its seed alone decides (a failure replays): compute is
        not charged to the robot (:func:`~kittingbot.core.clock.frozen_clock`) and the arm
        planners stop on iteration budgets instead of time budgets (``REPLAY_*_ITERATIONS``)."""
        mon = self.monitor
        replan = _iteration_budget(mon.replan, REPLAY_REPLAN_ITERATIONS)
        return replace(
            self,
            planner=_iteration_budget(self.planner, REPLAY_PLAN_ITERATIONS),
            monitor=replace(mon, clock=frozen_clock, replan=replan),
        )


@dataclass
class TaskMemory:
    """What the skills learned about the current task (reset when the task changes)."""

    task: int = -1
    T_world_box: F64 | None = None
    grasps: tuple[Grasp, ...] = ()
    parts: tuple[PartSegment, ...] = ()
    grasp: Grasp | None = None
    part: PartSegment | None = None
    hang: float = 0.05
    rejected: list[F64] = field(default_factory=list)


REPLAY_PLAN_ITERATIONS = 1500
REPLAY_REPLAN_ITERATIONS = 50
"""SMTO iteration budgets of replayable runs (the mission's plans, the executor's replans):
about what their time budgets (3 s, 0.1 s) allow on one core."""


def _iteration_budget(cfg: SMTOConfig, iterations: int) -> SMTOConfig:
    """``cfg`` stopping after ``iterations`` phase-1 iterations, not on time."""
    return replace(cfg, time_budget_s=float("inf"), max_iters_phase1=iterations)


LAYOUT_SPACING_M = 0.02
"""m: spacing of the points sampled on the known layout's surfaces."""
FINGER_CLEARANCE_M = 0.03
"""m below the TCP: the wrist camera's points above are the gripper's own fingers."""
RIM_CLEARANCE_M = 0.01
"""m: a held pipe's model (its inflated spheres) above the kit box's rims when carried in."""
LOOK_HEIGHT_M = KLT_FLOOR_BELOW_RIM + CompartmentParams().above_rim + FINGER_CLEARANCE_M + 0.01
"""m above a compartment's floor: the TCP's lowest height for the look after the release."""


def _grid(lo: F64, hi: F64, step: float) -> F64:
    """Points (k, 2) on a regular grid over the rectangle [lo, hi] (2,)."""
    u = np.arange(lo[0], hi[0] + 1e-9, step)
    v = np.arange(lo[1], hi[1] + 1e-9, step)
    U, V = np.meshgrid(u, v)
    return np.c_[U.ravel(), V.ravel()]


def layout_points(scenario: Scenario, smap: ScenarioMap, step: float = LAYOUT_SPACING_M) -> F64:
    """Points (k, 3) m, world, on the surfaces the robot knows from the layout: the room's inner
    wall faces up to the wall height, the table tops and the table legs (columns up to the
    tops). Containers, parts and people are not in it: they are sensed."""
    h_wall = scenario.room.wall_height_m
    pts = []
    for a, b in smap.wall_segments:
        n = max(int(np.linalg.norm(b - a) / step), 1)
        xy = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
        for z in np.arange(0.0, h_wall + 1e-9, step):
            pts.append(np.c_[xy, np.full(len(xy), z)])
    for t, c, size, yaw in zip(
        scenario.tables, smap.table_centers, smap.table_sizes, smap.table_yaws, strict=True
    ):
        uv = _grid(-size / 2, size / 2, step)
        R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        pts.append(np.c_[uv @ R.T + c, np.full(len(uv), t.size_m[2])])
    legs_per_table = len(smap.leg_circles) // max(len(scenario.tables), 1)
    for k, (x, y, r) in enumerate(smap.leg_circles):
        h_top = scenario.tables[k // legs_per_table].size_m[2]
        ang = np.linspace(0.0, 2 * np.pi, max(int(2 * np.pi * r / step), 6), endpoint=False)
        ring = np.c_[x + r * np.cos(ang), y + r * np.sin(ang)]
        for z in np.arange(0.0, h_top + 1e-9, step):
            pts.append(np.c_[ring, np.full(len(ring), z)])
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def _down_axis_constraint(max_angle: float) -> EndEffectorConstraint:
    return EndEffectorConstraint(
        axis_tip=np.array([0.0, 0.0, 1.0]),
        axis_world=np.array([0.0, 0.0, -1.0]),
        max_angle=max_angle,
    )


OCCLUDER_M = 0.3
"""m: depth this much nearer to the PTSS than the TCP is something in front of the held part
(the gripper and the part lie within about 0.15 m of the TCP's depth)."""


def occluded_share(frame: RGBDFrame, crop: Crop) -> float:
    """Share of the recognizer's crop window (:func:`window_depth`) whose depth lies more than
    :data:`OCCLUDER_M` in front of the TCP; 0 for a crop that could not be cut."""
    window = window_depth(frame, crop)
    if window is None:
        return 0.0
    return float(np.mean(np.nan_to_num(window, nan=np.inf) < crop.z_tcp - OCCLUDER_M))


def without_occluders(frame: RGBDFrame, z_tcp: float) -> RGBDFrame:
    """``frame`` with its depth more than :data:`OCCLUDER_M` in front of the TCP's depth
    ``z_tcp`` (m) made holes: what stands between the PTSS and the held part (a worker beside
    the robot) is not the part, and holes read as far, like the space around a part in the
    training renders."""
    if not np.isfinite(z_tcp) or z_tcp <= 0.0:
        return frame
    depth = frame.depth.copy()
    depth[depth < z_tcp - OCCLUDER_M] = np.nan
    return replace(frame, depth=depth)


def _summary(pred: VariantPrediction) -> str:
    """One view's answer for the journal: label, class and "none" probabilities, reason."""
    probs = [*zip(pred.classes, pred.probabilities, strict=True), ("none", pred.reject_probability)]
    p = ", ".join(f"{c} {v:.2f}" for c, v in probs)
    return f"{pred.label} ({'; '.join(filter(None, [p, pred.reason]))})"


class KittingSkills:
    """The skills of one mission on ``robot`` in ``scenario``'s supermarket.

    The robot knows the scenario's layout (map of walls, tables and nominal container places,
    its start pose) and its own description; everything else it senses. ``rng`` seeds IK,
    planning and detection. ``robot`` frames are posed by :meth:`pose_estimate` if the robot
    takes an estimator (``SimRobot.base_pose_estimate``); the caller wires that up.
    """

    def __init__(
        self,
        scenario: Scenario,
        robot: RobotInterface,
        rng: np.random.Generator,
        params: SkillParams | None = None,
        recognizer: VariantRecognizer | None = None,
    ) -> None:
        self.scenario = scenario
        self.robot = robot
        self.rng = rng
        self.p = params or SkillParams()
        self.recognizer = recognizer or shipped_recognizer()
        self.model = kmr_iiwa_arm()
        warm_up(self.model)
        warm_up_monitor(self.model)
        self.T_base_slots = kit_slots_in_base()
        smap = build_scenario_map(scenario)
        self.layout = layout_points(scenario, smap)
        self.dt_nav = 1.0 / scenario.sensors.laser_rate_hz
        start = scenario.robot.start
        self.start_pose = np.array([start.x_m, start.y_m, np.radians(start.yaw_deg)])
        self.nav = Navigator(
            smap.grid,
            self.start_pose,
            np.diag([0.05**2, 0.05**2, np.radians(2.0) ** 2]),
            segments_world=smap.wall_segments,
            circles_world=smap.leg_circles,
            limits=KMR_LIMITS,
            planning_grid=smap.planning_grid,
            params=NavigatorParams(local=LocalPlannerParams(latency=self.dt_nav + 0.1)),
        )
        self.laser_map = self.nav.localizer.field  # laser points it explains are not people
        self.field: DistanceField | None = None
        self.tracker = PersonTracker(self.model)  # one for every arm motion: no new warm-up
        self.mem = TaskMemory()
        self.detector = DetectorParams()

    # ------------------------------------------------------------------ state and helpers
    def pose_estimate(self) -> F64:
        """The base pose estimate (x, y m, yaw rad) in the map (= world) frame."""
        return self.nav.localizer.estimate.pose.copy()

    def T_world_base(self) -> F64:
        """The base pose estimate as a (4, 4) transform."""
        return se2_to_T(*self.pose_estimate())

    def skills(self) -> dict[State, Skill]:
        """The skill of every non-terminal state, for :func:`~kittingbot.mission.run_mission`."""
        return {
            State.NAVIGATE: self.navigate,
            State.LOCATE_CONTAINER: self.locate_container,
            State.OBSERVE_CONTENT: self.observe_content,
            State.PICK: self.pick,
            State.VERIFY_GRASP: self.verify_grasp,
            State.RECOGNIZE: self.recognize,
            State.PLACE: self.place,
            State.RETURN_PART: self.return_part,
            State.DELIVER: self.deliver,
        }

    def _charged(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """``fn(*args, **kwargs)``, its compute time charged to the robot's clock."""
        return charge_compute(self.robot, self.p.monitor.clock, fn, *args, **kwargs)

    def _memory(self, ms: MissionState) -> TaskMemory:
        if self.mem.task != ms.task:
            self.mem = TaskMemory(task=ms.task)
        return self.mem

    def _q(self) -> F64:
        """The arm's encoders (rad), clipped to the limits (noise may read a joint resting at
        its limit as just beyond it)."""
        return self.model.clip(self.robot.arm_state().position)

    def _sense_field(self, cameras: tuple[str, ...]) -> None:
        """Rebuild the arm planner's known scene from the cameras' current frames
        (:func:`~kittingbot.execution.arm_executor.known_scene`) plus the known layout."""
        t0 = self.p.monitor.clock()
        T_wb = self.T_world_base()
        q = self._q()
        pts = [depth_points(self.robot, cam) for cam in cameras]
        p = remove_robot_points(self.model, q, T_wb, np.concatenate(pts), ROBOT_PADDING_M)
        mount = T_wb[:2, 3]
        h = self.p.field_half_extent
        lo = np.r_[mount - h, -0.1]
        hi = np.r_[mount + h, self.p.field_height]
        fld = known_scene(p, lo, hi, self.p.field_resolution)
        fld.add_points(self.layout)  # what the robot knows of the layout, also where it is hidden
        self.field = fld
        self.robot.wait(self.p.monitor.clock() - t0)

    def _scene(self) -> DistanceField:
        if self.field is None:
            self._sense_field((PTSS_CAMERA.name,))
        assert self.field is not None
        return self.field

    def _move_arm(self, goal: JointGoal | PoseGoal, held: bool = False) -> str:
        """Plan (SMTO) and execute (monitored) an arm motion; "" or why it failed. Holding a
        part, the tool stays within ``upright_max_angle`` of straight down (in the plan and in
        every replan of the executor); a motion that starts tilted further first turns the
        tool upright where it is, and one whose start is in collision first goes straight up out
        of it (:meth:`_escape_up`), or if that does not free it, is planned with the held part's
        model not grown by ``held_pad`` (mission seed 9 at 61ebad3: −2 mm, not from below)."""
        T_wb = self.T_world_base()
        if held and self._tilt() > self.p.upright_max_angle:
            why = self._move_arm(PoseGoal(self._upright_here()))
            if why:
                return f"turning the part upright: {why}"
        part = self._held_part() if held else None
        res = self._plan(goal, part)
        if isinstance(res, str):
            return res
        if part is not None and res.status is PlanStatus.START_IN_COLLISION:
            if not self._escape_up(part):
                res = self._plan(goal, part)
            if not isinstance(res, str) and res.status is PlanStatus.START_IN_COLLISION:
                part = self._held_part(padded=False)  # within the pad: the model's, not the part's
                res = self._plan(goal, part)
            if isinstance(res, str):
                return res
        if not res.success or res.trajectory is None:
            return f"planning: {res.reason}"
        try:
            ex = execute_arm_motion(
                self.robot, self.model, res.trajectory, self._scene(), T_wb, self.rng,
                config=self.p.monitor, tracker=self.tracker, laser_map=self.laser_map, held=part,
            )  # fmt: skip
        except SimulationError as e:  # the controller refused a command
            return f"execution: the arm refused the motion: {e}"
        return "" if ex.success else f"execution: {ex.reason}"

    def _plan(self, goal: JointGoal | PoseGoal, part: HeldPart | None) -> PlanResult | str:
        """An SMTO plan from the arm's configuration (with the held ``part``), or why its goal
        failed ("goal: …"); the compute is charged to the robot's clock."""
        t0 = self.p.monitor.clock()
        pb = build_problem(
            self.model, self._q(), goal, self.rng, T_world_root=self.T_world_base(),
            field=self._scene(), held=part, config=self.p.planner,
        )  # fmt: skip
        res = solve(pb, self.rng) if pb.goal_status.value == "success" else None
        self.robot.wait(self.p.monitor.clock() - t0)
        return f"goal: {pb.goal_reason}" if res is None else res

    def _clearance(self, q: F64, part: HeldPart) -> float:
        """Least clearance (m) of the arm and the held ``part`` at ``q`` (rad) to the scene; the
        compute is charged to the robot's clock."""
        t0 = self.p.monitor.clock()
        pb = build_problem(
            self.model, q, JointGoal(q), T_world_root=self.T_world_base(), field=self._scene(),
            held=part, config=self.p.planner,
        )  # fmt: skip
        z = np.zeros((1, q.shape[0]))
        at_q = JointTrajectory(self.model.joint_names, np.zeros(1), q[None], z, z.copy())
        clear = check_trajectory(pb, at_q).min_clearance
        self.robot.wait(self.p.monitor.clock() - t0)
        return clear

    def _escape_up(self, part: HeldPart) -> str:
        """Move straight up, ``escape_step`` at a time and at most ``escape_max``, while that
        raises the clearance of the held ``part``'s model, until it is clear; "" or why not.
        (Mission seed 13: a pipe lifted from a deep box, its padded model still touched the
        scene as sensed before the pick, and every plan from there started in collision.)"""
        T_wb = self.T_world_base()
        clear = self._clearance(self._q(), part)
        for _ in range(round(self.p.escape_max / self.p.escape_step)):
            if clear >= 0.0:
                return ""
            T_up = fk_tip(self.model, self._q(), T_wb)
            T_up[2, 3] += self.p.escape_step
            Q, why = self._line(self._q(), T_up)
            if why:
                return why
            nxt = self._clearance(Q[-1], part)
            if nxt <= clear:
                return f"the clearance does not grow going up ({clear * 1e3:.0f} mm)"
            why = self._move_linear(T_up)
            if why:
                return why
            clear = self._clearance(self._q(), part)
        return "" if clear >= 0.0 else f"still in collision {self.p.escape_max * 1e2:.0f} cm up"

    def _held_part(self, padded: bool = True) -> HeldPart:
        """The part in the gripper as the planner models it (``held_sphere_tip``, a pipe's
        spheres along its fitted axis — grown by ``held_pad`` if ``padded`` — ``payload_kg``,
        kept upright within ``upright_max_angle``)."""
        return HeldPart(
            np.vstack([self.p.held_sphere_tip, self._pipe_spheres_tip(padded)]),
            Payload.point(self.p.payload_kg),
            _down_axis_constraint(self.p.upright_max_angle),
        )

    @staticmethod
    def _hang(g: Grasp, part: PartSegment, kind: str) -> float:
        """How far (m) the part reaches below the grasp: to its lowest point seen, or for a
        support to its CAD plate's bottom below its top seen (a support stands in a slot that
        hides its lower part; lowered by what shows, it was pushed into the compartment's
        floor and out of the fingers)."""
        z = part.points_world[:, 2]
        seen = float(g.T_world_grasp[2, 3] - z.min())
        if kind not in SUPPORTS:
            return seen
        return max(seen, SUPPORTS[kind].plate_height - float(z.max() - g.T_world_grasp[2, 3]))

    def _pipe_spheres_tip(self, padded: bool = True) -> F64:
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

    def _tilt(self) -> float:
        """Angle (rad) of the tool axis from straight down."""
        z = fk_tip(self.model, self._q(), self.T_world_base())[:3, 2]
        return float(np.arccos(np.clip(-z[2], -1.0, 1.0)))

    def _upright_here(self) -> F64:
        """The TCP pose at the current position with the tool straight down, its heading
        kept."""
        T = fk_tip(self.model, self._q(), self.T_world_base())
        x = np.r_[T[:2, 0], 0.0]
        x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
        z = np.array([0.0, 0.0, -1.0])
        T_up = np.eye(4)
        T_up[:3, 0], T_up[:3, 1], T_up[:3, 2], T_up[:3, 3] = x, np.cross(z, x), z, T[:3, 3]
        return T_up

    def _line(self, q0: F64, T_world_goal: F64, steps: int = 12) -> tuple[F64, str]:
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

    def _straight_moves(self, g: Grasp) -> Callable[[F64], str]:
        """The pre-grasp test of a pick: from a pre-grasp configuration the straight approach to
        ``g``'s grasp and the lift from there can be tracked ("" or why not; the lift far out on a
        high shelf stretches the elbow, and one IK branch runs joint 1 into its limit)."""

        def test(q_pre: F64) -> str:
            Q, why = self._line(q_pre, g.T_world_grasp)
            if why:
                return f"approach from there: {why}"
            why = self._line(Q[-1], g.T_world_lift)[1]
            return f"lift from there: {why}" if why else ""

        return test

    def _move_linear(self, T_world_goal: F64, steps: int = 12) -> str:
        """Move the TCP along a straight line to ``T_world_goal`` (4, 4) with fixed orientation
        (Cartesian, not checked against the scene: the short approach and retreat moves whose
        clearance the grasp planner checked). "" or why it failed."""
        q0 = self._q()
        Q, why = self._line(q0, T_world_goal, steps)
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

    def _gripper(self, width: float, seconds: float, force: float | None = None) -> None:
        self.robot.command_gripper(width, self.p.grip_force if force is None else force)
        self.robot.wait(seconds)

    def _tuck(self) -> str:
        q = self._q()
        goal = np.radians(self.p.tuck_arm_deg)
        if np.max(np.abs(q - goal)) < 0.02:
            return ""
        self._point_ptu_ahead()
        self._sense_field((PTSS_CAMERA.name,))
        return self._move_arm(JointGoal(goal))

    def _point_ptu_ahead(self) -> None:
        self.robot.point_ptu(0.0, np.radians(35.0))
        self.robot.wait(1.0)

    def _drive(self, goal: F64, dock: bool, approach: tuple[float, float] = (1.0, 0.0)) -> str:
        """Localize at rest, plan and drive to ``goal`` (x, y, yaw); "" or why not."""
        robot, nav, dt = self.robot, self.nav, self.dt_nav
        for _ in range(3):
            nav.step(robot.odometry(), robot.laser_scans(), robot.now(), dt)
            robot.wait(dt)
        r = self._charged(nav.set_goal, goal, dock=dock, approach_base=approach)
        if not r.ok:
            return f"planning: {r.reason}"
        t0 = robot.now()
        state, reason = nav.state, ""
        while robot.now() - t0 < self.p.nav_time_limit_s:
            w0 = self.p.monitor.clock()
            st = nav.step(robot.odometry(), robot.laser_scans(), robot.now(), dt)
            robot.command_base_velocity(st.command.twist_base)
            state, reason = st.state, st.reason
            robot.wait(max(dt, self.p.monitor.clock() - w0))
            if state in (NavState.SUCCEEDED, NavState.FAILED):
                break
        robot.command_base_velocity(np.zeros(3))
        robot.wait(0.3)
        if state is NavState.SUCCEEDED:
            return ""
        return reason or f"not arrived within {self.p.nav_time_limit_s:.0f} s"

    # ------------------------------------------------------------------ skills
    def navigate(
        self, robot: RobotInterface, task: PickTask | None, ms: MissionState
    ) -> StepResult:
        """Tuck the arm and drive to the picking pose of the task's container."""
        assert task is not None
        self._memory(ms)
        why = self._tuck()
        if why:
            return StepResult(Outcome.FAILED, f"tucking the arm: {why}")
        goal = picking_pose(self.scenario, task.container)
        why = self._drive(goal.pose_world, dock=True, approach=goal.approach_base)
        self.field = None
        return StepResult(Outcome.FAILED, why) if why else StepResult(Outcome.OK)

    def locate_container(
        self, robot: RobotInterface, task: PickTask | None, ms: MissionState
    ) -> StepResult:
        """Detect the task's container with the PTSS near its nominal place."""
        assert task is not None
        mem = self._memory(ms)
        c = self.scenario.container(task.container)
        model = klt(c.model)
        nominal = self.scenario.T_world_container(task.container)[:3, 3]
        rim = nominal + np.array([0.0, 0.0, model.height])
        look_at(robot, rim, self.T_world_base())
        frame = robot.rgbd(PTSS_CAMERA.name)
        res = self._charged(detect_containers, frame, [model], self.detector, self.rng)
        near = [
            d
            for d in res.detections
            if np.linalg.norm(d.T_world_box[:2, 3] - rim[:2]) <= self.p.detect_max_offset_m
        ]
        if not near:
            why = res.no_detection.message if res.no_detection else "only other boxes were seen"
            return StepResult(Outcome.FAILED, f"{task.container} not found: {why}")
        mem.T_world_box = near[0].T_world_box
        self._sense_field((PTSS_CAMERA.name,))
        return StepResult(Outcome.OK)

    def observe_content(
        self, robot: RobotInterface, task: PickTask | None, ms: MissionState
    ) -> StepResult:
        """Wrist camera above the box; segment the content and rank the grasps."""
        assert task is not None
        mem = self._memory(ms)
        assert mem.T_world_box is not None
        c = self.scenario.container(task.container)
        model = klt(c.model)
        obs = observation_pose(mem.T_world_box, model, WRIST_CAMERA.info, WRIST_CAMERA.depth_max)
        why = self._move_arm(PoseGoal(obs.T_world_tcp))
        if why:
            return StepResult(Outcome.FAILED, f"to the observation pose: {why}")
        robot.wait(0.2)
        frame = robot.rgbd(WRIST_CAMERA.name)
        kind = PartKind.PIPE if task.part_kind == "pipe" else PartKind.SUPPORT
        insert = None if c.insert is None else slotted_insert(c.insert.slots, c.insert.pitch_m)
        seg = self._charged(segment_content, frame, mem.T_world_box, model, kind, insert)
        res = self._charged(plan_grasps, seg)
        grasps = tuple(
            g
            for g in res.grasps
            if all(
                np.linalg.norm(g.T_world_grasp[:3, 3] - r) > self.p.skip_radius
                for r in mem.rejected
            )
        )
        if not grasps:
            why = res.detail or "every graspable part was rejected before"
            return StepResult(Outcome.NOTHING_LEFT, f"{task.container}: {why}")
        mem.grasps = grasps
        mem.parts = tuple(seg.segments[g.segment] for g in grasps)
        self._sense_field((PTSS_CAMERA.name, WRIST_CAMERA.name))
        return StepResult(Outcome.OK)

    def pick(self, robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
        """Pre-grasp (planned, to an arm configuration from which the straight approach and lift
        can be tracked), straight down, close, straight up — with the next-ranked grasp; a lift
        with no straight-line IK all the same lets go and backs out to the pre-grasp."""
        mem = self._memory(ms)
        if not mem.grasps:
            return StepResult(Outcome.FAILED, "no grasp to try")
        k = min(ms.used("grasp"), len(mem.grasps) - 1)
        g = mem.grasp = mem.grasps[k]
        part = mem.part = mem.parts[k]
        mem.hang = self._hang(g, part, task.part_kind if task is not None else "")
        self._gripper(g.opening, self.p.open_s)
        for raise_m in self.p.pregrasp_raises:  # higher on the same approach line
            T_pre = g.T_world_pregrasp.copy()
            T_pre[:3, 3] -= raise_m * g.T_world_grasp[:3, 2]
            why = self._move_arm(PoseGoal(T_pre, accept=self._straight_moves(g)))
            if not why.startswith("goal:"):
                break
        if why:
            return StepResult(Outcome.FAILED, f"to the pre-grasp: {why}")
        why = self._move_linear(g.T_world_grasp)
        if why:
            return StepResult(Outcome.FAILED, f"approach: {why}")
        self._gripper(0.0, self.p.close_s)
        why = self._move_linear(g.T_world_lift)
        if why:  # let go and back out the way it came, or the arm stays down in the box
            self._gripper(g.opening, self.p.open_s)
            back = self._move_linear(T_pre)
            back = f"; back to the pre-grasp: {back}" if back else ", backed out"
            return StepResult(Outcome.FAILED, f"lift: {why}{back}")
        return StepResult(Outcome.OK)

    def verify_grasp(
        self, robot: RobotInterface, task: PickTask | None, ms: MissionState
    ) -> StepResult:
        """The fingers hold something after the lift."""
        w = robot.gripper_state().width
        if w < self.p.min_held_width:
            self._gripper(self._open_width(), self.p.open_s)
            return StepResult(Outcome.FAILED, f"nothing in the gripper (opening {w * 1e3:.1f} mm)")
        return StepResult(Outcome.OK)

    def recognize(
        self, robot: RobotInterface, task: PickTask | None, ms: MissionState
    ) -> StepResult:
        """Show the held part to the PTSS (beside the arm, broad side towards the camera, then
        turned by ``show_turns_deg``); the views' averaged class probabilities must name the
        task's variant (a part that is not a support — the pipe — must come out unknown)."""
        assert task is not None
        mem = self._memory(ms)
        why = self._move_arm(PoseGoal(self._show_pose()), held=True)
        if why:
            return StepResult(Outcome.FAILED, f"to the show pose: {why}")
        T_wb = self.T_world_base()
        q_show = self._q()
        look_at(robot, fk_tip(self.model, q_show, T_wb)[:3, 3], T_wb)
        expected = task.part_kind if task.part_kind in self.recognizer.classes else UNKNOWN
        probs: list[F64] = []
        dists: list[float] = []
        shapes: list[NDArray[np.float32]] = []
        said: list[str] = []
        occluded = 0
        for turn in self.p.show_turns_deg:
            q = self._turned(q_show, np.radians(turn))
            why = self._move_arm(JointGoal(q), held=True) if turn else ""
            if why:
                said.append(f"{turn:+.0f}°: {why}")
                continue
            T_world_tcp = fk_tip(self.model, self._q(), T_wb)
            pred, blocked = self._unoccluded_view(robot, T_world_tcp, expected != UNKNOWN)
            if blocked > self.p.max_occluded and pred.label == UNKNOWN:
                said.append(f"{turn:+.0f}°: occluded ({blocked:.0%} of the window in front)")
                occluded += 1
                continue
            said.append(f"{turn:+.0f}°: {_summary(pred)}")
            if pred.crop.ok:
                probs.append(pred.probabilities)
                dists.append(pred.feature_distance)
            if pred.part_shape is not None and pred.part_shape.ok:
                shapes.append(pred.part_shape.vector())
            fused = (
                self.recognizer.label_of(
                    np.mean(probs, axis=0),
                    float(np.median(dists)),
                    np.median(shapes, axis=0) if shapes else None,
                )
                if probs
                else UNKNOWN
            )
            if fused == expected:
                return StepResult(Outcome.OK)
        views = "; ".join(said)
        if occluded == len(said):
            return StepResult(Outcome.FAILED, f"views {views}")
        if mem.grasp is not None:
            mem.rejected.append(mem.grasp.T_world_grasp[:3, 3].copy())
        return StepResult(Outcome.WRONG_VARIANT, f"views {views}: not {expected}")

    def _unoccluded_view(
        self, robot: RobotInterface, T_world_tcp: F64, support: bool
    ) -> tuple[VariantPrediction, float]:
        """The recognizer's answer for the latest PTSS frame without what lies in front of the
        part (:func:`without_occluders`) and the share of its crop window that did; taken
        again each second while that share is above ``max_occluded`` and the answer is
        unknown (the part itself may be hidden), for up to ``occlusion_wait_s``. Only for a
        ``support`` (under 0.2 m long: nothing of it lies :data:`OCCLUDER_M` in front of the
        TCP); a pipe hanging towards the camera would count as its own occluder, so for
        other parts the frame is taken as it is (share 0)."""
        if not support:
            frame = robot.rgbd(PTSS_CAMERA.name)
            return self._charged(self.recognizer.recognize, frame, T_world_tcp), 0.0
        waited = 0.0
        while True:
            frame = robot.rgbd(PTSS_CAMERA.name)
            clear = without_occluders(frame, tcp_pixel(frame, T_world_tcp)[1])
            pred = self._charged(self.recognizer.recognize, clear, T_world_tcp)
            blocked = occluded_share(frame, pred.crop)
            if (
                blocked <= self.p.max_occluded
                or pred.label != UNKNOWN
                or waited >= self.p.occlusion_wait_s
            ):
                return pred, blocked
            robot.wait(1.0)
            waited += 1.0

    def _turned(self, q: F64, turn: float) -> F64:
        """``q`` with joint 7 turned by ``turn`` rad, the other way round if that leaves the
        joint's range (clipped into it if both do)."""
        lo, hi = self.model.lower[6], self.model.upper[6]
        out = q.copy()
        out[6] = q[6] + turn if lo <= q[6] + turn <= hi else np.clip(q[6] - turn, lo, hi)
        return out

    def _show_pose(self) -> F64:
        """TCP pose (4, 4, world) where the PTSS sees the held part clear of the arm: at
        ``show_tcp_base`` in the base frame, pointing down, the fingers' closing axis (the
        part's broad side) facing the camera."""
        T_wb = self.T_world_base()
        p = (T_wb @ np.r_[self.p.show_tcp_base, 1.0])[:3]
        eye = self.robot.rgbd(PTSS_CAMERA.name).T_world_cam[:3, 3]
        y = np.r_[(eye - p)[:2], 0.0]
        y /= np.linalg.norm(y)
        z = np.array([0.0, 0.0, -1.0])
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = np.cross(y, z), y, z, p
        return T

    def place(self, robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
        """Carry the part upright over the compartment, lower it, release it, retreat."""
        assert task is not None
        mem = self._memory(ms)
        T_wb = self.T_world_base()
        T_world_slot = T_wb @ self.T_base_slots[task.kit_slot - 1]
        assert mem.grasp is not None
        z_release = T_world_slot[2, 3] + mem.hang + self.p.place_clearance
        # a pipe, longer than the compartment, is carried in over the rims
        sph = self._pipe_spheres_tip()
        over_rims = T_world_slot[2, 3] + KLT_FLOOR_BELOW_RIM + self.model.margin + RIM_CLEARANCE_M
        z_above = max(
            z_release + self.p.retreat,
            over_rims + float(np.max(sph[:, 2] + sph[:, 3], initial=-np.inf)),
        )
        why = ""
        for half_turns in (0, 1):  # the part's two orientations that fit the compartment
            T_goal = self._place_pose(T_world_slot, half_turns, z_above)
            why = self._move_arm(PoseGoal(T_goal), held=True)
            if why:
                why = f"to the kit: {why}"
                continue
            T_down = fk_tip(self.model, self._q(), T_wb)
            T_down[2, 3] = z_release
            why = self._move_linear(T_down)
            if not why:
                break
            why = f"lowering: {why}"
        if why:
            return StepResult(Outcome.FAILED, why)
        held = robot.gripper_state().width >= self.p.min_held_width  # else it slipped out
        self._gripper(self.p.release_width, self.p.open_s)
        T_up = T_down.copy()
        # up by ``retreat``, and high enough that the fingers are above all the check counts
        # (a pipe rests on the rims, above the floor the release height assumes)
        T_up[2, 3] = max(T_down[2, 3] + self.p.retreat, T_world_slot[2, 3] + LOOK_HEIGHT_M)
        why = self._move_linear(T_up)
        if why:  # the part is out of the gripper: a planned move up, not a second place
            why = self._move_arm(PoseGoal(T_up))
        if why:
            return StepResult(Outcome.FAILED, f"retreat: {why}")
        res = self._check_compartment(T_world_slot)
        if not held and res.outcome is Outcome.OK:
            return StepResult(Outcome.OK, "slipped out before the release, but in the compartment")
        return res

    def _check_compartment(self, T_world_slot: F64) -> StepResult:
        """Look into the compartment with the wrist camera after the release: a part is kitted
        only if it is seen there; an empty compartment means it was lost (pick again)."""
        self.robot.wait(0.2)
        pts = depth_points(self.robot, WRIST_CAMERA.name)
        z_tcp = fk_tip(self.model, self._q(), self.T_world_base())[2, 3] - T_world_slot[2, 3]
        view = self._charged(
            look_into_compartment, pts, T_world_slot, KLT_INNER, KLT_FLOOR_BELOW_RIM,
            z_tcp - FINGER_CLEARANCE_M,
        )  # fmt: skip
        if not view.in_view:
            return StepResult(Outcome.OK, f"placed, not verified: {view.seen} points in view")
        if not view.occupied:
            return StepResult(
                Outcome.PART_LOST,
                f"released, but the compartment looks empty ({view.content} points in it)",
            )
        return StepResult(Outcome.OK)

    def return_part(
        self, robot: RobotInterface, task: PickTask | None, ms: MissionState
    ) -> StepResult:
        """Put the held part back where it was taken from."""
        mem = self._memory(ms)
        if mem.grasp is None:
            return StepResult(Outcome.OK)
        g = mem.grasp
        why = self._move_arm(PoseGoal(g.T_world_lift), held=True)
        if why:
            return StepResult(Outcome.FAILED, f"back over the box: {why}")
        T_release = g.T_world_grasp.copy()
        T_release[2, 3] += self.p.place_clearance
        why = self._move_linear(T_release)
        if why:
            return StepResult(Outcome.FAILED, f"lowering: {why}")
        self._gripper(self._open_width(), self.p.open_s)
        why = self._move_linear(g.T_world_lift)
        return StepResult(Outcome.FAILED, f"retreat: {why}") if why else StepResult(Outcome.OK)

    def deliver(self, robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
        """Tuck the arm and drive the kit back to the start pose."""
        why = self._tuck()
        if why:
            return StepResult(Outcome.FAILED, f"tucking the arm: {why}")
        why = self._drive(self.start_pose, dock=False)
        return StepResult(Outcome.FAILED, why) if why else StepResult(Outcome.OK)

    # ------------------------------------------------------------------ geometry
    def _open_width(self) -> float:
        g = self.mem.grasp
        return g.opening if g is not None else 0.08

    def _place_pose(self, T_world_slot: F64, half_turns: int, z: float) -> F64:
        """TCP pose over the compartment for the held part: its orientation relative to the
        container at the grasp mapped onto the kit box, turned about the vertical so that the
        part's long horizontal axis (its segment's first principal axis) lies along the
        compartment's long side (x; a 165 mm support does not fit across the 162 mm), and by
        ``half_turns`` × 180° (its two ways round); the part's centroid over the compartment's
        centre, the TCP at height ``z``."""
        mem = self.mem
        assert mem.T_world_box is not None and mem.grasp is not None and mem.part is not None
        T_tcp = mem.grasp.T_world_grasp
        T_box_tcp = invert(mem.T_world_box) @ T_tcp
        a = mem.T_world_box[:3, :3].T @ mem.part.axes_world[:, 0]  # in the container frame
        turn = half_turns * np.pi - np.arctan2(a[1], a[0])
        T_slot_frame = T_world_slot.copy()
        T_slot_frame[:3, :3] = T_world_slot[:3, :3] @ rot_z(turn)
        T = T_slot_frame @ T_box_tcp
        to_centroid = T[:3, :3] @ (T_tcp[:3, :3].T @ (mem.part.centroid_world - T_tcp[:3, 3]))
        T[:3, 3] = np.r_[T_world_slot[:2, 3] - to_centroid[:2], z]
        return T
