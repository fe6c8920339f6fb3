"""Low-level controllers of the twin, run at the control rate between physics substeps.

They stand in for the robot's own drives: the base follows body-frame velocity commands within
speed and acceleration limits; the arm tracks a :class:`JointTrajectory` through its position
servos (with velocity feed-forward); the gripper and the pan-tilt unit go to commanded positions.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.config.robot import BaseSpec
from kittingbot.core.errors import SimulationError
from kittingbot.core.records import JointTrajectory

F64 = NDArray[np.float64]


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names: tuple[str, ...]) -> NDArray[np.int64]:
    ids = [mujoco.mj_name2id(model, kind, n) for n in names]
    missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
    if missing:
        raise SimulationError(f"the model lacks {kind.name[6:].lower()}(s) {', '.join(missing)}")
    return np.asarray(ids, dtype=np.int64)


def check_finite(name: str, value: F64 | float) -> None:
    """Raise :class:`SimulationError` for a NaN or infinite command."""
    if not np.all(np.isfinite(value)):
        raise SimulationError(f"{name} command is not finite: {value}")


class BaseController:
    """Body-frame velocity commands (vx, vy, wz) → world-frame joint velocity servos of the
    base's planar joints (its description's), within its speed and acceleration limits."""

    def __init__(self, model: mujoco.MjModel, base: BaseSpec) -> None:
        self.base = base
        self._act = _ids(model, mujoco.mjtObj.mjOBJ_ACTUATOR, base.actuators)
        jnt = _ids(model, mujoco.mjtObj.mjOBJ_JOINT, base.joints)
        self._qadr = model.jnt_qposadr[jnt]
        self.command = np.zeros(3)
        self.twist = np.zeros(3)  # current ramped body-frame twist

    def set_command(self, twist_base: F64) -> None:
        """Target body twist (vx, vy in m/s, wz in rad/s); clipped to the speed limits."""
        twist = np.asarray(twist_base, dtype=float).reshape(3)
        check_finite("base velocity", twist)
        v = twist[:2]
        speed = float(np.linalg.norm(v))
        if speed > self.base.max_speed_mps:
            v = v * (self.base.max_speed_mps / speed)
        wz = float(np.clip(twist[2], -self.base.max_yaw_rate_radps, self.base.max_yaw_rate_radps))
        self.command = np.array([v[0], v[1], wz])

    def update(self, data: mujoco.MjData, dt: float) -> None:
        """Ramp toward the command within the acceleration limits and write the servo targets."""
        dv = self.command[:2] - self.twist[:2]
        n = float(np.linalg.norm(dv))
        step = self.base.max_accel_mps2 * dt
        self.twist[:2] += dv if n <= step else dv * (step / n)
        dw = self.command[2] - self.twist[2]
        self.twist[2] += float(
            np.clip(dw, -self.base.max_yaw_accel_radps2 * dt, self.base.max_yaw_accel_radps2 * dt)
        )
        yaw = float(data.qpos[self._qadr[2]])
        c, s = np.cos(yaw), np.sin(yaw)
        vx, vy, wz = self.twist
        data.ctrl[self._act] = (c * vx - s * vy, s * vx + c * vy, wz)

    def true_pose(self, data: mujoco.MjData) -> F64:
        """Ground-truth planar pose (x, y, yaw) — for the odometry model, tests and benchmarks."""
        return np.asarray(data.qpos[self._qadr], dtype=float).copy()


class ArmController:
    """Tracks a joint trajectory with position servos plus velocity feed-forward.

    MuJoCo's position servo applies ``kp (ctrl − q) − kv q̇``; commanding
    ``ctrl = q_d + (kv / kp) q̇_d`` turns that into the PD law ``kp (q_d − q) + kv (q̇_d − q̇)``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        joints: tuple[str, ...],
        actuators: tuple[str, ...],
        max_speed: F64,
    ) -> None:
        self.joints = joints
        jnt = _ids(model, mujoco.mjtObj.mjOBJ_JOINT, joints)
        self._act = _ids(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuators)
        self._qadr = model.jnt_qposadr[jnt]
        self._vadr = model.jnt_dofadr[jnt]
        self._lower = model.jnt_range[jnt, 0].copy()
        self._upper = model.jnt_range[jnt, 1].copy()
        kp = model.actuator_gainprm[self._act, 0]
        kv = -model.actuator_biasprm[self._act, 2]
        self._lead = kv / kp
        self.max_speed = np.asarray(max_speed, dtype=float)
        self._traj: JointTrajectory | None = None
        self._t0 = 0.0
        self._hold = np.zeros(len(joints))

    def reset(self, data: mujoco.MjData) -> None:
        """Hold the current configuration."""
        self._traj = None
        self._hold = self.position(data)

    def snapshot(self) -> tuple[JointTrajectory | None, float, F64]:
        """Internal state (trajectory, its start time, hold target) for save/restore."""
        return self._traj, self._t0, self._hold.copy()

    def restore(self, state: tuple[JointTrajectory | None, float, F64]) -> None:
        """Restore what :meth:`snapshot` returned."""
        self._traj, self._t0, hold = state
        self._hold = hold.copy()

    def position(self, data: mujoco.MjData) -> F64:
        """Measured joint positions (n,) in rad (true values; sensors add encoder noise)."""
        return np.asarray(data.qpos[self._qadr], dtype=float).copy()

    def velocity(self, data: mujoco.MjData) -> F64:
        """Measured joint velocities (n,) in rad/s."""
        return np.asarray(data.qvel[self._vadr], dtype=float).copy()

    def follow(self, traj: JointTrajectory, now: float) -> None:
        """Start tracking ``traj`` at time ``now`` (s); refuses NaN, limits or speed violations."""
        if traj.joint_names != self.joints:
            raise SimulationError(f"trajectory joints {traj.joint_names} are not {self.joints}")
        check_finite("arm trajectory", traj.positions)
        check_finite("arm trajectory", traj.velocities)
        if np.any(traj.positions < self._lower - 1e-6) or np.any(
            traj.positions > self._upper + 1e-6
        ):
            raise SimulationError("arm trajectory leaves the joint ranges")
        if np.any(np.abs(traj.velocities) > self.max_speed * 1.001 + 1e-9):
            raise SimulationError("arm trajectory exceeds the joint speed limits")
        self._traj, self._t0 = traj, now

    def hold(self, q: F64) -> None:
        """Servo to a fixed configuration ``q`` (n,) rad (no trajectory)."""
        q = np.asarray(q, dtype=float)
        check_finite("arm position", q)
        self._traj, self._hold = None, np.clip(q, self._lower, self._upper)

    @property
    def busy(self) -> bool:
        """True while a trajectory is being tracked (until its last knot time)."""
        return self._traj is not None

    def done(self, now: float) -> bool:
        """True once the current trajectory's duration has elapsed (or none is active)."""
        return self._traj is None or now - self._t0 >= self._traj.duration

    def update(self, data: mujoco.MjData, now: float) -> None:
        """Write the servo targets for time ``now`` (s)."""
        if self._traj is None:
            data.ctrl[self._act] = self._hold
            return
        q, qd = self._traj.sample(now - self._t0)
        data.ctrl[self._act] = q + self._lead * qd
        if now - self._t0 >= self._traj.duration:
            self._hold, self._traj = q, None


class PositionServos:
    """Named position actuators driven to commanded targets (gripper width, pan-tilt angles).

    The written set-point moves toward the target at most ``max_rate`` (units/s) per actuator,
    as the real drives do (e.g. the gripper's finger speed).
    """

    def __init__(
        self, model: mujoco.MjModel, actuators: tuple[str, ...], max_rate: F64, initial: F64
    ) -> None:
        self._act = _ids(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuators)
        self._lo = model.actuator_ctrlrange[self._act, 0].copy()
        self._hi = model.actuator_ctrlrange[self._act, 1].copy()
        self.names = actuators
        self.max_rate = np.broadcast_to(np.asarray(max_rate, dtype=float), (len(actuators),))
        self.target = np.clip(np.asarray(initial, dtype=float), self._lo, self._hi)
        self.setpoint = self.target.copy()

    def set_target(self, values: F64) -> None:
        """Targets (n,) in the actuators' units, clipped to their control ranges."""
        v = np.asarray(values, dtype=float).reshape(len(self.names))
        check_finite(f"{'/'.join(self.names)}", v)
        self.target = np.clip(v, self._lo, self._hi)

    def update(self, data: mujoco.MjData, dt: float) -> None:
        """Slew the set-points toward the targets and write them."""
        step = self.max_rate * dt
        self.setpoint += np.clip(self.target - self.setpoint, -step, step)
        data.ctrl[self._act] = self.setpoint

    def force(self, data: mujoco.MjData) -> F64:
        """Actuator forces (n,) in N or N·m."""
        return np.asarray(data.actuator_force[self._act], dtype=float).copy()
