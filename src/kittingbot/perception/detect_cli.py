"""``kittingbot detect-container``: the container detector on one RGB-D frame from files.

Inputs are what any RGB-D sensor gives (formats of :mod:`kittingbot.sensors.frame_io`): a colour
image, a depth image (16-bit PNG in units of ``depth_scale`` m, or float32 ``.npy`` in m) and a
camera info JSON with fx, fy, cx, cy and optionally ``T_world_cam`` (identity if absent: poses
are then in the camera's optical frame). The container is a built-in KLT by name or a size
``L,W,H[,WALL]`` in m (wall thickness 25 mm if not given). Prints each detection and writes the
overlay picture (edges, segments, model; paper Fig. 3) to ``out_dir``. Bad input gives one
sentence and exit code 2; no container found gives its reason and exit code 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console

from kittingbot.assets.containers import ContainerModel, klt
from kittingbot.core.errors import InputError
from kittingbot.core.records import RGBDFrame
from kittingbot.perception.container_model import from_wall
from kittingbot.perception.container_params import DetectorParams
from kittingbot.perception.containers import detect_containers, overlay_image
from kittingbot.sensors.frame_io import read_rgbd_files

DEFAULT_WALL = 0.025
"""Wall thickness (m) of a container given only by its outer size (a KLT's is 16–27 mm)."""
OVERLAY_NAME = "container_overlay.png"


def container_from_size(size: Sequence[float]) -> ContainerModel:
    """A container model from (length, width, height[, wall]) in m; InputError if it is no box."""
    if len(size) not in (3, 4):
        raise InputError(f"size needs L,W,H or L,W,H,WALL in m, got {len(size)} numbers")
    length, width, height = (float(v) for v in size[:3])
    wall = float(size[3]) if len(size) == 4 else DEFAULT_WALL
    if not 2 * wall < min(length, width):
        raise InputError(f"wall {wall} m is too thick for a {length} × {width} m container")
    return from_wall(f"box {length:g}×{width:g}×{height:g} m", length, width, height, wall)


def _yaw_pitch_roll_deg(R: np.ndarray) -> tuple[float, float, float]:
    yaw = np.degrees(np.arctan2(R[1, 0], R[0, 0]))
    pitch = np.degrees(np.arcsin(-np.clip(R[2, 0], -1.0, 1.0)))
    roll = np.degrees(np.arctan2(R[2, 1], R[2, 2]))
    return float(yaw), float(pitch), float(roll)


def detect_container_files(
    rgb: Path,
    depth: Path,
    camera_info: Path,
    model_name: str | None,
    size: Sequence[float] | None,
    depth_scale: float,
    out_dir: Path,
    console: Console,
    seed: int = 0,
) -> int:
    """Run the detector on files; print the poses, write the overlay PNG; the exit code.

    Exactly one of ``model_name`` (a built-in KLT, e.g. "RL-KLT 6147") and ``size`` is given.
    Returns 0 with a detection, 1 with none (its reason printed), 2 on bad input (one sentence).
    """
    try:
        frame, in_world = read_rgbd_files(rgb, depth, camera_info, depth_scale)
    except InputError as e:
        console.print(f"error: {e}", markup=False)
        return 2
    return detect_container_frame(frame, model_name, size, in_world, out_dir, console, seed)


def detect_container_frame(
    frame: RGBDFrame,
    model_name: str | None,
    size: Sequence[float] | None,
    in_world: bool,
    out_dir: Path,
    console: Console,
    seed: int = 0,
) -> int:
    """Run the detector on one frame (from files, a bag…); print the poses — in the world if
    ``in_world`` (the frame's ``T_world_cam`` is known), else in the camera's optical frame —
    and write the overlay PNG; the exit code as :func:`detect_container_files`."""
    try:
        if (model_name is None) == (size is None):
            raise InputError("give either a container model name or a size L,W,H")
        model = klt(model_name) if model_name is not None else container_from_size(size or ())
    except InputError as e:
        console.print(f"error: {e}", markup=False)
        return 2
    cv2.setNumThreads(1)
    rng = np.random.default_rng(seed)
    result = detect_containers(frame, [model], DetectorParams(), rng)
    out_dir.mkdir(parents=True, exist_ok=True)
    overlay = overlay_image(frame, result, [model], rng)
    path = out_dir / OVERLAY_NAME
    cv2.imwrite(str(path), cv2.cvtColor(overlay, cv2.COLOR_RGB2BGR))
    where = "world" if in_world else "camera optical frame"
    if not result.ok:
        assert result.no_detection is not None
        console.print(
            f"no container: {result.no_detection.message} ({result.no_detection.reason.value})",
            markup=False,
        )
        console.print(f"wrote {path}", markup=False)
        return 1
    for k, det in enumerate(result.detections):
        t = det.T_world_box[:3, 3]
        yaw, pitch, roll = _yaw_pitch_roll_deg(det.T_world_box[:3, :3])
        console.print(
            f"container {k + 1}: {det.model_name}, confidence {det.confidence:.2f}, position "
            f"({t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f}) m, yaw/pitch/roll ({yaw:.2f}, {pitch:.2f}, "
            f"{roll:.2f})° in the {where}",
            markup=False,
        )
        console.print(f"T = {np.array2string(det.T_world_box, precision=5)}", markup=False)
    console.print(f"wrote {path}", markup=False)
    return 0
