"""The robot over ROS 2: a :class:`~kittingbot.execution.interface.RobotInterface` that speaks the
topics of a KMR iiwa's ROS 2 drivers — for the arm the LBR FRI ROS 2 stack's joint trajectory
controller (``trajectory_msgs/JointTrajectory`` on its ``joint_trajectory`` topic) and
``/lbr/joint_states``; for the base ``/cmd_vel``, ``/odom`` and the laser scans — and, for the
gripper, the pan-tilt unit and the cameras, the topics that the mission recorder writes
(``docs/ros2.md``), so that a bag of a recorded mission and a robot look alike.

rclpy is optional (``pip install kittingbot[ros2]``: the ROS 2 Kilted wheels ``ros-rclpy`` with
Fast DDS); it is imported when a :class:`Ros2Robot` is made. Messages cross as CDR bytes and are
converted by :mod:`kittingbot.io.ros_msgs`, as for bags. The trajectory controller's
``FollowJointTrajectory`` action needs ``control_msgs``, which has no wheel on PyPI: the arm is
commanded through the controller's topic and an arm trajectory counts as done when its duration
has passed and the joint states reached its last point.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.robot import RobotDescription, load_robot
from kittingbot.core.errors import SimulationError
from kittingbot.core.records import (
    GripperState,
    JointState,
    JointTrajectory,
    LaserScan,
    Odometry,
    RGBDFrame,
)
from kittingbot.io import ros_msgs as rm
from kittingbot.io.mission_recorder import (
    TOPIC_ARM_STATES,
    TOPIC_ARM_TRAJECTORY,
    TOPIC_CMD_VEL,
    TOPIC_GRIPPER_COMMAND,
    TOPIC_GRIPPER_STATES,
    TOPIC_ODOM,
    TOPIC_PTU_COMMAND,
    TOPIC_PTU_STATES,
    camera_topics,
    scan_topic,
)

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Ros2RobotConfig:
    """Topics and settings of :class:`Ros2Robot`.

    ``robot``: the robot's description (joint names, speed and force limits; default the
    default robot's). ``lasers``: scanner name → its mounting pose ``T_base_laser`` (4, 4)
    (topics ``/scan/<name>``). ``cameras``: the RGB-D cameras (topics of
    :func:`~kittingbot.io.mission_recorder.camera_topics`). ``goal_tolerance`` rad: how near the
    last point the arm must be for its trajectory to be done; ``settle_s``: how long after the
    trajectory's end that may take before it counts as done anyway. ``reading_timeout_s``: how
    long a reading waits for its first message. ``hold_speed`` of the joint limits for
    :meth:`Ros2Robot.hold_arm`.
    """

    robot: RobotDescription = field(default_factory=load_robot)
    lasers: Mapping[str, F64] = field(default_factory=dict)
    cameras: tuple[str, ...] = ()
    arm_trajectory_topic: str = TOPIC_ARM_TRAJECTORY
    arm_states_topic: str = TOPIC_ARM_STATES
    goal_tolerance: float = 0.02
    settle_s: float = 2.0
    reading_timeout_s: float = 5.0
    hold_speed: float = 0.2
    laser_period_s: float = 0.08


class Ros2Robot:
    """A RobotInterface on ROS 2 (see the module docstring); its node spins in a thread of its
    own. ``camera_pose(camera)`` gives ``T_world_cam`` of a camera's frame (e.g. from TF and a
    localizer); without it frames are in the camera's optical frame (identity)."""

    def __init__(
        self,
        config: Ros2RobotConfig | None = None,
        node_name: str = "kittingbot",
        camera_pose: Callable[[str], F64] | None = None,
        domain_id: int | None = None,
    ) -> None:
        try:
            import rclpy
            from geometry_msgs.msg import Twist
            from nav_msgs.msg import Odometry as OdometryMsg
            from rclpy.executors import SingleThreadedExecutor
            from sensor_msgs.msg import CameraInfo, CompressedImage, Image
            from sensor_msgs.msg import JointState as JointStateMsg
            from sensor_msgs.msg import LaserScan as LaserScanMsg
            from trajectory_msgs.msg import JointTrajectory as TrajectoryMsg
        except ImportError as e:
            raise SimulationError(
                f"Ros2Robot needs rclpy and the ROS 2 message packages ({e}); "
                "install them with: pip install 'kittingbot[ros2]'"
            ) from None
        self.config = cfg = config or Ros2RobotConfig()
        self.camera_pose = camera_pose
        self._rclpy = rclpy
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=domain_id)
        self.node = rclpy.create_node(node_name, context=self._context)
        self._lock = threading.Lock()
        self._latest: dict[str, bytes] = {}
        self._arrived = threading.Condition(self._lock)
        raw_types = {
            cfg.arm_states_topic: (JointStateMsg, "sensor_msgs/msg/JointState"),
            TOPIC_GRIPPER_STATES: (JointStateMsg, "sensor_msgs/msg/JointState"),
            TOPIC_PTU_STATES: (JointStateMsg, "sensor_msgs/msg/JointState"),
            TOPIC_ODOM: (OdometryMsg, "nav_msgs/msg/Odometry"),
        }
        for name in cfg.lasers:
            raw_types[scan_topic(name)] = (LaserScanMsg, "sensor_msgs/msg/LaserScan")
        for cam in cfg.cameras:
            color, depth, info = camera_topics(cam)
            raw_types[color] = (CompressedImage, "sensor_msgs/msg/CompressedImage")
            raw_types[depth] = (Image, "sensor_msgs/msg/Image")
            raw_types[info] = (CameraInfo, "sensor_msgs/msg/CameraInfo")
        self._types = {topic: name for topic, (_, name) in raw_types.items()}
        for topic, (cls, _) in raw_types.items():
            self.node.create_subscription(cls, topic, self._keeper(topic), 10, raw=True)
        self._pub = {
            cfg.arm_trajectory_topic: self.node.create_publisher(
                TrajectoryMsg, cfg.arm_trajectory_topic, 10
            ),
            TOPIC_GRIPPER_COMMAND: self.node.create_publisher(
                TrajectoryMsg, TOPIC_GRIPPER_COMMAND, 10
            ),
            TOPIC_PTU_COMMAND: self.node.create_publisher(TrajectoryMsg, TOPIC_PTU_COMMAND, 10),
            TOPIC_CMD_VEL: self.node.create_publisher(Twist, TOPIC_CMD_VEL, 10),
        }
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._spinner = threading.Thread(target=self._spin, daemon=True)
        self._spinner.start()
        self._goal: F64 | None = None
        self._t_end = -np.inf
        self._gripper_closed = False

    # ------------------------------------------------------------------------------ plumbing
    def _spin(self) -> None:
        while self._context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:  # the context was shut down while spinning
                if self._context.ok():
                    raise
                return

    def _keeper(self, topic: str) -> Callable[[bytes], None]:
        def keep(data: bytes) -> None:
            with self._arrived:
                self._latest[topic] = data
                self._arrived.notify_all()

        return keep

    def _read(self, topic: str) -> rm.Msg:
        """The latest message of ``topic`` (waits up to ``reading_timeout_s`` for a first)."""
        deadline = time.monotonic() + self.config.reading_timeout_s
        with self._arrived:
            while topic not in self._latest:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise SimulationError(
                        f"no message on {topic} within {self.config.reading_timeout_s:.0f} s"
                    )
                self._arrived.wait(left)
            data = self._latest[topic]
        return rm.TYPESTORE.deserialize_cdr(data, self._types[topic])

    def _publish(self, topic: str, msg: rm.Msg) -> None:
        self._pub[topic].publish(bytes(rm.TYPESTORE.serialize_cdr(msg, msg.__msgtype__)))

    def close(self) -> None:
        """Stop the node."""
        if self._context.ok():
            self._context.try_shutdown()
        self._spinner.join(timeout=2.0)
        self.node.destroy_node()

    # ----------------------------------------------------------------------------- the clock
    def now(self) -> float:
        """The node's ROS clock in s (the ``/clock`` of a simulator with ``use_sim_time``)."""
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` of ROS time pass (the drivers keep running)."""
        t_end = self.now() + max(seconds, 0.0)
        while self.now() < t_end:
            time.sleep(min(0.005, max(t_end - self.now(), 0.0)))

    # ------------------------------------------------------------------------------- sensors
    def rgbd(self, camera: str) -> RGBDFrame:
        """The latest colour, depth and camera info of ``camera``."""
        if camera not in self.config.cameras:
            raise SimulationError(f"camera {camera!r} is not configured ({self.config.cameras})")
        color_t, depth_t, info_t = camera_topics(camera)
        color_msg = self._read(color_t)
        color = rm.color_from_msg(color_msg, color_t)
        depth = rm.depth_from_msg(self._read(depth_t), depth_t)
        info = rm.camera_info_from_msg(self._read(info_t))
        T = np.eye(4) if self.camera_pose is None else self.camera_pose(camera)
        return RGBDFrame(color, depth, info, T, rm.seconds(color_msg.header.stamp), camera)

    def laser_scans(self) -> list[LaserScan]:
        """The latest scan of every configured scanner."""
        out = []
        for name, T_base_laser in self.config.lasers.items():
            m = self._read(scan_topic(name))
            r = np.asarray(m.ranges, np.float32).copy()
            r[~np.isfinite(r) | (r < m.range_min) | (r > m.range_max)] = np.nan
            out.append(
                LaserScan(r, float(m.angle_min), float(m.angle_increment), float(m.range_min),
                          float(m.range_max), np.asarray(T_base_laser, np.float64),
                          rm.seconds(m.header.stamp), name)
            )  # fmt: skip
        return out

    def _joints(self, topic: str, names: tuple[str, ...]) -> JointState:
        js = rm.joint_state_from_msg(self._read(topic))
        missing = set(names) - set(js.names)
        if missing:
            raise SimulationError(f"{topic} lacks the joints {sorted(missing)}")
        idx = [js.names.index(n) for n in names]
        return JointState(names, js.position[idx], js.velocity[idx], js.stamp)

    def arm_state(self) -> JointState:
        """The arm's joint states, in ``arm_joints`` order."""
        return self._joints(self.config.arm_states_topic, self.config.robot.arm.joint_names)

    def odometry(self) -> Odometry:
        """The base's odometry."""
        return rm.odometry_from_msg(self._read(TOPIC_ODOM))

    def gripper_state(self) -> GripperState:
        """Opening (the fingers' positions added) and grip force (their mean effort)."""
        msg = self._read(TOPIC_GRIPPER_STATES)
        js = self._joints(TOPIC_GRIPPER_STATES, self.config.robot.gripper.finger_joints)
        effort = np.asarray(msg.effort, np.float64)
        force = float(np.mean(np.abs(effort))) if effort.size else 0.0
        return GripperState(float(np.sum(js.position)), force, self._gripper_closed, js.stamp)

    def ptu_state(self) -> JointState:
        """Pan-tilt joint states."""
        return self._joints(TOPIC_PTU_STATES, self.config.robot.ptu.joints)

    # ------------------------------------------------------------------------------ commands
    def command_base_velocity(self, twist_base: F64) -> None:
        """Body twist (vx, vy m/s, wz rad/s) on ``/cmd_vel``."""
        self._publish(TOPIC_CMD_VEL, rm.twist_msg(np.asarray(twist_base, np.float64)))

    def follow_arm_trajectory(self, trajectory: JointTrajectory) -> None:
        """Send ``trajectory`` to the joint trajectory controller, to start now; SimulationError
        if it is not finite, names other joints or exceeds the joint speeds."""
        cfg = self.config
        if trajectory.joint_names != cfg.robot.arm.joint_names:
            raise SimulationError(f"trajectory joints {trajectory.joint_names} are not "
                                  f"{cfg.robot.arm.joint_names}")  # fmt: skip
        if not (np.all(np.isfinite(trajectory.positions))
                and np.all(np.isfinite(trajectory.velocities))):  # fmt: skip
            raise SimulationError("the trajectory is not finite")
        over = np.abs(trajectory.velocities) > cfg.robot.arm.max_speed * (1 + 1e-6)
        if np.any(over):
            raise SimulationError("the trajectory exceeds the joint speed limits")
        t = self.now()
        self._publish(cfg.arm_trajectory_topic, rm.joint_trajectory_msg(trajectory, t))
        self._goal = trajectory.positions[-1].copy()
        self._t_end = t + trajectory.duration

    def hold_arm(self, q: F64) -> None:
        """Move to ``q`` (rad) at ``hold_speed`` of the joint limits and stay there."""
        cfg = self.config
        q = np.asarray(q, np.float64)
        here = self.arm_state().position
        speed = cfg.robot.arm.max_speed * cfg.hold_speed
        dt = max(float(np.max(np.abs(q - here) / speed)), 0.1)
        z = np.zeros((2, q.shape[0]))
        traj = JointTrajectory(
            cfg.robot.arm.joint_names, np.array([0.0, dt]), np.stack([here, q]), z
        )
        self.follow_arm_trajectory(traj)

    def arm_trajectory_done(self) -> bool:
        """True when the last trajectory's duration has passed and the arm is at its last point
        (or ``settle_s`` more have passed)."""
        now = self.now()
        if self._goal is None or now >= self._t_end + self.config.settle_s:
            return True
        if now < self._t_end:
            return False
        err = np.abs(self.arm_state().position - self._goal)
        return bool(np.max(err) <= self.config.goal_tolerance)

    def command_gripper(self, width: float, force: float | None = None) -> None:
        """Both fingers to half of ``width`` m each, at most ``force`` N (default the gripper's
        largest)."""
        g = self.config.robot.gripper
        force = g.max_force_n if force is None else force
        if not g.min_force_n <= force <= g.max_force_n:
            raise SimulationError(
                f"grip force {force} N is outside {g.min_force_n}–{g.max_force_n} N"
            )
        self._gripper_closed = width <= 0.0
        half = np.full(len(g.finger_joints), width / 2.0)
        self._point(TOPIC_GRIPPER_COMMAND, g.finger_joints, half, force)

    def point_ptu(self, pan: float, tilt: float) -> None:
        """Pan-tilt targets (rad)."""
        self._point(TOPIC_PTU_COMMAND, self.config.robot.ptu.joints, np.array([pan, tilt]))

    def _point(self, topic: str, names: tuple[str, ...], q: F64, effort: float = 0.0) -> None:
        z = np.zeros((1, len(names)))
        msg = rm.joint_trajectory_msg(JointTrajectory(names, np.zeros(1), q[None], z), self.now())
        if effort:
            msg.points[0].effort = np.full(len(names), effort)
        self._publish(topic, msg)


def description_lasers(robot: RobotDescription) -> dict[str, F64]:
    """A robot's scanners and their mounting poses on the base, from its description."""
    from kittingbot.io.urdf import description_tree

    poses = description_tree(robot).link_poses({})
    return {name: poses[name] for name in robot.lasers.sites}
