"""Offscreen rendering of the twin's cameras: colour + metric depth in one pass, segmentation.

MuJoCo cameras look along −z with y up; frames are returned in the optical convention
(x right, y down, z forward): ``T_world_optical = T_world_mjcam @ diag(1, −1, −1, 1)``.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import CameraInfo
from kittingbot.core.transforms import T_from_Rt
from kittingbot.sensors.depth_noise import Material
from kittingbot.sim.parts import METAL_MATERIAL, RUBBER_MATERIAL

F64 = NDArray[np.float64]
MJCAM_TO_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])


def principal_pixel(info: CameraInfo) -> tuple[float, float]:
    """MJCF ``principalpixel`` (px) that renders the principal point at (``cx``, ``cy``).

    Measured on MuJoCo 4.0.1's renderer: with pixel centres at integer coordinates (OpenCV), the
    optical axis lands at ((w − 1)/2 − ppx, (h − 1)/2 − ppy).
    """
    return ((info.width - 1) / 2.0 - info.cx, (info.height - 1) / 2.0 - info.cy)


def camera_info(model: mujoco.MjModel, camera: str) -> CameraInfo:
    """Pinhole intrinsics of a named camera, from its compiled resolution and intrinsics/fovy."""
    cid = camera_id(model, camera)
    w, h = (int(v) for v in model.cam_resolution[cid])
    if w <= 1 or h <= 1:
        raise ValueError(f"camera '{camera}' has no resolution attribute in the model")
    sensor = model.cam_sensorsize[cid]
    if sensor[0] > 0 and sensor[1] > 0:
        fl_x, fl_y, pp_x, pp_y = model.cam_intrinsic[cid]
        fx, fy = fl_x / sensor[0] * w, fl_y / sensor[1] * h
        cx, cy = w / 2.0 - pp_x / sensor[0] * w, h / 2.0 - pp_y / sensor[1] * h
    else:
        fy = 0.5 * h / np.tan(np.deg2rad(model.cam_fovy[cid]) / 2.0)
        fx, cx, cy = fy, w / 2.0, h / 2.0
    # MuJoCo's pixel centres sit at half-integers: pixel (0, 0) covers [0, 1) × [0, 1).
    return CameraInfo(w, h, float(fx), float(fy), float(cx) - 0.5, float(cy) - 0.5)


def camera_id(model: mujoco.MjModel, camera: str) -> int:
    """Id of a named camera (ValueError naming the known cameras if absent)."""
    cid = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera))
    if cid < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise ValueError(f"unknown camera '{camera}' (known: {', '.join(names)})")
    return cid


def T_world_optical(data: mujoco.MjData, cid: int) -> F64:
    """Pose (4, 4) of a camera's optical frame in world."""
    T = T_from_Rt(data.cam_xmat[cid].reshape(3, 3), data.cam_xpos[cid])
    return T @ MJCAM_TO_OPTICAL


def material_lut(model: mujoco.MjModel) -> NDArray[np.uint8]:
    """Lookup (ngeom + nskin + 1,) from ``object_id + 1`` to the sensor material id
    (:class:`kittingbot.sensors.depth_noise.Material`; index 0 is the background)."""
    lut = np.zeros(model.ngeom + model.nskin + 1, np.uint8)
    metal = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, METAL_MATERIAL)
    rubber = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, RUBBER_MATERIAL)
    for g in range(model.ngeom):
        mat = model.geom_matid[g]
        if metal >= 0 and mat == metal:
            lut[g + 1] = Material.METAL
        elif rubber >= 0 and mat == rubber:
            lut[g + 1] = Material.RUBBER
        elif model.geom(g).name.startswith(("container_", "kit_box")):
            lut[g + 1] = Material.PLASTIC
    for k in range(model.nskin):
        if rubber >= 0 and model.skin_matid[k] == rubber:
            lut[model.ngeom + 1 + k] = Material.RUBBER
    return lut


@dataclass(frozen=True)
class CleanImages:
    """Noise-free render of one camera: color (h, w, 3) uint8, depth (h, w) float32 in m
    (NaN where nothing was hit), and, when asked, ``object_id`` (h, w) int32: the geom id, or
    ``ngeom + skin id`` for skins (the pipes render as skins), −1 for background."""

    color: NDArray[np.uint8]
    depth: NDArray[np.float32]
    object_id: NDArray[np.int32] | None


def object_root_bodies(model: mujoco.MjModel) -> NDArray[np.int32]:
    """Lookup (ngeom + nskin + 1,) from ``object_id + 1`` to the id of the object's root body
    (the part, the robot base, a worker…; 0 = world) — for ground-truth masks."""
    lut = np.zeros(model.ngeom + model.nskin + 1, np.int32)
    lut[1 : model.ngeom + 1] = model.body_rootid[model.geom_bodyid]
    for k in range(model.nskin):
        bone_body = model.skin_bonebodyid[model.skin_boneadr[k]]
        lut[model.ngeom + 1 + k] = model.body_rootid[bone_body]
    return lut


class CameraRenderer:
    """Renders named cameras of one model offscreen (one GL context, reused across frames)."""

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480) -> None:
        self._model = model
        self._w, self._h = width, height
        self._gl: mujoco.GLContext | None = mujoco.GLContext(width, height)
        self._gl.make_current()
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=20000)
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._zbuf = np.empty((height, width), np.float32)
        extent = model.stat.extent
        near = np.float32(model.vis.map.znear * extent)
        far = np.float32(model.vis.map.zfar * extent)
        c = -(far + near) / (far - near)
        d = -(np.float32(2) * far * near) / (far - near)
        self._c, self._d = float(-0.5 * c - 0.5), float(-0.5 * d)  # reversed-Z projection
        self._far = float(far)

    def render(self, data: mujoco.MjData, camera: str, segmentation: bool = False) -> CleanImages:
        """Clean colour and depth (one render pass), plus per-pixel geom ids when asked."""
        self._check_size(camera)
        self._cam.fixedcamid = camera_id(self._model, camera)
        self._make_current()
        mujoco.mjv_updateScene(
            self._model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._rgb, self._zbuf, self._rect, self._ctx)
        color = np.flipud(self._rgb).copy()
        z = np.flipud(self._zbuf).astype(np.float64)
        with np.errstate(divide="ignore"):
            depth = self._d / (z + self._c)
        depth[(z <= 0.0) | (depth >= 0.99 * self._far)] = np.nan
        ids = self._segment() if segmentation else None
        return CleanImages(color, depth.astype(np.float32), ids)

    def _segment(self) -> NDArray[np.int32]:
        flags = self._scene.flags
        saved = flags.copy()
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mujoco.mjr_render(self._rect, self._scene, self._ctx)
            mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
        finally:
            np.copyto(flags, saved)
        rgb = np.flipud(self._rgb).astype(np.int64)
        seg = rgb[..., 0] + (rgb[..., 1] << 8) + (rgb[..., 2] << 16)
        n = self._scene.ngeom
        lut = np.full(n + 1, -1, np.int32)
        for g in self._scene.geoms[:n]:
            if g.segid == -1:
                continue
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
            elif g.objtype == mujoco.mjtObj.mjOBJ_SKIN:
                lut[g.segid + 1] = self._model.ngeom + g.objid
        return lut[np.clip(seg, 0, n)]

    def _make_current(self) -> None:
        if self._gl is None:
            raise RuntimeError("the renderer was closed")
        self._gl.make_current()

    def _check_size(self, camera: str) -> None:
        w, h = self._model.cam_resolution[camera_id(self._model, camera)]
        if (w, h) != (self._w, self._h):
            raise ValueError(f"camera '{camera}' is {w}×{h}, renderer is {self._w}×{self._h}")

    def close(self) -> None:
        """Free the GL resources (with this renderer's own context current: freeing an MjrContext
        while another renderer's context is current corrupts that other context)."""
        if self._gl is None:
            return
        self._gl.make_current()
        self._ctx.free()
        self._gl.free()
        self._gl = None

    def __del__(self) -> None:
        # At interpreter exit EGL may already be torn down; then there is nothing left to free.
        with contextlib.suppress(Exception):
            self.close()
