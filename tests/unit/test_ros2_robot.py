"""Ros2Robot against a small fake KMR iiwa node on ROS 2 (loopback only: localhost discovery, a
domain of this test's own): the arm follows the trajectory sent to its controller topic, the base
integrates /cmd_vel into /odom, a scanner publishes a known wall, the gripper and the pan-tilt
unit go where they are told."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy not installed (pip install 'kittingbot[ros2]')")

from kittingbot.config.robot import load_robot
from kittingbot.core.errors import SimulationError
from kittingbot.core.records import CameraInfo, JointState, JointTrajectory, Odometry
from kittingbot.core.transforms import rot_z
from kittingbot.io import ros_msgs as rm
from kittingbot.io.ros2_robot import Ros2Robot, Ros2RobotConfig

ROBOT = load_robot()
ARM_JOINTS = ROBOT.arm.joint_names
FINGER_JOINTS = ROBOT.gripper.finger_joints
PTU_JOINTS = ROBOT.ptu.joints
DOMAIN = 150 + os.getpid() % 60
WALL_M = 2.0
INFO = CameraInfo(64, 48, 50.0, 50.0, 31.5, 23.5)


class FakeRobot:
    """The drivers' side: joint trajectory controller (samples the received trajectory at
    100 Hz), base (integrates the commanded twist), one scanner facing a wall ``WALL_M`` ahead,
    gripper and PTU (at their targets), a camera (a fixed frame)."""

    def __init__(self) -> None:
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry as OdomMsg
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import CameraInfo as InfoMsg
        from sensor_msgs.msg import CompressedImage, Image, LaserScan
        from sensor_msgs.msg import JointState as JsMsg
        from trajectory_msgs.msg import JointTrajectory as TrajMsg

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN)
        self.node = rclpy.create_node("fake_kmr_iiwa", context=self.ctx)
        n = self.node
        self.traj: JointTrajectory | None = None
        self.t0 = 0.0
        self.q = np.zeros(7)
        self.pose = np.zeros(3)
        self.twist = np.zeros(3)
        self.fingers = np.zeros(2)
        self.force = 0.0
        self.ptu = np.zeros(2)
        self.t_last = time.monotonic()

        def decode(typ: str):
            return lambda data: rm.TYPESTORE.deserialize_cdr(data, typ)

        def on_traj(data: bytes) -> None:
            self.traj = rm.joint_trajectory_from_msg(
                decode("trajectory_msgs/msg/JointTrajectory")(data)
            )
            self.t0 = time.monotonic()

        def on_twist(data: bytes) -> None:
            self.twist = rm.twist_of(decode("geometry_msgs/msg/Twist")(data))

        def on_point(target: str):
            def cb(data: bytes) -> None:
                m = decode("trajectory_msgs/msg/JointTrajectory")(data)
                q = np.asarray(m.points[0].positions, np.float64)
                if target == "gripper":
                    self.fingers = q
                    self.force = float(m.points[0].effort[0]) if len(m.points[0].effort) else 0
                else:
                    self.ptu = q

            return cb

        n.create_subscription(TrajMsg, "/lbr/joint_trajectory_controller/joint_trajectory",
                              on_traj, 10, raw=True)  # fmt: skip
        n.create_subscription(Twist, "/cmd_vel", on_twist, 10, raw=True)
        n.create_subscription(TrajMsg, "/gripper/command", on_point("gripper"), 10, raw=True)
        n.create_subscription(TrajMsg, "/ptu/command", on_point("ptu"), 10, raw=True)
        self.pubs = {
            "/lbr/joint_states": n.create_publisher(JsMsg, "/lbr/joint_states", 10),
            "/gripper/joint_states": n.create_publisher(JsMsg, "/gripper/joint_states", 10),
            "/ptu/joint_states": n.create_publisher(JsMsg, "/ptu/joint_states", 10),
            "/odom": n.create_publisher(OdomMsg, "/odom", 10),
            "/scan/front_left": n.create_publisher(LaserScan, "/scan/front_left", 10),
            "/cam/color/image_raw/compressed": n.create_publisher(
                CompressedImage, "/cam/color/image_raw/compressed", 10
            ),
            "/cam/depth/image_raw": n.create_publisher(Image, "/cam/depth/image_raw", 10),
            "/cam/color/camera_info": n.create_publisher(InfoMsg, "/cam/color/camera_info", 10),
        }
        n.create_timer(0.01, self.tick)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.ctx.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                return

    def send(self, topic: str, msg) -> None:  # type: ignore[no-untyped-def]
        self.pubs[topic].publish(bytes(rm.TYPESTORE.serialize_cdr(msg, msg.__msgtype__)))

    def tick(self) -> None:
        t = time.monotonic()
        if self.traj is not None:
            self.q = self.traj.sample(t - self.t0)[0]
        c, s = np.cos(self.pose[2]), np.sin(self.pose[2])
        v, dt, self.t_last = self.twist, t - self.t_last, t
        self.pose = self.pose + dt * np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
        stamp = self.node.get_clock().now().nanoseconds * 1e-9
        self.send(
            "/lbr/joint_states",
            rm.joint_state_msg(JointState(ARM_JOINTS, self.q, np.zeros(7), stamp)),
        )
        self.send(
            "/gripper/joint_states",
            rm.joint_state_msg(
                JointState(FINGER_JOINTS, self.fingers, np.zeros(2), stamp),
                effort=np.full(2, self.force),
            ),
        )
        self.send(
            "/ptu/joint_states",
            rm.joint_state_msg(JointState(PTU_JOINTS, self.ptu, np.zeros(2), stamp)),
        )
        self.send("/odom", rm.odometry_msg(Odometry(self.pose, v, stamp), "odom", "base_link"))
        angles = np.linspace(-0.5, 0.5, 11)
        ranges = (WALL_M / np.cos(angles)).astype(np.float32)
        ranges[0] = np.inf  # no return
        scan = rm.laser_scan_msg(
            rm_scan(ranges, float(angles[0]), float(angles[1] - angles[0]), stamp), "laser", 0.08
        )
        self.send("/scan/front_left", scan)
        color = np.full((48, 64, 3), 120, np.uint8)
        depth = np.full((48, 64), 1.25, np.float32)
        depth[0, 0] = np.nan
        self.send("/cam/color/image_raw/compressed", rm.color_jpeg_msg(color, stamp, "cam", 95))
        self.send("/cam/depth/image_raw", rm.depth_image_msg(depth, stamp, "cam"))
        self.send("/cam/color/camera_info", rm.camera_info_msg(INFO, stamp, "cam"))  # fmt: skip

    def close(self) -> None:
        self.ctx.try_shutdown()
        self.thread.join(timeout=2.0)


def rm_scan(ranges, angle_min, inc, stamp):  # type: ignore[no-untyped-def]
    from kittingbot.core.records import LaserScan

    return LaserScan(ranges, angle_min, inc, 0.05, 30.0, np.eye(4), stamp, "front_left")


@pytest.fixture(scope="module")
def robots():
    before = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # loopback only
    fake = FakeRobot()
    T_base_laser = np.eye(4)
    T_base_laser[:3, :3] = rot_z(0.3)
    T_base_laser[:3, 3] = (0.5, 0.3, 0.2)
    cfg = Ros2RobotConfig(lasers={"laser_front_left": T_base_laser}, cameras=("cam",))
    robot = Ros2Robot(cfg, domain_id=DOMAIN)
    yield robot, fake
    robot.close()
    fake.close()
    if before is None:
        del os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    else:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = before


def test_the_arm_follows_a_trajectory_through_the_controller_topic(robots) -> None:
    robot, _ = robots
    q0 = robot.arm_state().position
    goal = np.array([0.3, -0.2, 0.1, 0.5, -0.1, 0.2, 0.4])
    times = np.linspace(0.0, 1.0, 11)
    s = (3 * (times / 1.0) ** 2 - 2 * (times / 1.0) ** 3)[:, None]
    ds = (6 * times - 6 * times**2)[:, None]
    traj = JointTrajectory(ARM_JOINTS, times, q0 + s * (goal - q0), ds * (goal - q0))
    robot.follow_arm_trajectory(traj)
    assert not robot.arm_trajectory_done()
    t0 = robot.now()
    while not robot.arm_trajectory_done() and robot.now() - t0 < 5.0:
        robot.wait(0.05)
    assert robot.now() - t0 >= 0.9  # not before the trajectory's end
    np.testing.assert_allclose(robot.arm_state().position, goal, atol=0.02)
    with pytest.raises(SimulationError, match="speed"):
        robot.follow_arm_trajectory(JointTrajectory(ARM_JOINTS, times, traj.positions,
                                                    traj.velocities * 50))  # fmt: skip
    robot.hold_arm(np.zeros(7))
    t0 = robot.now()
    while not robot.arm_trajectory_done() and robot.now() - t0 < 10.0:
        robot.wait(0.05)
    np.testing.assert_allclose(robot.arm_state().position, 0.0, atol=0.02)


def test_the_base_drives_on_cmd_vel_and_reads_odometry_and_scans(robots) -> None:
    robot, _ = robots
    p0 = robot.odometry().pose
    robot.command_base_velocity(np.array([0.2, 0.0, 0.0]))
    robot.wait(1.0)
    robot.command_base_velocity(np.zeros(3))
    robot.wait(0.2)
    moved = robot.odometry().pose - p0
    assert 0.15 < moved[0] < 0.25 and abs(moved[1]) < 0.01
    (scan,) = robot.laser_scans()
    assert scan.name == "laser_front_left" and np.isnan(scan.ranges[0])
    np.testing.assert_allclose(scan.T_base_laser[:3, 3], (0.5, 0.3, 0.2))
    # the wall 2 m ahead of the scanner, seen in the base frame through its mount
    pts = scan.points_base()
    ahead = (pts - (0.5, 0.3)) @ rot_z(0.3)[:2, :2]
    np.testing.assert_allclose(ahead[:, 0], WALL_M, atol=1e-5)


def test_gripper_ptu_and_camera(robots) -> None:
    robot, _ = robots
    robot.command_gripper(0.06, 30.0)
    robot.point_ptu(0.4, 0.3)
    robot.wait(0.3)
    g = robot.gripper_state()
    assert g.width == pytest.approx(0.06) and g.force == pytest.approx(30.0)
    assert not g.commanded_closed
    np.testing.assert_allclose(robot.ptu_state().position, (0.4, 0.3))
    frame = robot.rgbd("cam")
    assert frame.info == INFO and np.isnan(frame.depth[0, 0])
    assert frame.depth[5, 5] == pytest.approx(1.25) and abs(int(frame.color[5, 5, 0]) - 120) <= 2
    with pytest.raises(SimulationError, match="grip force"):
        robot.command_gripper(0.0, 500.0)
