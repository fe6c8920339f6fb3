"""Wrist-camera observation pose above a detected container (paper §4.2).

From the detected box pose the wrist camera is placed straight above the box centre, looking
down, its image x along the box length (the wider field of view along the longer side), high
enough that the inner floor's rim fits in the image and low enough that the floor stays inside
the camera's depth range. The robot is commanded by its TCP; ``T_TCP_WRIST_CAM`` maps one to
the other. :func:`detection_pose` is the higher view, taken first, from which the container
detector sees the whole outer rim and refines the box pose that the observation pose then uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.containers import ContainerModel
from kittingbot.core.records import CameraInfo
from kittingbot.core.transforms import T_from_Rt, invert

F64 = NDArray[np.float64]

T_TCP_WRIST_CAM: F64 = T_from_Rt(
    np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    np.array([0.0365, 0.0, 0.0835 - 0.154]),
)
"""Optical frame of ``wrist_rgbd`` in the TCP frame (4, 4), from ``kmr_iiwa.xml``: camera at
(0.0365, 0, 0.0835) m in the gripper body, TCP at (0, 0, 0.154) m; optical x = gripper +y,
optical y = gripper −x, optical z = approach (+z). Checked against MuJoCo in the integration
test."""

IMAGE_MARGIN = 0.9
"""Fraction of the half field of view that the inner rim may use (keeps the rim off the border)."""
DEPTH_MARGIN = 0.03
"""m kept between the inner floor's distance and the camera's maximum range."""


@dataclass(frozen=True)
class ObservationPose:
    """Where to hold the wrist camera to segment a container's content.

    ``T_world_cam`` (4, 4): the wanted optical frame (x right, y down, z forward = world down).
    ``T_world_tcp`` (4, 4): the TCP pose that puts the camera there. ``height_above_rim`` (m)
    of the optical centre; ``floor_distance`` (m) from the camera to the inner floor;
    ``full_view``: the whole inner rim fits in the image at that height (otherwise the height
    was limited by the depth range and the rim's ends fall outside the image).
    """

    T_world_cam: F64
    T_world_tcp: F64
    height_above_rim: float
    floor_distance: float
    full_view: bool


def observation_pose(
    T_world_box: F64,
    container: ContainerModel,
    info: CameraInfo,
    depth_max: float,
    T_tcp_cam: F64 = T_TCP_WRIST_CAM,
) -> ObservationPose:
    """The observation pose above the box at ``T_world_box`` (4, 4; rim top centre, z up).

    ``info``: the wrist camera's intrinsics; ``depth_max`` (m) its far range limit.
    """
    T_world_box = np.asarray(T_world_box, dtype=float)
    if T_world_box.shape != (4, 4) or not np.all(np.isfinite(T_world_box)):
        raise ValueError("T_world_box must be a finite (4, 4) transform")
    tan_x, tan_y = _half_fov_tans(info)
    need = max(container.inner_length / 2 / tan_x, container.inner_width / 2 / tan_y)
    limit = depth_max - DEPTH_MARGIN - container.inner_height
    h = float(min(need, limit))
    return _above(T_world_box, h, h + container.inner_height, bool(need <= limit), T_tcp_cam)


def detection_pose(
    T_world_box: F64,
    container: ContainerModel,
    info: CameraInfo,
    depth_max: float,
    T_tcp_cam: F64 = T_TCP_WRIST_CAM,
) -> ObservationPose:
    """The wrist view above a box pose estimate ``T_world_box`` (4, 4) from which the whole outer
    rim fits in the image (``IMAGE_MARGIN`` of the half field of view), for container detection
    on the wrist frame; no higher than the rim within ``depth_max`` − ``DEPTH_MARGIN``.
    ``floor_distance`` is the rim's distance here; ``full_view``: the outer rim fits."""
    T_world_box = np.asarray(T_world_box, dtype=float)
    if T_world_box.shape != (4, 4) or not np.all(np.isfinite(T_world_box)):
        raise ValueError("T_world_box must be a finite (4, 4) transform")
    tan_x, tan_y = _half_fov_tans(info)
    need = max(container.outer_length / 2 / tan_x, container.outer_width / 2 / tan_y)
    limit = depth_max - DEPTH_MARGIN
    h = float(min(need, limit))
    return _above(T_world_box, h, h, bool(need <= limit), T_tcp_cam)


def _half_fov_tans(info: CameraInfo) -> tuple[float, float]:
    """Tangents of the usable half field of view along image x and y."""
    tan_x = IMAGE_MARGIN * min(info.cx, info.width - 1 - info.cx) / info.fx
    tan_y = IMAGE_MARGIN * min(info.cy, info.height - 1 - info.cy) / info.fy
    return tan_x, tan_y


def _above(
    T_world_box: F64, h: float, distance: float, full: bool, T_tcp_cam: F64
) -> ObservationPose:
    # optical x = box x, optical y = −box y, optical z = −box z (looking down)
    R_box_cam = np.diag([1.0, -1.0, -1.0])
    T_world_cam = T_world_box @ T_from_Rt(R_box_cam, np.array([0.0, 0.0, h]))
    T_world_tcp = T_world_cam @ invert(T_tcp_cam)
    return ObservationPose(T_world_cam, T_world_tcp, h, distance, full)


__all__ = [
    "DEPTH_MARGIN",
    "IMAGE_MARGIN",
    "T_TCP_WRIST_CAM",
    "ObservationPose",
    "detection_pose",
    "observation_pose",
]
