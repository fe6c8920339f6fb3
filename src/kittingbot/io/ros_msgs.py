"""kittingbot records as ROS 2 messages and back (``rosbags``' pure-Python types, ROS 2 Jazzy
definitions; no ROS install).

Conventions of ROS (REP 103/105): SI units, quaternions (x, y, z, w), camera images in the
optical frame (x right, y down, z forward), depth as ``16UC1`` in mm (0 = no return) or
``32FC1`` in m (NaN = no return), colour as ``rgb8``/``bgr8`` or a JPEG/PNG
``CompressedImage``. Stamps are robot time in s.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore

from kittingbot.core.errors import InputError
from kittingbot.core.records import (
    CameraInfo,
    JointState,
    JointTrajectory,
    LaserScan,
    Odometry,
)
from kittingbot.core.transforms import R_to_quat, quat_to_R, se2_to_T

F64 = NDArray[np.float64]
Msg = Any
"""A message object of the typestore (a dataclass generated from its ROS 2 definition)."""

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
"""The message definitions the recorder writes and the readers fall back on."""

DEPTH_MM_MAX = 65535
"""Largest depth in mm a ``16UC1`` pixel holds (65.5 m; farther reads as no return)."""


def _t(name: str) -> Any:
    return TYPESTORE.types[name]


def stamp_msg(t: float) -> Msg:
    """``builtin_interfaces/Time`` of ``t`` s (≥ 0)."""
    ns = round(t * 1e9)
    return _t("builtin_interfaces/msg/Time")(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(stamp: Msg) -> float:
    """Seconds of a ``builtin_interfaces/Time`` or ``Duration``."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def duration_msg(t: float) -> Msg:
    """``builtin_interfaces/Duration`` of ``t`` s (≥ 0)."""
    ns = round(t * 1e9)
    return _t("builtin_interfaces/msg/Duration")(
        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
    )


def header(t: float, frame_id: str) -> Msg:
    """``std_msgs/Header``."""
    return _t("std_msgs/msg/Header")(stamp=stamp_msg(t), frame_id=frame_id)


def _vec3(v: F64) -> Msg:
    return _t("geometry_msgs/msg/Vector3")(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat(R: F64) -> Msg:
    w, x, y, z = R_to_quat(R)
    return _t("geometry_msgs/msg/Quaternion")(x=float(x), y=float(y), z=float(z), w=float(w))


def pose_msg(T: F64) -> Msg:
    """``geometry_msgs/Pose`` of a (4, 4) transform."""
    p = _t("geometry_msgs/msg/Point")(x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3]))
    return _t("geometry_msgs/msg/Pose")(position=p, orientation=_quat(T[:3, :3]))


def transform_stamped(t: float, parent: str, child: str, T_parent_child: F64) -> Msg:
    """``geometry_msgs/TransformStamped``: the pose of ``child`` in ``parent``."""
    tf = _t("geometry_msgs/msg/Transform")(
        translation=_vec3(T_parent_child[:3, 3]), rotation=_quat(T_parent_child[:3, :3])
    )
    return _t("geometry_msgs/msg/TransformStamped")(
        header=header(t, parent), child_frame_id=child, transform=tf
    )


def tf_message(transforms: list[Msg]) -> Msg:
    """``tf2_msgs/TFMessage``."""
    return _t("tf2_msgs/msg/TFMessage")(transforms=transforms)


def transform_of(msg: Msg) -> F64:
    """The (4, 4) transform of a ``geometry_msgs/Transform``."""
    q, p = msg.rotation, msg.translation
    T = np.eye(4)
    T[:3, :3] = quat_to_R(np.array([q.w, q.x, q.y, q.z]))
    T[:3, 3] = (p.x, p.y, p.z)
    return T


# ----------------------------------------------------------------------------------- cameras
def camera_info_msg(info: CameraInfo, t: float, frame_id: str) -> Msg:
    """``sensor_msgs/CameraInfo`` (``plumb_bob``, no rectification: P = [K | 0])."""
    K = info.K
    P = np.hstack([K, np.zeros((3, 1))])
    roi = _t("sensor_msgs/msg/RegionOfInterest")(
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return _t("sensor_msgs/msg/CameraInfo")(
        header=header(t, frame_id),
        height=info.height,
        width=info.width,
        distortion_model="plumb_bob",
        d=np.array(info.distortion, dtype=np.float64),
        k=K.ravel().astype(np.float64),
        r=np.eye(3).ravel(),
        p=P.ravel().astype(np.float64),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def camera_info_from_msg(msg: Msg) -> CameraInfo:
    """The intrinsics of a ``sensor_msgs/CameraInfo`` (distortion kept if ``plumb_bob``)."""
    k = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
    d = np.zeros(5)
    if msg.distortion_model in ("plumb_bob", "rational_polynomial") and len(msg.d) >= 5:
        d = np.asarray(msg.d[:5], dtype=np.float64)
    return CameraInfo(
        int(msg.width), int(msg.height), float(k[0, 0]), float(k[1, 1]), float(k[0, 2]),
        float(k[1, 2]), (float(d[0]), float(d[1]), float(d[2]), float(d[3]), float(d[4])),
    )  # fmt: skip


def color_jpeg_msg(color: NDArray[np.uint8], t: float, frame_id: str, quality: int) -> Msg:
    """``sensor_msgs/CompressedImage`` (``jpeg``) of an (h, w, 3) RGB image."""
    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(color, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality]
    )
    assert ok
    return _t("sensor_msgs/msg/CompressedImage")(
        header=header(t, frame_id), format="jpeg", data=buf.ravel()
    )


def color_image_msg(color: NDArray[np.uint8], t: float, frame_id: str) -> Msg:
    """``sensor_msgs/Image`` (``rgb8``, lossless) of an (h, w, 3) RGB image."""
    h, w = color.shape[:2]
    return _t("sensor_msgs/msg/Image")(
        header=header(t, frame_id), height=h, width=w, encoding="rgb8", is_bigendian=0,
        step=3 * w, data=np.ascontiguousarray(color, dtype=np.uint8).ravel(),
    )  # fmt: skip


def depth_mm(depth_m: NDArray[np.floating]) -> NDArray[np.uint16]:
    """Depth (h, w) in m (NaN = no return) as uint16 mm, 0 where there is no return or it is
    beyond :data:`DEPTH_MM_MAX`."""
    mm = np.rint(np.nan_to_num(np.asarray(depth_m, np.float64), nan=0.0) * 1000.0)
    mm[(mm < 0) | (mm > DEPTH_MM_MAX)] = 0
    return mm.astype(np.uint16)


def depth_image_msg(depth_m: NDArray[np.floating], t: float, frame_id: str) -> Msg:
    """``sensor_msgs/Image`` ``16UC1`` in mm (little-endian) of a depth image in m."""
    mm = depth_mm(depth_m)
    h, w = mm.shape
    return _t("sensor_msgs/msg/Image")(
        header=header(t, frame_id), height=h, width=w, encoding="16UC1", is_bigendian=0,
        step=2 * w, data=mm.astype("<u2").view(np.uint8).ravel(),
    )  # fmt: skip


def _image_array(msg: Msg, channels: int, dtype: str, where: str) -> NDArray[Any]:
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    size = np.dtype(dtype).itemsize * channels
    data = np.asarray(msg.data, dtype=np.uint8)
    if step < w * size or data.size < h * step:
        raise InputError(f"{where}: a {w}×{h} '{msg.encoding}' image needs {h * step} bytes, "
                         f"the message holds {data.size}")  # fmt: skip
    rows = data[: h * step].reshape(h, step)[:, : w * size]
    arr = np.ascontiguousarray(rows).view(
        np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    )
    return arr.reshape(h, w, channels) if channels > 1 else arr.reshape(h, w)


def color_from_msg(msg: Msg, where: str) -> NDArray[np.uint8]:
    """An (h, w, 3) RGB image from an ``Image`` (rgb8, bgr8, rgba8, bgra8, mono8) or a
    ``CompressedImage`` (JPEG, PNG); ``where`` names the source in the error."""
    if hasattr(msg, "format"):  # CompressedImage
        bgr = cv2.imdecode(np.asarray(msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise InputError(f"{where}: the compressed image ('{msg.format}') does not decode")
        return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
    enc = msg.encoding.lower()
    convert = {
        "rgb8": (3, None),
        "bgr8": (3, cv2.COLOR_BGR2RGB),
        "rgba8": (4, cv2.COLOR_RGBA2RGB),
        "bgra8": (4, cv2.COLOR_BGRA2RGB),
        "mono8": (1, cv2.COLOR_GRAY2RGB),
    }
    if enc not in convert:
        raise InputError(f"{where}: colour encoding '{msg.encoding}' is not one of "
                         f"{', '.join(convert)}")  # fmt: skip
    channels, code = convert[enc]
    img = _image_array(msg, channels, "u1", where)
    return np.ascontiguousarray(img if code is None else cv2.cvtColor(img, code), dtype=np.uint8)


def depth_from_msg(msg: Msg, where: str, depth_scale: float = 0.001) -> NDArray[np.float32]:
    """Depth (h, w) float32 in m, NaN without a return, from an ``Image`` (``16UC1``/``mono16``
    in units of ``depth_scale`` m, 0 = none; ``32FC1`` in m, 0/NaN/inf = none)."""
    enc = msg.encoding.lower()
    if enc in ("16uc1", "mono16"):
        raw = _image_array(msg, 1, "u2", where)
        z = raw.astype(np.float32) * np.float32(depth_scale)
        z[raw == 0] = np.nan
        return z
    if enc == "32fc1":
        z = _image_array(msg, 1, "f4", where).astype(np.float32)
        z[~np.isfinite(z) | (z <= 0)] = np.nan
        return z
    raise InputError(f"{where}: depth encoding '{msg.encoding}' is not 16UC1, mono16 or 32FC1")


# ------------------------------------------------------------------------- robot state, base
def laser_scan_msg(scan: LaserScan, frame_id: str, scan_time: float) -> Msg:
    """``sensor_msgs/LaserScan`` (no return = +inf, as REP 117 asks)."""
    n = scan.ranges.shape[0]
    ranges = np.where(np.isfinite(scan.ranges), scan.ranges, np.inf).astype(np.float32)
    return _t("sensor_msgs/msg/LaserScan")(
        header=header(scan.stamp, frame_id),
        angle_min=float(scan.angle_min),
        angle_max=float(scan.angle_min + (n - 1) * scan.angle_increment),
        angle_increment=float(scan.angle_increment),
        time_increment=0.0,
        scan_time=float(scan_time),
        range_min=float(scan.range_min),
        range_max=float(scan.range_max),
        ranges=ranges,
        intensities=np.zeros(0, np.float32),
    )


def joint_state_msg(js: JointState, effort: F64 | None = None) -> Msg:
    """``sensor_msgs/JointState``."""
    return _t("sensor_msgs/msg/JointState")(
        header=header(js.stamp, ""),
        name=list(js.names),
        position=np.asarray(js.position, np.float64),
        velocity=np.asarray(js.velocity, np.float64),
        effort=np.zeros(0) if effort is None else np.asarray(effort, np.float64),
    )


def joint_state_from_msg(msg: Msg) -> JointState:
    """A :class:`JointState` of a ``sensor_msgs/JointState`` (velocity zeros if absent)."""
    pos = np.asarray(msg.position, np.float64)
    vel = np.asarray(msg.velocity, np.float64)
    return JointState(
        tuple(msg.name), pos, vel if vel.shape == pos.shape else np.zeros_like(pos),
        seconds(msg.header.stamp),
    )  # fmt: skip


def _twist(twist_base: F64) -> Msg:
    return _t("geometry_msgs/msg/Twist")(
        linear=_vec3(np.array([twist_base[0], twist_base[1], 0.0])),
        angular=_vec3(np.array([0.0, 0.0, twist_base[2]])),
    )


def twist_msg(twist_base: F64) -> Msg:
    """``geometry_msgs/Twist`` of a planar body twist (vx, vy m/s, wz rad/s)."""
    return _twist(np.asarray(twist_base, np.float64))


def twist_of(msg: Msg) -> F64:
    """(vx, vy, wz) of a ``geometry_msgs/Twist``."""
    return np.array([msg.linear.x, msg.linear.y, msg.angular.z], dtype=np.float64)


def odometry_msg(odom: Odometry, frame_id: str, child_frame_id: str) -> Msg:
    """``nav_msgs/Odometry``: the planar pose in ``frame_id``, the twist in ``child_frame_id``."""
    cov = np.zeros(36)
    pose = _t("geometry_msgs/msg/PoseWithCovariance")(
        pose=pose_msg(se2_to_T(*odom.pose)), covariance=cov
    )
    twist = _t("geometry_msgs/msg/TwistWithCovariance")(
        twist=_twist(odom.twist_base), covariance=cov.copy()
    )
    return _t("nav_msgs/msg/Odometry")(
        header=header(odom.stamp, frame_id), child_frame_id=child_frame_id, pose=pose, twist=twist
    )


def odometry_from_msg(msg: Msg) -> Odometry:
    """An :class:`Odometry` (planar pose and body twist) of a ``nav_msgs/Odometry``."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = np.arctan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return Odometry(np.array([p.x, p.y, yaw]), twist_of(msg.twist.twist), seconds(msg.header.stamp))


def joint_trajectory_msg(traj: JointTrajectory, t: float, frame_id: str = "") -> Msg:
    """``trajectory_msgs/JointTrajectory`` (``header.stamp`` = start time ``t``)."""
    point = _t("trajectory_msgs/msg/JointTrajectoryPoint")
    acc = traj.accelerations if traj.accelerations.shape == traj.positions.shape else None
    pts = [
        point(
            positions=np.asarray(traj.positions[i], np.float64),
            velocities=np.asarray(traj.velocities[i], np.float64),
            accelerations=np.zeros(0) if acc is None else np.asarray(acc[i], np.float64),
            effort=np.zeros(0),
            time_from_start=duration_msg(float(traj.times[i])),
        )
        for i in range(traj.times.shape[0])
    ]
    return _t("trajectory_msgs/msg/JointTrajectory")(
        header=header(t, frame_id), joint_names=list(traj.joint_names), points=pts
    )


def joint_trajectory_from_msg(msg: Msg) -> JointTrajectory:
    """A :class:`JointTrajectory` of a ``trajectory_msgs/JointTrajectory`` (velocities zeros
    where the message has none)."""
    times = np.array([seconds(p.time_from_start) for p in msg.points])
    pos = np.array([np.asarray(p.positions, np.float64) for p in msg.points])
    vel = np.array(
        [
            np.asarray(p.velocities, np.float64) if len(p.velocities) else np.zeros(pos.shape[1])
            for p in msg.points
        ]
    )
    return JointTrajectory(tuple(msg.joint_names), times, pos, vel)


# ------------------------------------------------------------------------------ maps, paths
def occupancy_grid_msg(
    data: NDArray[np.int8], resolution: float, origin_xy: tuple[float, float], t: float,
    frame_id: str,
) -> Msg:  # fmt: skip
    """``nav_msgs/OccupancyGrid`` of ``data`` (h, w) int8 (−1 unknown, 0..100 %), row 0 at
    ``origin_xy`` (m, the lower-left corner of cell (0, 0))."""
    h, w = data.shape
    origin = np.eye(4)
    origin[:2, 3] = origin_xy
    info = _t("nav_msgs/msg/MapMetaData")(
        map_load_time=stamp_msg(t), resolution=float(resolution), width=w, height=h,
        origin=pose_msg(origin),
    )  # fmt: skip
    return _t("nav_msgs/msg/OccupancyGrid")(
        header=header(t, frame_id), info=info, data=np.ascontiguousarray(data, np.int8).ravel()
    )


def path_msg(poses_xy_yaw: F64, t: float, frame_id: str) -> Msg:
    """``nav_msgs/Path`` of planar poses (n, 3) (x, y m, yaw rad)."""
    ps = _t("geometry_msgs/msg/PoseStamped")
    return _t("nav_msgs/msg/Path")(
        header=header(t, frame_id),
        poses=[ps(header=header(t, frame_id), pose=pose_msg(se2_to_T(*p))) for p in poses_xy_yaw],
    )


def string_msg(text: str) -> Msg:
    """``std_msgs/String``."""
    return _t("std_msgs/msg/String")(data=text)


# ---------------------------------------------------------------------------------- markers
RGBA = tuple[float, float, float, float]


def _color(rgba: RGBA) -> Msg:
    r, g, b, a = rgba
    return _t("std_msgs/msg/ColorRGBA")(r=float(r), g=float(g), b=float(b), a=float(a))


def marker(
    t: float,
    frame_id: str,
    ns: str,
    marker_id: int,
    kind: str,
    T: F64,
    scale: tuple[float, float, float],
    rgba: RGBA,
    points: F64 | None = None,
    text: str = "",
) -> Msg:
    """A ``visualization_msgs/Marker`` of type ``kind`` (``CUBE``, ``ARROW``, ``LINE_STRIP``,
    ``SPHERE_LIST``, ``POINTS``, ``TEXT_VIEW_FACING``…) at pose ``T`` (4, 4) in ``frame_id``;
    ``points`` (n, 3) in the marker's frame for the list types."""
    m = _t("visualization_msgs/msg/Marker")
    pt = _t("geometry_msgs/msg/Point")
    pts = [] if points is None else [pt(x=float(a), y=float(b), z=float(c)) for a, b, c in points]
    return m(
        header=header(t, frame_id), ns=ns, id=marker_id, type=getattr(m, kind), action=m.ADD,
        pose=pose_msg(T), scale=_vec3(np.asarray(scale, np.float64)), color=_color(rgba),
        lifetime=duration_msg(0.0), frame_locked=False, points=pts, colors=[],
        texture_resource="", texture=_t("sensor_msgs/msg/CompressedImage")(
            header=header(t, ""), format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text=text, mesh_resource="",
        mesh_file=_t("visualization_msgs/msg/MeshFile")(filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False,
    )  # fmt: skip


def delete_all_marker(t: float, frame_id: str, ns: str) -> Msg:
    """A ``DELETEALL`` marker: clears ``ns`` before a new set is drawn."""
    mk = marker(t, frame_id, ns, 0, "CUBE", np.eye(4), (1.0, 1.0, 1.0), (0, 0, 0, 0))
    mk.action = _t("visualization_msgs/msg/Marker").DELETEALL
    return mk


def marker_array(markers: list[Msg]) -> Msg:
    """``visualization_msgs/MarkerArray``."""
    return _t("visualization_msgs/msg/MarkerArray")(markers=markers)
