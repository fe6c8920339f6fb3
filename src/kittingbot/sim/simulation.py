"""The running twin: physics stepping at the control rate, controllers, workers and sensors.

:class:`Simulation` owns one ``MjData``. ``step(seconds)`` advances the explicit sim clock;
sensor reads (``rgbd``, ``laser_scans``, ``arm_state``, ``odometry``, ``gripper_state``) return what
the robot's sensors report (noisy when the scenario says so). Methods under "ground truth" are for
tests and benchmarks only.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import SimulationError
from kittingbot.core.records import (
    GripperState,
    JointState,
    JointTrajectory,
    LaserScan,
    Odometry,
    RGBDFrame,
)
from kittingbot.core.rng import make_rng, spawn
from kittingbot.core.transforms import T_from_Rt, invert, se2_to_T
from kittingbot.sensors import depth_noise, encoders, laser, odometry
from kittingbot.sim.cameras import (
    CameraRenderer,
    CleanImages,
    T_world_optical,
    camera_id,
    material_lut,
)
from kittingbot.sim.cameras import camera_info as _camera_info
from kittingbot.sim.controllers import ArmController, BaseController, PositionServos, check_finite
from kittingbot.sim.lasers import LaserCaster
from kittingbot.sim.workers import Workers
from kittingbot.sim.world import World

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Contact:
    """A contact between a robot geom and something else (ground truth, for metrics)."""

    robot_geom: str
    other_geom: str
    other_body: str
    distance: float


@dataclass(frozen=True)
class SimState:
    """A saved episode state: MuJoCo's full physics vector, the controllers' internal state and
    the grip force limit (N)."""

    physics: F64
    base_command: F64
    base_twist: F64
    arm: tuple[JointTrajectory | None, float, F64]
    gripper: tuple[F64, F64]
    ptu: tuple[F64, F64]
    grip_force: float


class Simulation:
    """One episode of the twin, seeded: same world, seed and commands → same sensor data."""

    def __init__(self, world: World, seed: int, noise: bool | None = None) -> None:
        self.world = world
        self.model = copy.copy(world.model)  # per-episode: commands may change force limits
        self.data = world.new_data()
        sc = world.scenario
        self.noise = sc.sensors.noise if noise is None else noise
        self.dt_control = sc.sim.timestep_s * sc.sim.steps_per_control
        self._substeps = sc.sim.steps_per_control
        if abs(self.model.opt.timestep - sc.sim.timestep_s) > 1e-12:
            self.model.opt.timestep = sc.sim.timestep_s
        rng_cam, rng_laser, rng_odom, rng_enc = spawn(make_rng(seed), 4)
        self._rng_cam, self._rng_laser = rng_cam, rng_laser
        robot = self.robot = world.robot
        self.cameras = {c.name: c for c in robot.cameras}
        self._camera_noise = {c.name: depth_noise.camera_model(c.noise) for c in robot.cameras}
        self.base = BaseController(self.model, robot.base)
        self.arm = ArmController(
            self.model, robot.arm.joint_names, robot.arm.actuators, robot.arm.max_speed
        )
        self.arm.hold(self.arm.position(self.data))
        g = robot.gripper
        self.gripper = PositionServos(
            self.model, (g.actuator,), np.array([g.max_speed_mps]), np.array([g.stroke_m])
        )
        ptu = robot.ptu.joints
        self.ptu = PositionServos(
            self.model, ptu, np.asarray(robot.ptu.max_speed_radps), self._qpos(ptu)
        )
        self.workers = Workers(self.model, list(world.workers), robot.base)
        self.workers.update(self.data, 0.0)
        self._gripper_act = self.model.actuator(g.actuator).id
        self._finger_adr = [self.model.jnt_qposadr[self.model.joint(j).id] for j in g.finger_joints]
        scanner = laser.laser_model(robot.lasers.model)
        self._laser_params = scanner if self.noise else laser.CLEAN_LASER
        self._lasers = [
            LaserCaster(self.model, s, laser.beam_angles(scanner), scanner.range_max_m)
            for s in robot.lasers.sites
        ]
        self._odom = odometry.OdometryModel(
            odometry.odometry_model(robot.base.odometry) if self.noise else odometry.CLEAN_ODOMETRY,
            rng_odom,
        )
        self._odom.reset(self.base.true_pose(self.data))
        self._last_odom = Odometry(self._odom.pose.copy(), np.zeros(3), 0.0)
        clean = encoders.CLEAN_ENCODER
        arm_enc = encoders.encoder_model(robot.arm.encoders) if self.noise else clean
        ptu_enc = encoders.encoder_model(robot.ptu.encoders) if self.noise else clean
        self._arm_enc = encoders.EncoderModel(robot.arm.joint_names, arm_enc, rng_enc)
        self._ptu_enc = encoders.EncoderModel(ptu, ptu_enc, rng_enc)
        self._renderer: CameraRenderer | None = None
        self._material_lut = material_lut(self.model)
        self._robot_geoms = self._robot_geom_mask()

    # ------------------------------------------------------------------ time
    @property
    def time(self) -> float:
        """Sim clock in s."""
        return float(self.data.time)

    def step(self, seconds: float) -> None:
        """Advance the sim by ``seconds`` (rounded up to whole control periods)."""
        if not np.isfinite(seconds) or seconds < 0:
            raise SimulationError(f"cannot step by {seconds} s")
        n = int(np.ceil(seconds / self.dt_control - 1e-9))
        for _ in range(n):
            self._control_tick()

    def _control_tick(self) -> None:
        d = self.data
        t = float(d.time)
        self.base.update(d, self.dt_control)
        self.arm.update(d, t)
        self.gripper.update(d, self.dt_control)
        self.ptu.update(d, self.dt_control)
        self.workers.update(d, t)
        mujoco.mj_step(self.model, d, nstep=self._substeps)
        if not np.all(np.isfinite(d.qpos)):
            raise SimulationError(f"the simulation diverged at t = {d.time:.3f} s")
        self._last_odom = self._odom.update(self.base.twist.copy(), self.dt_control)

    def set_grip_force(self, force: float) -> None:
        """Limit the gripper's servo force to ``force`` N (the commanded grip force)."""
        check_finite("grip force", force)
        self.model.actuator_forcerange[self._gripper_act] = (-force, force)

    # ------------------------------------------------------------------ sensors
    def camera_info(self, camera: str):
        """Intrinsics of a camera."""
        return _camera_info(self.model, camera)

    def render_clean(self, camera: str, segmentation: bool = False) -> CleanImages:
        """Noise-free colour/depth (and geom ids) of a camera at the current state."""
        if self._renderer is None:
            self._renderer = CameraRenderer(self.model)
        return self._renderer.render(self.data, camera, segmentation)

    def rgbd(self, camera: str) -> RGBDFrame:
        """The camera's frame now, through its noise model; ``T_world_cam`` is the camera's true
        pose (:class:`~kittingbot.execution.sim_robot.SimRobot` replaces it by the robot's own
        estimate)."""
        if camera not in self.cameras:
            known = ", ".join(self.cameras)
            raise SimulationError(f"unknown camera '{camera}' (known: {known})")
        clean = self.render_clean(camera, segmentation=self.noise)
        info = self.camera_info(camera)
        color, depth = clean.color, clean.depth
        if self.noise:
            assert clean.object_id is not None
            material = self._material_lut[clean.object_id + 1]
            color, depth = depth_noise.corrupt_rgbd(
                color, depth, info, self._rng_cam, self._camera_noise[camera], material
            )
        T = T_world_optical(self.data, camera_id(self.model, camera))
        return RGBDFrame(color, depth, info, T, self.time, camera)

    def laser_scans(self) -> list[LaserScan]:
        """One scan per scanner at the current state."""
        scans = []
        reflectivity = np.asarray(self._laser_params.reflectivity_by_material)
        for caster in self._lasers:
            ranges, geom = caster.cast(self.model, self.data)
            rho = reflectivity[self._material_lut[geom + 1]]
            scans.append(
                laser.corrupt_scan(
                    ranges,
                    self._rng_laser,
                    self._laser_params,
                    caster.T_base_laser(self.data),
                    self.time,
                    rho,
                    caster.site,
                )
            )
        return scans

    def arm_state(self) -> JointState:
        """Arm encoders."""
        return self._arm_enc.read(
            self.arm.position(self.data), self.time, self.arm.velocity(self.data)
        )

    def ptu_state(self) -> JointState:
        """Pan-tilt encoders."""
        ptu = self.robot.ptu.joints
        return self._ptu_enc.read(self._qpos(ptu), self.time, self._qvel(ptu))

    def odometry(self) -> Odometry:
        """Wheel odometry (drifts when noise is on)."""
        return self._last_odom

    def gripper_state(self) -> GripperState:
        """Finger opening (m) and grip force (N, ≥ 0)."""
        width = float(sum(self.data.qpos[a] for a in self._finger_adr))
        force = float(abs(self.gripper.force(self.data)[0]))
        closed = bool(
            self.gripper.target[0] < width + 1e-4 and force > self.robot.gripper.min_force_n
        )
        return GripperState(width, force, closed, self.time)

    # ------------------------------------------------------------------ ground truth
    def true_base_pose(self) -> F64:
        """True planar base pose (x, y, yaw) — tests and benchmarks only."""
        return self.base.true_pose(self.data)

    def T_world_base(self) -> F64:
        """True base pose (4, 4) — tests and benchmarks only."""
        return se2_to_T(*self.true_base_pose())

    def body_pose(self, body: str) -> F64:
        """True pose (4, 4) of a body — tests and benchmarks only."""
        b = self.model.body(body)
        return T_from_Rt(self.data.xmat[b.id].reshape(3, 3), self.data.xpos[b.id])

    def site_pose(self, site: str) -> F64:
        """True pose (4, 4) of a site — tests and benchmarks only."""
        s = self.model.site(site)
        return T_from_Rt(self.data.site_xmat[s.id].reshape(3, 3), self.data.site_xpos[s.id])

    def T_world_camera(self, camera: str) -> F64:
        """True pose (4, 4) of a camera's optical frame — tests and benchmarks only (the robot's
        own estimate is ``rgbd(camera).T_world_cam``)."""
        return T_world_optical(self.data, camera_id(self.model, camera))

    def T_base_site(self, site: str) -> F64:
        """Pose (4, 4) of a site in the base frame (what the robot's kinematics know)."""
        return invert(self.T_world_base()) @ self.site_pose(site)

    def teleport_joints(self, joints: tuple[str, ...], values: F64) -> None:
        """Set joint positions directly (zero velocity) and recompute kinematics — tests and
        benchmarks only (e.g. placing the base at a pose); controllers hold the new pose."""
        for name, value in zip(joints, np.asarray(values, dtype=float), strict=True):
            j = self.model.joint(name)
            self.data.qpos[self.model.jnt_qposadr[j.id]] = value
            self.data.qvel[self.model.jnt_dofadr[j.id]] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self.arm.hold(self.arm.position(self.data))
        self.ptu.target = self.ptu.setpoint = self._qpos(self.robot.ptu.joints)

    def move_mocap(self, body: str, pos: F64, quat: F64 | None = None) -> None:
        """Place a mocap body (a worker, an obstacle) — tests and benchmarks only."""
        mid = self.model.body_mocapid[self.model.body(body).id]
        if mid < 0:
            raise SimulationError(f"body '{body}' is not a mocap body")
        self.data.mocap_pos[mid] = pos
        if quat is not None:
            self.data.mocap_quat[mid] = quat
        mujoco.mj_forward(self.model, self.data)

    def robot_contacts(self) -> list[Contact]:
        """Contacts between the robot and anything that is not the robot — ground truth."""
        out = []
        d, m = self.data, self.model
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = self._robot_geoms[g1], self._robot_geoms[g2]
            if r1 == r2:
                continue
            rg, og = (g1, g2) if r1 else (g2, g1)
            out.append(
                Contact(
                    m.geom(rg).name, m.geom(og).name, m.body(m.geom_bodyid[og]).name, float(c.dist)
                )
            )
        return out

    # ------------------------------------------------------------------ state
    def save_state(self) -> SimState:
        """Physics and controller state, for :meth:`restore_state` (sensor models run on)."""
        sig = mujoco.mjtState.mjSTATE_FULLPHYSICS
        physics = np.empty(mujoco.mj_stateSize(self.model, sig))
        mujoco.mj_getState(self.model, self.data, physics, sig)
        return SimState(
            physics,
            self.base.command.copy(),
            self.base.twist.copy(),
            self.arm.snapshot(),
            (self.gripper.target.copy(), self.gripper.setpoint.copy()),
            (self.ptu.target.copy(), self.ptu.setpoint.copy()),
            float(self.model.actuator_forcerange[self._gripper_act, 1]),
        )

    def restore_state(self, state: SimState) -> None:
        """Restore a state saved by :meth:`save_state`."""
        mujoco.mj_setState(
            self.model, self.data, state.physics, mujoco.mjtState.mjSTATE_FULLPHYSICS
        )
        mujoco.mj_forward(self.model, self.data)
        self.base.command, self.base.twist = state.base_command.copy(), state.base_twist.copy()
        self.arm.restore(state.arm)
        self.gripper.target, self.gripper.setpoint = (a.copy() for a in state.gripper)
        self.ptu.target, self.ptu.setpoint = (a.copy() for a in state.ptu)
        self.set_grip_force(state.grip_force)

    # ------------------------------------------------------------------ helpers
    def _qpos(self, joints: tuple[str, ...]) -> F64:
        return np.array(
            [self.data.qpos[self.model.jnt_qposadr[self.model.joint(j).id]] for j in joints]
        )

    def _qvel(self, joints: tuple[str, ...]) -> F64:
        return np.array(
            [self.data.qvel[self.model.jnt_dofadr[self.model.joint(j).id]] for j in joints]
        )

    def _robot_geom_mask(self) -> NDArray[np.bool_]:
        m = self.model
        base = m.body("base").id
        root = m.body_rootid
        return np.array([root[m.geom_bodyid[g]] == root[base] for g in range(m.ngeom)])

    def close(self) -> None:
        """Free the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
