"""Reading and writing sensor data in the formats robotics users already have.

RGB-D: colour PNG, depth as 16-bit PNG in millimetres (0 = no return) or float32 ``.npy`` in
metres (NaN = no return), camera info JSON ``{"width", "height", "fx", "fy", "cx", "cy",
"distortion", "T_world_cam", "stamp", "camera"}``. Laser scans: JSON with the LaserScan fields.
Bad files raise :class:`InputError` with one sentence naming the file and the problem.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import InputError
from kittingbot.core.records import CameraInfo, LaserScan, RGBDFrame

F32 = NDArray[np.float32]


def write_rgbd(frame: RGBDFrame, out_dir: Path, stem: str) -> dict[str, Path]:
    """Write ``<stem>_rgb.png``, ``<stem>_depth.png`` (uint16 mm), ``<stem>_camera_info.json``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "rgb": out_dir / f"{stem}_rgb.png",
        "depth": out_dir / f"{stem}_depth.png",
        "camera_info": out_dir / f"{stem}_camera_info.json",
    }
    cv2.imwrite(str(paths["rgb"]), cv2.cvtColor(frame.color, cv2.COLOR_RGB2BGR))
    mm = np.nan_to_num(frame.depth * 1000.0, nan=0.0)
    cv2.imwrite(str(paths["depth"]), np.clip(np.rint(mm), 0, 65535).astype(np.uint16))
    i = frame.info
    info = {
        "camera": frame.camera,
        "width": i.width,
        "height": i.height,
        "fx": i.fx,
        "fy": i.fy,
        "cx": i.cx,
        "cy": i.cy,
        "distortion": list(i.distortion),
        "distortion_model": "plumb_bob",
        "T_world_cam": frame.T_world_cam.tolist(),
        "stamp": frame.stamp,
        "depth_unit_m": 0.001,
    }
    paths["camera_info"].write_text(json.dumps(info, indent=2))
    return paths


def read_camera_info(path: Path) -> tuple[CameraInfo, NDArray[np.float64] | None]:
    """Intrinsics and the optional ``T_world_cam`` (4, 4) from a camera info JSON file."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}, line {e.lineno}: not valid JSON ({e.msg})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object with fx, fy, cx, cy")
    for key in ("fx", "fy", "cx", "cy"):
        value = data.get(key)
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise InputError(f"{path}, field '{key}': missing or not a finite number")
    for key in ("fx", "fy"):
        if data[key] <= 0:
            raise InputError(f"{path}, field '{key}': must be positive, got {data[key]}")
    T = data.get("T_world_cam")
    T_world_cam = None
    if T is not None:
        arr = np.asarray(T, dtype=float) if _is_matrix(T) else None
        if arr is None or arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
            raise InputError(f"{path}, field 'T_world_cam': expected a 4×4 matrix of numbers")
        T_world_cam = arr
    dist = tuple(float(v) for v in data.get("distortion", [0.0] * 5))[:5]
    dist = dist + (0.0,) * (5 - len(dist))
    info = CameraInfo(
        int(data.get("width", 0)),
        int(data.get("height", 0)),
        float(data["fx"]),
        float(data["fy"]),
        float(data["cx"]),
        float(data["cy"]),
        (dist[0], dist[1], dist[2], dist[3], dist[4]),
    )
    return info, T_world_cam


def _is_matrix(value: object) -> bool:
    return isinstance(value, list) and all(
        isinstance(row, list) and all(isinstance(v, int | float) for v in row) for row in value
    )


def read_depth(path: Path, depth_scale: float = 0.001) -> F32:
    """Depth (h, w) float32 in m from a 16-bit PNG (× ``depth_scale`` m per unit, 0 = none) or
    a float32 ``.npy`` in metres (NaN or 0 = none)."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: file not found")
    if p.suffix == ".npy":
        try:
            arr = np.load(p)
        except ValueError as e:
            raise InputError(f"{p}: not a readable .npy file ({e})") from None
        if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.floating):
            raise InputError(
                f"{p}: expected a 2-D float array of metres, got {arr.shape} {arr.dtype}"
            )
        depth = arr.astype(np.float32)
        depth[depth <= 0] = np.nan
        return depth
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"{p}: not a readable image")
    if img.ndim != 2 or img.dtype != np.uint16:
        raise InputError(f"{p}: expected a single-channel 16-bit PNG, got {img.shape} {img.dtype}")
    depth = img.astype(np.float32) * np.float32(depth_scale)
    depth[img == 0] = np.nan
    return depth


def read_rgb(path: Path) -> NDArray[np.uint8]:
    """Colour image (h, w, 3) uint8 RGB."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{path}: file not found or not a readable image")
    return np.asarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), dtype=np.uint8)


def read_rgbd_files(
    rgb: Path, depth: Path, camera_info: Path, depth_scale: float = 0.001
) -> tuple[RGBDFrame, bool]:
    """A frame from a colour image, a depth image (:func:`read_depth`) and a camera info JSON,
    and whether the info gave ``T_world_cam`` (else the frame is in the camera's optical frame,
    identity). InputError if the depth scale is no positive number or the three disagree in
    size."""
    if not (np.isfinite(depth_scale) and depth_scale > 0):
        raise InputError(f"depth scale must be a positive number of m per unit, got {depth_scale}")
    color = read_rgb(rgb)
    z = read_depth(depth, depth_scale)
    info, T_world_cam = read_camera_info(camera_info)
    if info.width == 0 and info.height == 0:
        info = CameraInfo(z.shape[1], z.shape[0], info.fx, info.fy, info.cx, info.cy)
    T = np.eye(4) if T_world_cam is None else T_world_cam
    frame = registered_frame(
        color, z, info, T, 0.0, "file", (str(rgb), str(depth), str(camera_info))
    )
    return frame, T_world_cam is not None


def registered_frame(
    color: NDArray[np.uint8],
    depth: F32,
    info: CameraInfo,
    T_world_cam: NDArray[np.float64],
    stamp: float,
    camera: str,
    names: tuple[str, str, str],
) -> RGBDFrame:
    """The frame of a colour image, a depth image and intrinsics that must agree in size;
    otherwise an InputError naming the colour, depth and camera info sources (``names``)."""
    rgb, dep, inf = names
    if color.shape[:2] != depth.shape:
        raise InputError(
            f"{rgb} is {color.shape[1]}×{color.shape[0]} but {dep} is "
            f"{depth.shape[1]}×{depth.shape[0]}; colour and depth must be registered"
        )
    if (info.width, info.height) != (depth.shape[1], depth.shape[0]):
        raise InputError(
            f"{inf} gives {info.width}×{info.height} but the images are "
            f"{depth.shape[1]}×{depth.shape[0]}"
        )
    return RGBDFrame(color, depth, info, T_world_cam, stamp, camera)


def write_scan(scan: LaserScan, path: Path) -> None:
    """A laser scan as JSON (ranges with null for no return)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "name": scan.name,
        "stamp": scan.stamp,
        "angle_min": scan.angle_min,
        "angle_increment": scan.angle_increment,
        "range_min": scan.range_min,
        "range_max": scan.range_max,
        "T_base_laser": scan.T_base_laser.tolist(),
        "ranges": [None if not np.isfinite(r) else round(float(r), 4) for r in scan.ranges],
    }
    path.write_text(json.dumps(payload))
