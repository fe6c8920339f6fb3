"""A free-floating copy of the robot's gripper in a small test world: physics checks of grasps.

:meth:`FreeGripperWorld.build` assembles a table, one VDA KLT on it and its parts (engine supports
standing in a slotted insert, or a pile of engine pipes; builders of ``sim/parts.py``) and the
``gripper`` body subtree of the robot MJCF with its tendon ``gripper_width``, the finger coupling
and the ``gripper`` actuator (copied by ``MjsFrame.attach_body``, names unchanged). The gripper
body gets a free joint and is welded to a mocap body with a soft weld (``FreeGripperParams``), so
it follows commanded poses compliantly, like the stiff but not rigid arm, and contacts stay
bounded. Motions are straight Cartesian segments of the TCP at a limited speed; the fingers are
driven as on the robot: a position servo on the opening width whose force limit is the grip
force, its set-point ramped at the gripper's ``max_speed_mps``.

Grasp feedback (:func:`classify_grip`) uses only what the real gripper reports (width, force).
``holds(part)``, ``approach_obstacles`` and the ground-truth grasps (:func:`support_grasp`,
:func:`pipe_grasp`, :func:`pipe_grasp_candidates`) read the simulator's true part poses and
contacts: tests and benchmarks only.

Support grasp: the brief asks for fingers closing across the plate thickness near its top edge,
but the flange overhangs the plate's +y face over the whole plate length (``assets/parts/cad.py``),
so no top approach reaches that face. The ground-truth grasp instead closes across the top
section: one pad on the plate's back face (−y), the other on the flange's edge (+y); width =
plate thickness + flange length.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from enum import Enum

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.containers import SUPPORT_INSERT, ContainerModel, SlotInsert, klt
from kittingbot.assets.parts.cad import PIPE, SUPPORTS
from kittingbot.config import load_scenario
from kittingbot.config.robot import DEFAULT_ROBOT, load_robot
from kittingbot.core.errors import InputError, SimulationError
from kittingbot.core.records import GripperState
from kittingbot.core.rng import make_rng, spawn
from kittingbot.core.transforms import (
    R_to_quat,
    T_from_Rt,
    invert,
    quat_to_R,
    rotation_angle,
    se2_to_T,
)
from kittingbot.sim import parts as simparts

F64 = NDArray[np.float64]

TABLE_HEIGHT = 0.78
"""m, top of the test table (the showcase tables' height)."""
CONTAINER_MODEL = "RL-KLT 6147"
"""The KLT of the showcase's part containers."""


def showcase_insert(kind: str) -> SlotInsert:
    """The slot insert of the showcase container holding ``kind`` (slot count and pitch from the
    scenario, slot width and height of ``SUPPORT_INSERT``)."""
    sc = load_scenario("showcase")
    c = next(c for c in sc.containers if c.part.kind == kind)
    if c.insert is None:
        raise InputError(f"the showcase container of {kind} has no insert")
    return SlotInsert(
        slot_count=c.insert.slots,
        pitch=c.insert.pitch_m,
        slot_width=SUPPORT_INSERT.slot_width,
        height=SUPPORT_INSERT.height,
    )


PARK_HEIGHT = 0.25
"""m above the container rim where the gripper waits while the parts settle."""


@dataclass(frozen=True)
class FreeGripperParams:
    """How the free gripper is driven: a mocap weld plus an "arm" inertia on the gripper body.

    ``arm_mass`` (kg) and ``arm_inertia`` (kg·m², per axis; gravity compensated) ride on the
    gripper body: MuJoCo scales a weld's stiffness with the welded inertia, and with the
    gripper's own 1.2 kg / 0.002 kg·m² and the default ``solimp`` the weld is a ≈ 13 N·m/rad
    wrist that lets a support jam in its slot and underdamped (a 1 cm step overshoots 5 mm).
    With ``weld_solref`` 10 ms, damping ratio 1 and ``weld_solimp`` near 1 (defaults), measured:
    a 1 cm step settles to 1 mm in 35 ms with 0.3 mm overshoot; static stiffness ≈ 1.2·10⁴ N/m
    (10 N) and ≈ 8·10³ N·m/rad (1 N·m). That wrist is stiffer than the iiwa's (wrist servos kp
    165–400 N·m/rad in ``kmr_iiwa.xml``): the suite tests the fingers' grip, not arm compliance.
    ``timestep`` (s) of the test world (the robot's 2 ms); ``settle_time`` (s) held at the end
    of a motion segment. ``robot``: the robot description whose gripper is taken.
    """

    weld_solref: tuple[float, float] = (0.01, 1.0)
    weld_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)
    arm_mass: float = 2.0
    arm_inertia: float = 0.03
    timestep: float = 0.002
    settle_time: float = 0.1
    robot: str = DEFAULT_ROBOT


@dataclass(frozen=True)
class MoveResult:
    """Outcome of a straight TCP segment: tracking error at the end (m, rad) and its duration (s).

    ``reached`` when both errors are within the tolerances passed to ``move_tcp_to``; otherwise
    ``reason`` says which (e.g. blocked by a contact).
    """

    reached: bool
    position_error: float
    rotation_error: float
    duration: float
    reason: str


class GripStatus(Enum):
    """What the gripper's own feedback says about a grasp."""

    OPEN = "open"
    MOVING = "moving"
    HELD = "held"
    LOST = "lost"


@dataclass(frozen=True)
class GripFeedback:
    """A grip verdict from width (m) and force (N) alone; ``reason`` explains it."""

    status: GripStatus
    width: float
    force: float
    reason: str


GRIP_MIN_WIDTH = 0.003
"""m: fingers stopped wider than this have something between them (pads touch at 0)."""
GRIP_FORCE_RATIO = 0.8
"""A grasp holds while the measured force stays above this fraction of the commanded force."""
GRIP_STILL_SPEED = 0.005
"""m/s of width: slower than this the fingers have stopped."""


def classify_grip(
    state: GripperState, commanded_force: float, width_rate: float, target_width: float
) -> GripFeedback:
    """Grasp verdict from the gripper's feedback only (no simulator truth).

    ``state``: the reading; ``commanded_force`` (N) the grip force; ``width_rate`` (m/s) the
    recent rate of the width; ``target_width`` (m) the commanded opening. Open: the target is at
    or beyond the width (and is not a close command). Held: commanded to close, fingers still,
    width > ``GRIP_MIN_WIDTH`` and force ≥ ``GRIP_FORCE_RATIO`` × command. Lost: commanded to
    close but the width collapsed or the force dropped.
    """
    w, f = state.width, state.force
    if target_width >= w - 1e-4 and target_width > GRIP_MIN_WIDTH:
        return GripFeedback(GripStatus.OPEN, w, f, "fingers commanded open")
    if w <= GRIP_MIN_WIDTH:
        return GripFeedback(GripStatus.LOST, w, f, f"width {w * 1e3:.1f} mm: nothing between pads")
    if abs(width_rate) > GRIP_STILL_SPEED:
        return GripFeedback(GripStatus.MOVING, w, f, f"fingers moving {width_rate:.3f} m/s")
    if f < GRIP_FORCE_RATIO * commanded_force:
        return GripFeedback(
            GripStatus.LOST, w, f, f"force {f:.1f} N below {GRIP_FORCE_RATIO:.0%} of command"
        )
    return GripFeedback(GripStatus.HELD, w, f, "")


@dataclass(frozen=True)
class PartTruth:
    """A part in the test world: its body, its kind ("es1" | "es2" | "pipe") and its geom ids."""

    body: str
    kind: str
    geom_ids: tuple[int, ...]


def _new_spec(timestep: float) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = "free_gripper"
    # the twin's physics (the options the world runs with), so grasps are judged as in a mission
    simparts.apply_sim_options(spec, simparts.SimOptions(timestep=timestep))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    spec.worldbody.add_geom(
        name="table_top",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0, 0, TABLE_HEIGHT - 0.02],
        size=[0.4, 0.4, 0.02],
        rgba=[0.62, 0.47, 0.32, 1.0],
    )
    return spec


def _attach_gripper(spec: mujoco.MjSpec, T_world_gripper: F64, params: FreeGripperParams) -> None:
    description = load_robot(params.robot)
    robot = mujoco.MjSpec.from_file(str(description.model_path))
    gripper = spec.worldbody.add_frame().attach_body(robot.body(description.gripper.body))
    gripper.pos = T_world_gripper[:3, 3]
    gripper.quat = R_to_quat(T_world_gripper[:3, :3])
    gripper.add_freejoint(name="gripper_free")
    arm = gripper.add_body(name="arm_equivalent", gravcomp=1.0)
    arm.mass = params.arm_mass
    arm.inertia = [params.arm_inertia] * 3
    arm.explicitinertial = True
    target = spec.worldbody.add_body(
        name="gripper_target",
        mocap=True,
        pos=T_world_gripper[:3, 3],
        quat=R_to_quat(T_world_gripper[:3, :3]),
    )
    target.add_site(name="gripper_target", size=[0.005, 0, 0], group=4)
    spec.add_equality(
        name="gripper_weld",
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1="gripper_target",
        name2=description.gripper.body,
        solref=list(params.weld_solref),
        solimp=[*params.weld_solimp, 0.5, 2.0],
    )


class FreeGripperWorld:
    """A compiled test world with a free gripper; see the module docstring.

    ``parts`` lists the parts (ground truth); ``T_world_box`` (4, 4) the container frame;
    ``T_gripper_tcp`` (4, 4) the TCP in the gripper body frame.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        params: FreeGripperParams,
        parts: tuple[PartTruth, ...],
        T_world_box: F64,
        container: ContainerModel,
        pipes: tuple[simparts.PipeHandle, ...],
        settle_report: simparts.SettleResult,
    ) -> None:
        self.model, self.data, self.params = model, data, params
        self.parts, self.T_world_box, self.container = parts, T_world_box, container
        self.pipes, self.settle_report = pipes, settle_report
        robot = load_robot(params.robot)
        self.gripper = g = robot.gripper
        self._act = model.actuator(g.actuator).id
        self._finger_adr = [int(model.jnt_qposadr[model.joint(j).id]) for j in g.finger_joints]
        self._mocap = int(model.body_mocapid[model.body("gripper_target").id])
        self._gripper_body = model.body(g.body).id
        self._tcp = model.site(robot.arm.tip).id
        self._pads = (model.geom("finger_left_pad").id, model.geom("finger_right_pad").id)
        self.T_gripper_tcp = T_from_Rt(
            quat_to_R(model.site_quat[self._tcp]), model.site_pos[self._tcp].copy()
        )
        self.target_width = self._width()
        self.setpoint = self.target_width
        self.commanded_force = g.max_force_n
        self._width_rate = 0.0

    # ------------------------------------------------------------------ building
    @classmethod
    def build(
        cls,
        kind: str,
        seed: int,
        count: int | None = None,
        params: FreeGripperParams | None = None,
        container_yaw_max: float = np.deg2rad(3.0),
    ) -> FreeGripperWorld:
        """A table with one RL-KLT 6147 holding ``count`` parts of ``kind``, settled by physics.

        ``kind`` "es1" | "es2": supports standing in the showcase's insert for that kind (default:
        every slot filled; ``count`` parts in
        seeded slots, seeded lean, shift and yaw via :func:`sim.parts.support_slot_pose`);
        "pipe": ``count`` (default 3) pipes dropped into a seeded pile. The container yaw on the
        table is drawn in ±``container_yaw_max`` (rad). The gripper waits open, pointing down,
        ``PARK_HEIGHT`` above the rim centre.
        """
        params = params or FreeGripperParams()
        if kind not in (*SUPPORTS, PIPE.code):
            raise InputError(f"unknown part kind {kind!r}; known: es1, es2, pipe")
        rng_box, rng_parts = spawn(make_rng(seed), 2)
        box = klt(CONTAINER_MODEL)
        yaw = float(rng_box.uniform(-container_yaw_max, container_yaw_max))
        T_world_box = se2_to_T(0.0, 0.0, yaw, TABLE_HEIGHT + box.height)
        spec = _new_spec(params.timestep)
        T_world_tcp = T_world_box @ T_from_Rt(
            np.diag([1.0, -1.0, -1.0]), np.array([0, 0, PARK_HEIGHT])
        )
        gripper = load_robot(params.robot).gripper
        tcp_z = gripper.tcp_from_flange_m
        _attach_gripper(spec, T_world_tcp @ invert(_T_translate(0, 0, tcp_z)), params)
        pipes: list[simparts.PipeHandle] = []
        names: list[str] = []
        if kind == PIPE.code:
            n = 3 if count is None else count
            simparts.add_container(spec.worldbody, "pipes", box, T_world_box)
            for i in range(n):
                pipes.append(
                    simparts.add_pipe(
                        spec, f"part_pipe_{i}", T_world_box @ _T_translate(0, 0, 0.5 + 0.1 * i)
                    )
                )
            names = [p.body_name for p in pipes]
        else:
            insert = showcase_insert(kind)
            n = insert.slot_count if count is None else count
            if not 1 <= n <= insert.slot_count:
                raise InputError(f"support count must be in 1…{insert.slot_count}, got {n}")
            handle = simparts.add_container(spec.worldbody, kind, box, T_world_box, insert)
            slots = np.sort(rng_parts.choice(insert.slot_count, size=n, replace=False))
            for i, k in enumerate(slots):
                T = simparts.support_slot_pose(
                    handle.T_parent_slots[k], SUPPORTS[kind], insert, rng_parts
                )
                names.append(simparts.add_support(spec, kind, f"part_{kind}_{i}", T).body_name)
        with warnings.catch_warnings():  # names are kept as in the robot MJCF on purpose
            warnings.filterwarnings("ignore", message="Attaching a spec with an empty prefix")
            model = spec.compile()
        if pipes:
            simparts.set_pipe_dof_lengths(model, pipes)
        data = mujoco.MjData(model)
        data.ctrl[model.actuator(gripper.actuator).id] = gripper.stroke_m
        for j in gripper.finger_joints:
            data.qpos[model.jnt_qposadr[model.joint(j).id]] = gripper.stroke_m / 2
        mujoco.mj_forward(model, data)
        if pipes:
            simparts.pile_pipes(model, data, pipes, T_world_box, box, rng_parts)
        watched = [s for p in pipes for s in p.segments] if pipes else names
        report = simparts.settle(model, data, watched)
        data.time = 0.0
        parts = tuple(
            PartTruth(b, kind, tuple(_subtree_geoms(model, model.body(b).id))) for b in names
        )
        return cls(model, data, params, parts, T_world_box, box, tuple(pipes), report)

    # ------------------------------------------------------------------ stepping
    def step(self, seconds: float) -> None:
        """Advance by ``seconds`` (whole timesteps), slewing the finger set-point."""
        n = max(1, int(np.ceil(seconds / self.model.opt.timestep - 1e-9)))
        for _ in range(n):
            self._step_once()

    def _step_once(self) -> None:
        dt = self.model.opt.timestep
        w0 = self._width()
        max_step = self.gripper.max_speed_mps * dt
        self.setpoint += float(np.clip(self.target_width - self.setpoint, -max_step, max_step))
        self.data.ctrl[self._act] = self.setpoint
        mujoco.mj_step(self.model, self.data)
        if not np.all(np.isfinite(self.data.qpos)):
            raise SimulationError(f"the free-gripper world diverged at t = {self.data.time:.3f} s")
        rate = (self._width() - w0) / dt
        self._width_rate += (rate - self._width_rate) * min(1.0, dt / 0.02)  # 20 ms low-pass

    def _width(self) -> float:
        return float(sum(self.data.qpos[a] for a in self._finger_adr))

    # ------------------------------------------------------------------ motion
    def T_world_tcp(self) -> F64:
        """Actual TCP pose (4, 4) in world."""
        return T_from_Rt(
            self.data.site_xmat[self._tcp].reshape(3, 3).copy(),
            self.data.site_xpos[self._tcp].copy(),
        )

    def T_world_tcp_target(self) -> F64:
        """Commanded TCP pose (4, 4): the mocap target composed with ``T_gripper_tcp``."""
        T = T_from_Rt(
            quat_to_R(self.data.mocap_quat[self._mocap]), self.data.mocap_pos[self._mocap]
        )
        return T @ self.T_gripper_tcp

    def move_tcp_to(
        self,
        T_world_tcp: F64,
        speed: float = 0.1,
        angular_speed: float = 1.0,
        pos_tol: float = 0.003,
        rot_tol: float = 0.02,
    ) -> MoveResult:
        """Move the commanded TCP on a straight line (slerp in rotation) to ``T_world_tcp`` (4, 4).

        Speed limits ``speed`` (m/s) and ``angular_speed`` (rad/s) set the duration; the segment
        ends with ``params.settle_time`` of holding. Reached when the actual TCP is within
        ``pos_tol`` (m) and ``rot_tol`` (rad) of the goal.
        """
        T_goal = np.asarray(T_world_tcp, dtype=float)
        if (
            T_goal.shape != (4, 4)
            or not np.all(np.isfinite(T_goal))
            or speed <= 0
            or angular_speed <= 0
        ):
            raise SimulationError("move_tcp_to needs a finite (4, 4) pose and positive speeds")
        T_start = self.T_world_tcp_target()
        p0, p1 = T_start[:3, 3], T_goal[:3, 3]
        q0, q1 = R_to_quat(T_start[:3, :3]), R_to_quat(T_goal[:3, :3])
        angle = rotation_angle(T_start[:3, :3], T_goal[:3, :3])
        duration = max(float(np.linalg.norm(p1 - p0)) / speed, angle / angular_speed)
        dt = self.model.opt.timestep
        n = max(1, int(np.ceil(duration / dt)))
        T_tcp_gripper = invert(self.T_gripper_tcp)
        for k in range(1, n + 1):
            s = k / n
            T = T_from_Rt(quat_to_R(_slerp(q0, q1, s)), p0 + s * (p1 - p0)) @ T_tcp_gripper
            self.data.mocap_pos[self._mocap] = T[:3, 3]
            self.data.mocap_quat[self._mocap] = R_to_quat(T[:3, :3])
            self._step_once()
        self.step(self.params.settle_time)
        T_act = self.T_world_tcp()
        e_p = float(np.linalg.norm(T_act[:3, 3] - p1))
        e_r = rotation_angle(T_act[:3, :3], T_goal[:3, :3])
        ok = e_p <= pos_tol and e_r <= rot_tol
        reason = "" if ok else f"TCP off by {e_p * 1e3:.1f} mm, {np.rad2deg(e_r):.1f}° (blocked?)"
        return MoveResult(ok, e_p, e_r, n * dt + self.params.settle_time, reason)

    # ------------------------------------------------------------------ fingers
    def gripper_state(self) -> GripperState:
        """Finger opening (m) and grip force (N, ≥ 0), as the robot's ``gripper_state``."""
        width = self._width()
        force = float(abs(self.data.actuator_force[self._act]))
        closed = bool(self.target_width < width + 1e-4 and force > self.gripper.min_force_n)
        return GripperState(width, force, closed, float(self.data.time))

    def feedback(self) -> GripFeedback:
        """:func:`classify_grip` on the current reading."""
        return classify_grip(
            self.gripper_state(), self.commanded_force, self._width_rate, self.target_width
        )

    def close(self, force: float | None = None, timeout: float = 1.0) -> GripFeedback:
        """Close with grip ``force`` (N, within the gripper's range; default its largest) until
        the fingers stop.

        Returns the feedback once the fingers stand still (or after ``timeout`` s).
        """
        g = self.gripper
        force = g.max_force_n if force is None else force
        if not g.min_force_n <= force <= g.max_force_n:
            raise SimulationError(
                f"grip force {force} N is outside {g.min_force_n}–{g.max_force_n} N"
            )
        self.commanded_force = float(force)
        self.model.actuator_forcerange[self._act] = (-force, force)
        self.target_width = 0.0
        t0 = self.data.time
        self.step(0.05)
        while self.data.time - t0 < timeout:
            self.step(0.02)
            if abs(self._width_rate) < GRIP_STILL_SPEED and self.setpoint <= 0.0:
                break
        return self.feedback()

    def open(self, width: float | None = None, timeout: float = 1.0) -> GripperState:
        """Open to ``width`` (m, clipped to the stroke; default the full stroke) and wait until
        reached (or ``timeout``)."""
        stroke = self.gripper.stroke_m
        self.target_width = float(np.clip(stroke if width is None else width, 0.0, stroke))
        t0 = self.data.time
        while self.data.time - t0 < timeout:
            self.step(0.02)
            if abs(self._width() - self.target_width) < 5e-4:
                break
        return self.gripper_state()

    # ------------------------------------------------------------------ ground truth
    def part(self, body: str) -> PartTruth:
        """The part with body ``body``."""
        for p in self.parts:
            if p.body == body:
                return p
        raise KeyError(body)

    def T_world_body(self, body: str) -> F64:
        """True pose (4, 4) of a body (ground truth)."""
        b = self.model.body(body).id
        return T_from_Rt(self.data.xmat[b].reshape(3, 3).copy(), self.data.xpos[b].copy())

    def pad_contacts(self, part: PartTruth) -> tuple[bool, bool]:
        """Whether the left and right pads touch ``part`` now (ground truth)."""
        geoms = set(part.geom_ids)
        touch = [False, False]
        for c in self.data.contact[: self.data.ncon]:
            for i, pad in enumerate(self._pads):
                if (c.geom1 == pad and c.geom2 in geoms) or (c.geom2 == pad and c.geom1 in geoms):
                    touch[i] = True
        return touch[0], touch[1]

    def holds(self, part: PartTruth) -> bool:
        """Ground truth: both pads touch ``part``."""
        left, right = self.pad_contacts(part)
        return left and right

    def approach_obstacles(
        self, T_world_tcp: F64, width: float, distance: float, n: int = 6
    ) -> tuple[str, ...]:
        """Geoms the open gripper (fingers at ``width``, m) would touch at ``n`` poses on the
        last ``distance`` (m) of a straight approach to ``T_world_tcp`` (the part to grasp too).

        Ground truth: the gripper is placed kinematically (no stepping); the state is restored.
        """
        m, d = self.model, self.data
        free = m.joint("gripper_free")
        qa = int(m.jnt_qposadr[free.id])
        saved = d.qpos.copy(), d.qvel.copy()
        own = set(_subtree_geoms(m, self._gripper_body))
        hits: set[str] = set()
        T_tcp_gripper = invert(self.T_gripper_tcp)
        for k in range(n):
            T = T_world_tcp.copy()
            T[:3, 3] -= distance * k / max(n - 1, 1) * T_world_tcp[:3, 2]
            Tg = T @ T_tcp_gripper
            d.qpos[qa : qa + 3] = Tg[:3, 3]
            d.qpos[qa + 3 : qa + 7] = R_to_quat(Tg[:3, :3])
            for a in self._finger_adr:
                d.qpos[a] = width / 2
            mujoco.mj_forward(m, d)
            for c in d.contact[: d.ncon]:
                g1, g2 = int(c.geom1), int(c.geom2)
                if (g1 in own) == (g2 in own) or c.dist > 0:
                    continue
                hits.add(m.geom(g2 if g1 in own else g1).name)
        d.qpos[:], d.qvel[:] = saved
        mujoco.mj_forward(m, d)
        return tuple(sorted(hits))


def _T_translate(x: float, y: float, z: float) -> F64:
    return T_from_Rt(np.eye(3), np.array([x, y, z]))


def _slerp(q0: F64, q1: F64, s: float) -> F64:
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - s) * th) * q0 + np.sin(s * th) * q1) / np.sin(th)


def _subtree_geoms(model: mujoco.MjModel, root: int) -> list[int]:
    bodies = [b for b in range(model.nbody) if _is_descendant(model, b, root)]
    return [
        g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies and model.geom_contype[g]
    ]


def _is_descendant(model: mujoco.MjModel, b: int, root: int) -> bool:
    while b > 0:
        if b == root:
            return True
        b = int(model.body_parentid[b])
    return root == 0


# ---------------------------------------------------------------------------- true grasps
SUPPORT_GRASP_DEPTH = 0.012
"""m below the plate's top edge of the support grasp's TCP (pads span ±20 mm about it)."""
ES2_GRASP_OFFSET = 0.035
"""m along the plate length of the ES2 grasp, clear of the boss on the plate's back (±13 mm)."""
PIPE_GRASP_LIFT = 0.012
"""m above the hose axis of the pipe grasp's TCP: the pads (±20 mm about the TCP along the
approach) reach 8 mm below the axis, so they close across the hose's diameter while staying
9.5 mm above its underside, clear of a hose it lies on."""


PIPE_GRASP_SHIFTS: tuple[float, ...] = (0.0, -0.025, 0.025)
"""m along the hose: candidate grasps around each nominal site (the pads are 24 mm wide)."""


@dataclass(frozen=True)
class TrueGrasp:
    """A ground-truth grasp: ``T_world_tcp`` (4, 4; z = approach, y = closing direction), the
    expected ``width`` between the pads (m), a ``label`` and ``point_in_part`` (3,): the grasped
    point in the frame of ``body`` (the part body, or the pipe segment under the TCP)."""

    T_world_tcp: F64
    width: float
    label: str
    body: str
    point_in_part: F64


def support_grasp(world: FreeGripperWorld, part: PartTruth) -> TrueGrasp:
    """Top grasp of a standing support from its true pose, across the top section.

    TCP ``SUPPORT_GRASP_DEPTH`` below the plate's top edge, midway between the plate's back face
    and the flange edge (width = plate thickness + flange length), approach along the part's −z
    (it leans ≤ 5° in its slot), closing along its y. ES2 is grasped ``ES2_GRASP_OFFSET``
    off-centre, clear of its boss.
    """
    spec = SUPPORTS[part.kind]
    x = ES2_GRASP_OFFSET if part.kind == "es2" else 0.0
    p = np.array([x, spec.flange_length / 2, spec.plate_height - SUPPORT_GRASP_DEPTH])
    R_part_tcp = np.diag([-1.0, 1.0, -1.0])  # z down the part, y across the plate
    T = world.T_world_body(part.body) @ T_from_Rt(R_part_tcp, p)
    return TrueGrasp(T, spec.plate_thickness + spec.flange_length, "top", part.body, p)


def pipe_centerline(world: FreeGripperWorld, pipe: simparts.PipeHandle) -> F64:
    """True centre-line vertices (n_segments + 1, 3) of a pipe chain in world, first end first."""
    ends = []
    for seg in pipe.segments:
        g = world.model.body(seg).id
        gid = int(np.flatnonzero(world.model.geom_bodyid == g)[0])
        half = float(world.model.geom_size[gid, 1])
        c, axis = world.data.geom_xpos[gid], world.data.geom_xmat[gid].reshape(3, 3)[:, 2]
        ends.append((c - half * axis, c + half * axis))
    pts = [ends[0][0], ends[0][1]]
    if min(np.linalg.norm(ends[1][0] - ends[0][0]), np.linalg.norm(ends[1][1] - ends[0][0])) < min(
        np.linalg.norm(ends[1][0] - ends[0][1]), np.linalg.norm(ends[1][1] - ends[0][1])
    ):
        pts = pts[::-1]
    for a, b in ends[1:]:
        pts.append(b if np.linalg.norm(a - pts[-1]) < np.linalg.norm(b - pts[-1]) else a)
    return np.asarray(pts)


def pipe_grasp(
    world: FreeGripperWorld, pipe: simparts.PipeHandle, s: float, label: str
) -> TrueGrasp:
    """Top grasp across the hose at arc length ``s`` (m from the first end), from its true shape.

    Approach along world −z, closing horizontally across the local tangent; TCP
    ``PIPE_GRASP_LIFT`` above the centre line.
    """
    c = pipe_centerline(world, pipe)
    seg_len = np.linalg.norm(np.diff(c, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = float(np.clip(s * cum[-1] / pipe.pipe.length, 0.0, cum[-1] - 1e-9))
    k = int(np.searchsorted(cum, s, side="right") - 1)
    t = (c[k + 1] - c[k]) / seg_len[k]
    p = c[k] + (s - cum[k]) * t
    z = np.array([0.0, 0.0, -1.0])
    th = t - t[2] * np.array([0.0, 0.0, 1.0])
    if np.linalg.norm(th) < 1e-6:
        raise SimulationError(f"pipe {pipe.body_name} stands vertical at s = {s:.3f} m")
    y = np.cross(z, th / np.linalg.norm(th))
    R = np.column_stack([np.cross(y, z), y, z])
    T = T_from_Rt(R, p + PIPE_GRASP_LIFT * np.array([0.0, 0.0, 1.0]))
    seg = pipe.segments[k]
    point = invert(world.T_world_body(seg)) @ np.append(p, 1.0)
    return TrueGrasp(T, 2 * pipe.pipe.outer_radius, label, seg, point[:3])


def pipe_bend_arclengths(pipe: simparts.PipeHandle) -> tuple[float, float]:
    """Arc lengths (m) of the S's two widest bends: curvature ∝ sin(2πs/L) peaks at L/4, 3L/4."""
    L = pipe.pipe.length
    return (L / 4, 3 * L / 4)


def pipe_grasp_candidates(world: FreeGripperWorld, where: str) -> tuple[TrueGrasp, ...]:
    """Grasps at ``where`` ("middle": arc midpoint; "bend": both widest bends), each also
    shifted by ``PIPE_GRASP_SHIFTS`` along the hose, on every pipe, highest first (the paper
    picks the highest cylinder of the pile)."""
    if where not in ("middle", "bend"):
        raise InputError(f"pipe grasp location must be 'middle' or 'bend', got {where!r}")
    out = []
    for p in world.pipes:
        ss = (p.pipe.length / 2,) if where == "middle" else pipe_bend_arclengths(p)
        out += [pipe_grasp(world, p, s + ds, where) for s in ss for ds in PIPE_GRASP_SHIFTS]
    return tuple(sorted(out, key=lambda g: -g.T_world_tcp[2, 3]))


def pipe_of(world: FreeGripperWorld, body: str) -> simparts.PipeHandle:
    """The pipe chain that owns body ``body`` (its root or a segment)."""
    for p in world.pipes:
        if body == p.body_name or body in p.segments:
            return p
    raise KeyError(body)
