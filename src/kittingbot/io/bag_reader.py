"""RGB-D frames out of a ROS 2 bag (a rosbag2 folder, or its ``.mcap`` or ``.db3`` file) by topic,
with ``rosbags`` (no ROS install): colour ``Image``/``CompressedImage``, depth ``Image``
(``16UC1``/``32FC1``) and ``CameraInfo``, paired by their header stamps."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2.errors import ReaderError

from kittingbot.core.errors import InputError
from kittingbot.core.records import RGBDFrame
from kittingbot.io import ros_msgs as rm
from kittingbot.sensors.frame_io import registered_frame

COLOR_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
DEPTH_TYPES = ("sensor_msgs/msg/Image",)
INFO_TYPES = ("sensor_msgs/msg/CameraInfo",)


def _messages(
    reader: AnyReader, path: Path, topic: str, types: tuple[str, ...]
) -> Iterator[rm.Msg]:
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
        raise InputError(f"{path}: no topic {topic!r} (topics: {have})")
    if conns[0].msgtype not in types:
        raise InputError(f"{path}: topic {topic} carries {conns[0].msgtype}, expected "
                         f"{' or '.join(types)}")  # fmt: skip
    for conn, _, raw in reader.messages(connections=conns):
        yield reader.deserialize(raw, conn.msgtype)


def read_bag_frame(
    path: Path,
    rgb_topic: str,
    depth_topic: str,
    info_topic: str,
    index: int = 0,
    depth_scale: float = 0.001,
) -> RGBDFrame:
    """The ``index``-th colour image of ``rgb_topic`` with the depth image and camera info whose
    stamps are nearest to it, as a frame in the camera's optical frame (``T_world_cam`` =
    identity). ``depth_scale``: m per unit of a ``16UC1`` depth (ROS: 0.001, mm). InputError
    (one sentence) for a missing file or topic, a wrong type or encoding, or images that do not
    match each other or the camera info."""
    if not path.exists():
        raise InputError(f"{path}: bag not found")
    if index < 0:
        raise InputError(f"frame index {index}: must be 0 or more")
    try:
        with AnyReader([path], default_typestore=rm.TYPESTORE) as reader:
            color_msg, n = None, 0
            for n, msg in enumerate(_messages(reader, path, rgb_topic, COLOR_TYPES), start=1):
                if n == index + 1:
                    color_msg = msg
                    break
            if color_msg is None:
                raise InputError(f"{path}: {rgb_topic} has {n} message(s), no index {index}")
            t = rm.seconds(color_msg.header.stamp)
            depth_msg = _nearest(_messages(reader, path, depth_topic, DEPTH_TYPES), t)
            info_msg = _nearest(_messages(reader, path, info_topic, INFO_TYPES), t)
    except (AnyReaderError, ReaderError) as e:
        raise InputError(f"{path}: not a readable ROS 2 bag ({e})") from None
    if depth_msg is None or info_msg is None:
        empty = depth_topic if depth_msg is None else info_topic
        raise InputError(f"{path}: topic {empty} has no message")
    color = rm.color_from_msg(color_msg, f"{path} {rgb_topic}")
    depth = rm.depth_from_msg(depth_msg, f"{path} {depth_topic}", depth_scale)
    info = rm.camera_info_from_msg(info_msg)
    camera = color_msg.header.frame_id or rgb_topic
    names = (f"{path} {rgb_topic}", f"{path} {depth_topic}", f"{path} {info_topic}")
    return registered_frame(color, depth, info, np.eye(4), t, camera, names)


def _nearest(msgs: Iterator[rm.Msg], t: float) -> rm.Msg | None:
    """The message whose header stamp is nearest to ``t`` s (the first of equals)."""
    best, best_dt = None, np.inf
    for m in msgs:
        dt = abs(rm.seconds(m.header.stamp) - t)
        if dt < best_dt:
            best, best_dt = m, dt
    return best
