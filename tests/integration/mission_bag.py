"""Checks of a recorded mission's bag against what the mission read and commanded (counted by
:class:`SensorCounter` on the twin's robot itself, under the recorder)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

from kittingbot.core.records import RGBDFrame
from kittingbot.io import ros_msgs as rm
from kittingbot.io.mission_recorder import camera_topics, scan_topic

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove_layout.json"


class SensorCounter:
    """Counts the calls the robot underneath the recorder gets, and keeps each camera's first
    frame."""

    def __init__(self, robot: Any) -> None:
        self.calls: Counter[str] = Counter()
        self.first: dict[str, RGBDFrame] = {}
        self.scanners: set[str] = set()
        for name in ("arm_state", "odometry", "gripper_state", "ptu_state", "hold_arm",
                     "command_base_velocity", "follow_arm_trajectory", "laser_scans"):  # fmt: skip
            setattr(robot, name, self._counted(name, getattr(robot, name)))
        rgbd = robot.rgbd

        def counted_rgbd(camera: str) -> RGBDFrame:
            frame = rgbd(camera)
            self.calls[f"rgbd:{camera}"] += 1
            self.first.setdefault(camera, frame)
            return frame

        robot.rgbd = counted_rgbd

    def _counted(self, name: str, fn: Any) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            self.calls[name] += 1
            out = fn(*args, **kwargs)
            if name == "laser_scans":
                self.scanners |= {s.name for s in out}
            return out

        return call


def check_mission_bag(bag: Path, counter: SensorCounter, n_steps: int) -> Counter[str]:
    """Open the bag with rosbags, deserialize every message, check the topics, the order of the
    log times, the counts against the robot's calls and the first frames' pixels; the counts."""
    counts: Counter[str] = Counter()
    stamps: dict[str, list[float]] = {}
    first: dict[str, Any] = {}
    last_ns = -1
    with AnyReader([bag], default_typestore=rm.TYPESTORE) as reader:
        for conn, t_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            assert t_ns >= last_ns, f"{conn.topic}: log time goes back"
            last_ns = t_ns
            counts[conn.topic] += 1
            first.setdefault(conn.topic, msg)
            if hasattr(msg, "header"):
                stamps.setdefault(conn.topic, []).append(rm.seconds(msg.header.stamp))
        types = {c.topic: c.msgtype for c in reader.connections}
    c = counter.calls
    for cam in ("ptss_rgbd", "wrist_rgbd"):
        color, depth, info = camera_topics(cam)
        n = c[f"rgbd:{cam}"]
        assert n > 0 and counts[color] == counts[depth] == counts[info] == n, (cam, n, counts)
        assert types[color] == "sensor_msgs/msg/CompressedImage"
        frame = counter.first[cam]
        assert np.array_equal(
            rm.depth_from_msg(first[depth], depth), _mm_depth(frame), equal_nan=True
        )
        jpeg = rm.color_from_msg(first[color], color).astype(int)
        assert np.mean(np.abs(jpeg - frame.color.astype(int))) < 4.0
        assert rm.camera_info_from_msg(first[info]) == frame.info
    assert counter.scanners
    for s in counter.scanners:
        assert counts[scan_topic(s)] == c["laser_scans"] > 0
    assert counts["/lbr/joint_states"] == c["arm_state"] > 0
    assert counts["/odom"] == c["odometry"] > 0
    assert counts["/gripper/joint_states"] == c["gripper_state"]
    assert counts["/ptu/joint_states"] == c["ptu_state"]
    assert counts["/cmd_vel"] == c["command_base_velocity"] > 0
    arm_cmds = c["follow_arm_trajectory"] + c["hold_arm"]
    assert counts["/lbr/joint_trajectory_controller/joint_trajectory"] == arm_cmds > 0
    assert counts["/markers/arm_trajectory"] == c["follow_arm_trajectory"]
    assert counts["/mission/state"] == 2 * n_steps
    for once in ("/tf_static", "/map", "/robot_description"):
        assert counts[once] == 1
    for topic in ("/tf", "/plan", "/markers/containers", "/markers/segments", "/markers/grasps"):
        assert counts[topic] > 0, topic
    assert types["/tf"] == "tf2_msgs/msg/TFMessage"
    assert types["/map"] == "nav_msgs/msg/OccupancyGrid" and types["/plan"] == "nav_msgs/msg/Path"
    assert types["/markers/grasps"] == "visualization_msgs/msg/MarkerArray"
    for topic in camera_topics("ptss_rgbd"):  # each camera's own stamps run forward
        assert np.all(np.diff(stamps[topic]) >= 0)
    static = {t.child_frame_id for t in first["/tf_static"].transforms}
    assert {"ptss_rgbd_optical_frame", "wrist_rgbd_optical_frame", "tcp"} <= static
    layout_topics = _layout_topics(json.loads(LAYOUT.read_text()))
    assert layout_topics and layout_topics <= set(types), layout_topics - set(types)
    return counts


def _mm_depth(frame: RGBDFrame) -> np.ndarray:
    z = rm.depth_mm(frame.depth).astype(np.float32) * np.float32(0.001)
    z[z == 0] = np.nan
    return z


def _layout_topics(node: Any) -> set[str]:
    """Every topic name a Foxglove layout refers to (strings that look like a topic)."""
    out: set[str] = set()
    if isinstance(node, dict):
        for k, v in node.items():
            if isinstance(k, str) and k.startswith("/") and " " not in k:
                out.add(k.split(".")[0])
            out |= _layout_topics(v)
    elif isinstance(node, list):
        for v in node:
            out |= _layout_topics(v)
    elif isinstance(node, str) and node.startswith("/") and " " not in node:
        out.add(node.split(".")[0])  # a message path: its topic
    return out
