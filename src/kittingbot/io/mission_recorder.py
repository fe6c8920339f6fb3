"""A mission as a ROS 2 bag (MCAP) for Foxglove and ``ros2 bag``: every sensor reading and command
that passes through :class:`RecordingRobot`, the mission's events (the recorder is an
:class:`~kittingbot.core.events.EventSink`), the map, the robot description and its TF tree.

Topics and frames are listed in ``docs/ros2.md``. Colour images are JPEG
``CompressedImage``\\ s, depth images ``16UC1`` in mm (0 = no return), the MCAP chunks zstd
compressed. Log times are the robot's clock when the reading was taken (s of simulated time
from 0); header stamps are the sensors' own.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from kittingbot.config import Scenario
from kittingbot.config.robot import RobotDescription, load_robot
from kittingbot.core.events import (
    BasePathPlanned,
    ContainersDetected,
    ContentSegmented,
    Event,
    EventSink,
    StateEntered,
)
from kittingbot.core.records import (
    GripperState,
    JointState,
    JointTrajectory,
    LaserScan,
    Odometry,
    RGBDFrame,
)
from kittingbot.core.transforms import invert, se2_to_T
from kittingbot.execution.interface import RobotInterface
from kittingbot.io import ros_msgs as rm
from kittingbot.io.bag_writer import BagWriter
from kittingbot.io.urdf import OPTICAL_SUFFIX, RobotTree, description_tree, write_urdf
from kittingbot.mission.fsm import MissionState, State
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import Skill, StepResult
from kittingbot.navigation import build_scenario_map

F64 = NDArray[np.float64]

MAP_FRAME = "map"
ODOM_FRAME = "odom"
TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_DESCRIPTION = "/robot_description"
TOPIC_MAP = "/map"
TOPIC_PLAN = "/plan"
TOPIC_ODOM = "/odom"
TOPIC_CMD_VEL = "/cmd_vel"
TOPIC_ARM_STATES = "/lbr/joint_states"
TOPIC_ARM_TRAJECTORY = "/lbr/joint_trajectory_controller/joint_trajectory"
TOPIC_GRIPPER_STATES = "/gripper/joint_states"
TOPIC_GRIPPER_COMMAND = "/gripper/command"
TOPIC_PTU_STATES = "/ptu/joint_states"
TOPIC_PTU_COMMAND = "/ptu/command"
TOPIC_STATE = "/mission/state"
TOPIC_CONTAINERS = "/markers/containers"
TOPIC_SEGMENTS = "/markers/segments"
TOPIC_GRASPS = "/markers/grasps"
TOPIC_ARM_PATH = "/markers/arm_trajectory"


def camera_topics(camera: str) -> tuple[str, str, str]:
    """Colour (``CompressedImage``), depth (``Image``) and camera info topics of a camera:
    ``/<name>/color/image_raw/compressed``, ``/<name>/depth/image_raw``,
    ``/<name>/color/camera_info`` with ``<name>`` the camera's name without ``_rgbd``."""
    ns = "/" + camera.removesuffix("_rgbd")
    return (f"{ns}/color/image_raw/compressed", f"{ns}/depth/image_raw", f"{ns}/color/camera_info")


def scan_topic(scanner: str) -> str:
    """``/scan/<name>`` of a laser scanner ``laser_<name>``."""
    return "/scan/" + scanner.removeprefix("laser_")


MapGrid = tuple[NDArray[np.int8], float, tuple[float, float]]
"""An occupancy grid: data (h, w) int8 (−1 unknown, 0..100 %), resolution m, origin x, y m."""

_PALETTE = (
    (0.90, 0.10, 0.10, 0.9), (0.10, 0.60, 0.90, 0.9), (0.95, 0.75, 0.10, 0.9),
    (0.30, 0.80, 0.30, 0.9), (0.70, 0.30, 0.90, 0.9), (0.95, 0.45, 0.10, 0.9),
)  # fmt: skip


class MissionRecorder:
    """Writes one mission's bag to the new folder ``path`` (``path/<name>.mcap``).

    ``robot``: the robot's description; its tree (:func:`~kittingbot.io.urdf.description_tree`)
    gives the fixed joints for ``/tf_static`` and the moving ones for ``/tf`` with each joint
    reading; ``clock``: the robot's clock (s), the log time of every message;
    ``jpeg_quality`` of the colour images. The robot description (:meth:`set_description`) is
    published on ``/robot_description``.
    """

    def __init__(
        self,
        path: Path,
        robot: RobotDescription,
        clock: Callable[[], float],
        jpeg_quality: int = 90,
        storage: str = "mcap",
    ) -> None:
        self.robot = robot
        self.tree = tree = description_tree(robot)
        self.bag = BagWriter(path, storage)
        self.clock = clock
        self.jpeg_quality = jpeg_quality
        self._joints = {j.name: j for j in tree.joints}
        self._mimics: dict[str, list[str]] = {}
        for j in tree.joints:
            if j.mimic:
                self._mimics.setdefault(j.mimic, []).append(j.name)
        self._urdf = ""
        self._started = False
        self._closed = False

    def set_description(self, urdf: str) -> None:
        """The URDF to publish on ``/robot_description`` (before :meth:`start`)."""
        self._urdf = urdf

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return dict(self.bag.counts)

    def _write(self, topic: str, msg: rm.Msg, latched: bool = False) -> None:
        if not self._started:
            self.start()
        self.bag.write(topic, msg, self.clock(), latched)

    def start(
        self, map_grid: tuple[NDArray[np.int8], float, tuple[float, float]] | None = None
    ) -> None:
        """Write what holds for the whole mission: the static transforms, the robot description
        and the map (``data`` (h, w) int8, resolution m, origin x, y m), if given."""
        self._started = True
        t = self.clock()
        static = [
            rm.transform_stamped(t, j.parent, j.child, j.T_parent_child)
            for j in self.tree.joints
            if j.kind == "fixed"
        ]
        self.bag.write(TOPIC_TF_STATIC, rm.tf_message(static), t, latched=True)
        if self._urdf:
            self.bag.write(TOPIC_DESCRIPTION, rm.string_msg(self._urdf), t, latched=True)
        if map_grid is not None:
            data, res, origin = map_grid
            self.bag.write(
                TOPIC_MAP, rm.occupancy_grid_msg(data, res, origin, t, MAP_FRAME), t, latched=True
            )

    # ------------------------------------------------------------------------ sensor readings
    def camera(self, frame: RGBDFrame, T_base_cam: F64 | None = None) -> None:
        """A camera frame: colour, depth and intrinsics; for the PTSS with ``T_base_cam`` (its
        pose on the base, from the robot's kinematics) also the pan-tilt transforms."""
        color_t, depth_t, info_t = camera_topics(frame.camera)
        optical = frame.camera + OPTICAL_SUFFIX
        self._write(
            color_t, rm.color_jpeg_msg(frame.color, frame.stamp, optical, self.jpeg_quality)
        )
        self._write(depth_t, rm.depth_image_msg(frame.depth, frame.stamp, optical))
        self._write(info_t, rm.camera_info_msg(frame.info, frame.stamp, optical))
        scene = self.robot.scene_camera.name
        if frame.camera == scene and T_base_cam is not None:
            joints = self.robot.ptu.joints
            pan, tilt = ptu_angles(self.tree, joints, scene, T_base_cam)
            self._tf(dict(zip(joints, (pan, tilt), strict=True)), frame.stamp)

    def scans(self, scans: Sequence[LaserScan], period: float) -> None:
        """One scan of each scanner (``period`` s between scans)."""
        for s in scans:
            self._write(scan_topic(s.name), rm.laser_scan_msg(s, s.name, period))

    def joints(self, topic: str, js: JointState) -> None:
        """A joint reading and the transforms of the links it moves."""
        self._write(topic, rm.joint_state_msg(js))
        self._tf(dict(zip(js.names, js.position, strict=True)), js.stamp)

    def gripper(self, g: GripperState, finger_joints: tuple[str, str]) -> None:
        """The gripper's reading as its two fingers' joint state (half the opening each)."""
        half = np.full(2, g.width / 2.0)
        js = JointState(finger_joints, half, np.zeros(2), g.stamp)
        self._write(TOPIC_GRIPPER_STATES, rm.joint_state_msg(js, effort=np.full(2, g.force)))
        self._tf(dict(zip(finger_joints, half, strict=True)), g.stamp)

    def odometry(self, odom: Odometry, pose_estimate: F64 | None) -> None:
        """Wheel odometry (``odom → base_link``) and, given the base pose estimate (x, y, yaw in
        the map), the localization's correction ``map → odom``."""
        self._write(TOPIC_ODOM, rm.odometry_msg(odom, ODOM_FRAME, self.tree.root))
        T_odom_base = se2_to_T(*odom.pose)
        tfs = [rm.transform_stamped(odom.stamp, ODOM_FRAME, self.tree.root, T_odom_base)]
        if pose_estimate is not None:
            T_map_odom = se2_to_T(*pose_estimate) @ invert(T_odom_base)
            tfs.append(rm.transform_stamped(odom.stamp, MAP_FRAME, ODOM_FRAME, T_map_odom))
        self._write(TOPIC_TF, rm.tf_message(tfs))

    def _tf(self, q: dict[str, float], stamp: float) -> None:
        names = [n for n in q if n in self._joints]
        names += [m for n in list(names) for m in self._mimics.get(n, [])]
        if not names:
            return
        tfs = [
            rm.transform_stamped(
                stamp, self._joints[n].parent, self._joints[n].child,
                self.tree.joint_transform(self._joints[n], q),
            )
            for n in names
        ]  # fmt: skip
        self._write(TOPIC_TF, rm.tf_message(tfs))

    # ------------------------------------------------------------------------------ commands
    def base_command(self, twist_base: F64) -> None:
        """A base velocity command."""
        self._write(TOPIC_CMD_VEL, rm.twist_msg(twist_base))

    def arm_command(self, traj: JointTrajectory) -> None:
        """An arm trajectory sent to the controller, and its TCP path as a marker (base frame)."""
        t, tip = self.clock(), self.robot.arm.tip
        self._write(TOPIC_ARM_TRAJECTORY, rm.joint_trajectory_msg(traj, t))
        tcp = np.array(
            [
                self.tree.link_poses(dict(zip(traj.joint_names, q, strict=True)))[tip][:3, 3]
                for q in traj.positions
            ]
        )
        root = self.tree.root
        markers = [rm.delete_all_marker(t, root, "arm_trajectory")]
        markers.append(
            rm.marker(t, root, "arm_trajectory", 0, "LINE_STRIP", np.eye(4), (0.01, 0.0, 0.0),
                      (1.0, 0.42, 0.04, 1.0), tcp)
        )  # fmt: skip
        self._write(TOPIC_ARM_PATH, rm.marker_array(markers))

    def point_command(
        self, topic: str, names: tuple[str, ...], q: F64, effort: float = 0.0
    ) -> None:
        """A one-point joint target (PTU angles, finger positions, an arm hold)."""
        z = np.zeros((1, len(names)))
        traj = JointTrajectory(names, np.zeros(1), np.asarray(q, np.float64)[None], z)
        msg = rm.joint_trajectory_msg(traj, self.clock())
        if effort:
            msg.points[0].effort = np.full(len(names), effort)
        self._write(topic, msg)

    # -------------------------------------------------------------------------------- events
    def emit(self, event: Event) -> None:
        """A mission event as markers, a path or a state message."""
        if isinstance(event, ContainersDetected):
            self._write(TOPIC_CONTAINERS, _container_markers(event))
        elif isinstance(event, ContentSegmented):
            self._write(TOPIC_SEGMENTS, _segment_markers(event))
            self._write(TOPIC_GRASPS, _grasp_markers(event))
        elif isinstance(event, BasePathPlanned):
            self._write(TOPIC_PLAN, rm.path_msg(event.poses_world, event.stamp, MAP_FRAME))
        elif isinstance(event, StateEntered):
            text = json.dumps(
                {"stamp": round(event.stamp, 6), "state": event.state, "task": event.task,
                 "outcome": event.outcome, "detail": event.detail}
            )  # fmt: skip
            self._write(TOPIC_STATE, rm.string_msg(text))

    @property
    def closed(self) -> bool:
        """True once the bag is finished."""
        return self._closed

    def close(self) -> Path:
        """Finish the bag (once); the path of its storage file."""
        if not self._closed:
            if not self._started:
                self.start()
            self.bag.close()
            self._closed = True
        return self.bag.file


def ptu_angles(
    tree: RobotTree, joints: tuple[str, str], camera: str, T_base_cam: F64
) -> tuple[float, float]:
    """Pan and tilt (rad) of the pan-tilt ``joints`` that put ``camera``'s optical frame at
    ``T_base_cam`` (4, 4) through the tree's chain base → pan (about z) → tilt (about y) →
    camera."""
    poses = tree.link_poses({})
    pan_j, tilt_j = (next(j for j in tree.joints if j.name == n) for n in joints)
    R_base_pan0 = poses[pan_j.parent][:3, :3] @ pan_j.T_parent_child[:3, :3]
    R_tilt_cam = (invert(poses[tilt_j.child]) @ poses[camera + OPTICAL_SUFFIX])[:3, :3]
    if not (
        np.allclose(tilt_j.T_parent_child[:3, :3], np.eye(3))
        and np.allclose(pan_j.axis, (0.0, 0.0, 1.0))
        and np.allclose(tilt_j.axis, (0.0, 1.0, 0.0))
    ):
        raise ValueError("the pan-tilt chain is not pan about z, then tilt about y")
    M = R_base_pan0.T @ T_base_cam[:3, :3] @ R_tilt_cam.T  # = Rz(pan) Ry(tilt)
    return float(np.arctan2(-M[0, 1], M[1, 1])), float(np.arctan2(-M[2, 0], M[2, 2]))


def _box_centre(T_world_box: F64, height: float) -> F64:
    T = T_world_box.copy()
    T[:3, 3] -= 0.5 * height * T_world_box[:3, 2]
    return T


def _container_markers(ev: ContainersDetected) -> rm.Msg:
    out = [rm.delete_all_marker(ev.stamp, MAP_FRAME, "containers")]
    for k, c in enumerate(ev.containers):
        size = (float(c.size[0]), float(c.size[1]), float(c.size[2]))
        T = _box_centre(c.T_world_box, size[2])
        out.append(rm.marker(ev.stamp, MAP_FRAME, "containers", 2 * k, "CUBE", T, size,
                             (0.15, 0.35, 0.95, 0.35)))  # fmt: skip
        label = np.eye(4)
        label[:3, 3] = c.T_world_box[:3, 3] + np.array([0.0, 0.0, 0.08])
        out.append(rm.marker(ev.stamp, MAP_FRAME, "containers", 2 * k + 1, "TEXT_VIEW_FACING",
                             label, (0.0, 0.0, 0.05), (1.0, 1.0, 1.0, 1.0),
                             text=f"{c.name} ({c.confidence:.2f})"))  # fmt: skip
    return rm.marker_array(out)


def _segment_markers(ev: ContentSegmented) -> rm.Msg:
    out = [rm.delete_all_marker(ev.stamp, MAP_FRAME, "segments")]
    for k, part in enumerate(ev.parts):
        rgba = _PALETTE[k % len(_PALETTE)]
        out.append(rm.marker(ev.stamp, MAP_FRAME, "segments", k, "POINTS", np.eye(4),
                             (0.004, 0.004, 0.0), rgba, part.points_world))  # fmt: skip
    return rm.marker_array(out)


def _grasp_markers(ev: ContentSegmented) -> rm.Msg:
    """Each grasp as an arrow along its approach axis ending at the TCP (best green)."""
    out = [rm.delete_all_marker(ev.stamp, MAP_FRAME, "grasps")]
    for k, g in enumerate(ev.grasps):
        z = g.T_world_grasp[:3, 2]
        tip = g.T_world_grasp[:3, 3]
        pts = np.stack([tip - 0.1 * z, tip])
        rgba = (0.1, 0.9, 0.2, 1.0) if k == 0 else (0.9, 0.9, 0.2, 0.3 + 0.7 * g.score)
        out.append(rm.marker(ev.stamp, MAP_FRAME, "grasps", k, "ARROW", np.eye(4),
                             (0.008, 0.016, 0.02), rgba, pts))  # fmt: skip
    return rm.marker_array(out)


def open_recording(path: Path, scenario: Scenario, clock: Callable[[], float]) -> MissionRecorder:
    """A recorder of a mission of ``scenario`` (its robot) into the new bag folder ``path``,
    started: the robot's URDF written to ``path/urdf/`` (its meshes as ``file://`` URIs, so that
    a viewer on this machine finds them) and published, the scenario's map on ``/map``, the
    static TF."""
    rec = MissionRecorder(path, load_robot(scenario.robot.name), clock)
    uri = (path / "urdf" / "meshes").resolve().as_uri() + "/"
    urdf_path = write_urdf(rec.tree, path / "urdf", uri)
    rec.set_description(urdf_path.read_text())
    grid = build_scenario_map(scenario).grid
    rec.start((grid.data, grid.resolution, (grid.origin[0], grid.origin[1])))
    return rec


def report_steps(sink: EventSink, skill_state: State, skill: Skill) -> Skill:
    """``skill`` reporting its state to ``sink`` when it starts and when it ends (with its
    outcome and reason)."""

    def run(robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
        sink.emit(StateEntered(robot.now(), skill_state.value, ms.task))
        res = skill(robot, task, ms)
        sink.emit(
            StateEntered(robot.now(), skill_state.value, ms.task, res.outcome.value, res.reason)
        )
        return res

    return run
