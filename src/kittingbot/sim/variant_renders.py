"""Synthetic PTSS depth of a part hanging in the gripper, for the variant recognizer (paper §4.3).

:class:`VariantScene` is a small MjSpec world: the robot's ``iiwa_link_6`` subtree (link 6 and 7,
the gripper and its fingers, copied from the robot MJCF like ``sim/free_gripper.py`` copies the
gripper), one mocap body per part shape (the CAD meshes ``es1``, ``es2``, ``pipe`` and optional
outlier shapes: support specs or the CSG shapes of ``sim/outlier_shapes.py``), a floor, a
table-like box in the background and a camera with the PTSS D435 focal lengths. Every body is
placed kinematically (no physics): a part is rigidly attached at its grasp in the TCP frame.

To keep a sample cheap the camera renders only a window of the PTSS image (same focal lengths
and pixel grid as a ``WINDOW_PX`` × ``WINDOW_PX`` image centred on the optical axis, which is
aimed at the TCP with a small aiming error): the square of pixels centred on the TCP's
projection that spans ``FIELD_M`` at the TCP's depth plus ``BORDER_PX`` (a pinhole sub-image;
its ``CameraInfo`` carries the shifted principal point). Far views cost a fraction of near ones.
Views that also feed the recognizer's size check render ``WIDE_FIELD_M`` in a scene of
``WIDE_WINDOW_PX`` (the check measures the part beyond the crop).
The clean depth goes through the sensors' noise model
(:func:`~kittingbot.sensors.depth_noise.corrupt_depth` with the PTSS parameters and a material
image: the supports are metal, the pipe rubber).

Randomized per view (:func:`sample_view`): grasp offset along the plate / hose, grasp depth,
the part's swing about the closing axis, which finger holds the flange, the finger opening
(± 1 mm), the gripper's orientation (approach down ± 20°, any yaw), wrist joints 6 and 7, the
PTSS distance 0.6–1.5 m and its elevation, the background box, and the sensor noise.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.parts.cad import PIPE, SUPPORTS, SupportSpec, mesh_path, support_mesh
from kittingbot.config.robot import DEFAULT_ROBOT, load_robot
from kittingbot.core.errors import InputError
from kittingbot.core.records import CameraInfo, RGBDFrame
from kittingbot.core.transforms import R_to_quat, T_from_Rt, invert, rot_x, rot_y, rot_z
from kittingbot.sensors import depth_noise
from kittingbot.sim.cameras import CameraRenderer, T_world_optical, camera_id, principal_pixel
from kittingbot.sim.outlier_shapes import OutlierShape, outlier_mesh
from kittingbot.sim.parts import METAL_LOOK, METAL_MATERIAL, RUBBER_LOOK, RUBBER_MATERIAL

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]

WINDOW_PX = 296
"""Side (px) of the largest rendered window, centred on the optical axis: 0.29 m at the nearest
distance (f ≈ 612 px). Views nearer than ≈ 0.63 m, whose TCP-centred field would not fit, render
all of it."""
FIELD_M = 0.3
"""m, default side of the rendered field at the TCP's depth (the recognizer crops 0.28 m)."""
WIDE_FIELD_M = 0.5
"""m, field of views that also feed the size check (``perception/variants/shape.py`` measures
the part within 0.245 m of the TCP)."""
WIDE_WINDOW_PX = 520
"""Side (px) of the largest window of a scene for :data:`WIDE_FIELD_M` (0.5 m at 0.6 m)."""
BORDER_PX = 4
"""px added on each side of the field (room for the noise model's filters)."""
DISTANCE_RANGE = (0.6, 1.5)
"""m, PTSS optical centre to TCP."""
ELEVATION_RANGE = (0.15, 0.8)
"""rad, angle below the horizontal of the PTSS's line of sight to the TCP (it looks down)."""
AIM_SIGMA = 0.015
"""m, σ per axis of the point the PTSS aims at around the TCP (the pan-tilt's pointing error)."""
TILT_MAX = 0.35
"""rad, largest tilt of the approach axis from straight down."""
SWING_MAX = 0.25
"""rad, largest swing of the part about the closing axis (it turns in the pads while lifted)."""
TCP_HEIGHT = 1.2
"""m, height of the TCP above the floor while the part is inspected."""
BOX_GAP_RANGE = (0.25, 1.2)
"""m, gap along the line of sight between the TCP and the nearest possible point of the
background box (the box never occludes the part)."""
PARKED = np.array([0.0, 0.0, -50.0])
"""Where unused shapes wait (below the floor, out of every view)."""
HIDDEN_GROUP = 5
"""Geom group of the shapes not in the current view: not drawn (the renderer shows groups
0–2), so a scene with hundreds of outlier meshes renders as fast as one with three."""

_KNOWN_SHAPES = ("es1", "es2", "pipe")


@functools.lru_cache(maxsize=4096)
def _top_section(shape: OutlierShape) -> tuple[float, float, float, float, float]:
    """(x_lo, x_hi, y_lo, y_hi, z_top) m of the mesh's vertices within 15 mm of its top: where
    the fingers close."""
    v = outlier_mesh(shape).vertices
    z_top = float(v[:, 2].max())
    top = v[v[:, 2] >= z_top - 0.015]
    lo, hi = top.min(axis=0), top.max(axis=0)
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), z_top


@dataclass(frozen=True)
class ViewParams:
    """One randomized view. ``shape``: the shape's name in the scene; ``T_tcp_part`` (4, 4) the
    part in the TCP frame; ``width`` (m) finger opening; ``T_world_tcp`` (4, 4); ``q_wrist``
    (2,) rad of iiwa joints 6, 7; ``T_world_cam`` (4, 4) the window camera's optical frame;
    ``T_world_box`` (4, 4) and ``box_half`` (3,) m of the background box (``box_half`` zeros:
    none)."""

    shape: str
    T_tcp_part: F64
    width: float
    T_world_tcp: F64
    q_wrist: F64
    T_world_cam: F64
    T_world_box: F64
    box_half: F64


def _support_grasp(spec: SupportSpec, rng: np.random.Generator) -> tuple[F64, float]:
    """A top grasp across the support's top section (as ``free_gripper.support_grasp``) with a
    random offset along the plate, depth, swing and side; returns ``T_tcp_part`` and width."""
    x = rng.uniform(-0.3, 0.3) * spec.plate_length
    depth = rng.uniform(0.008, min(0.02, 0.5 * spec.plate_height))
    p = np.array([x, spec.flange_length / 2, spec.plate_height - depth])
    R_part_tcp = np.diag([-1.0, 1.0, -1.0])
    T_part_tcp = T_from_Rt(R_part_tcp, p)
    swing = T_from_Rt(rot_y(rng.uniform(-SWING_MAX, SWING_MAX)) @ rot_z(rng.normal(0, 0.03)), 0 * p)
    if rng.random() < 0.5:
        swing = swing @ T_from_Rt(rot_z(np.pi), 0 * p)
    width = spec.plate_thickness + spec.flange_length + rng.uniform(-0.001, 0.001)
    return swing @ invert(T_part_tcp), float(width)


def _shape_grasp(shape: OutlierShape, rng: np.random.Generator, stroke: float) -> tuple[F64, float]:
    """A top grasp across the top section of a procedural outlier (fingers along y), at a
    random offset along it, 8–20 mm deep, with the supports' swing; returns ``T_tcp_part`` and
    the finger opening (≤ the gripper's ``stroke``, m)."""
    x_lo, x_hi, y_lo, y_hi, z_top = _top_section(shape)
    x = (x_lo + x_hi) / 2 + rng.uniform(-0.3, 0.3) * (x_hi - x_lo)
    depth = rng.uniform(0.008, 0.02)
    p = np.array([x, (y_lo + y_hi) / 2, z_top - depth])
    T_part_tcp = T_from_Rt(np.diag([-1.0, 1.0, -1.0]), p)
    swing = T_from_Rt(rot_y(rng.uniform(-SWING_MAX, SWING_MAX)) @ rot_z(rng.normal(0, 0.03)), 0 * p)
    if rng.random() < 0.5:
        swing = swing @ T_from_Rt(rot_z(np.pi), 0 * p)
    width = min(y_hi - y_lo + rng.uniform(-0.001, 0.001), stroke)
    return swing @ invert(T_part_tcp), float(width)


def _pipe_grasp(rng: np.random.Generator) -> tuple[F64, float]:
    """A top grasp across the hose (as ``free_gripper.pipe_grasp``) at a random arc length."""
    c = PIPE.centerline(201)
    k = int(rng.integers(20, 181))
    t = c[k + 1] - c[k - 1]
    t /= np.linalg.norm(t)
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, t)
    R_pipe_tcp = np.column_stack([np.cross(y, z), y, z])
    T_pipe_tcp = T_from_Rt(R_pipe_tcp, c[k] + np.array([0.0, 0.0, 0.012]))
    swing = T_from_Rt(rot_y(rng.uniform(-2 * SWING_MAX, 2 * SWING_MAX)), np.zeros(3))
    return swing @ invert(T_pipe_tcp), float(PIPE.outer_diameter + rng.uniform(-0.002, 0.0))


def _look_at(p_cam: F64, target: F64) -> F64:
    """Optical frame (z forward, x right, y down) at ``p_cam`` looking at ``target``, no roll."""
    z = target - p_cam
    z /= np.linalg.norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    return T_from_Rt(np.column_stack([x, np.cross(z, x), z]), p_cam)


def sample_view(
    shape: str,
    rng: np.random.Generator,
    specs: Mapping[str, SupportSpec | OutlierShape] | None = None,
    robot: str = DEFAULT_ROBOT,
) -> ViewParams:
    """Random view of ``shape`` ("es1", "es2", "pipe" or a distractor code in ``specs``) held by
    the gripper of the ``robot`` description."""
    all_specs: dict[str, SupportSpec | OutlierShape] = {**SUPPORTS, **(specs or {})}
    spec = all_specs.get(shape)
    if shape == "pipe":
        T_tcp_part, width = _pipe_grasp(rng)
    elif isinstance(spec, SupportSpec):
        T_tcp_part, width = _support_grasp(spec, rng)
    elif isinstance(spec, OutlierShape):
        T_tcp_part, width = _shape_grasp(spec, rng, load_robot(robot).gripper.stroke_m)
    else:
        raise InputError(f"unknown shape {shape!r}; known: pipe, {', '.join(all_specs)}")
    tilt = rng.uniform(0.0, TILT_MAX)
    phi = rng.uniform(-np.pi, np.pi)
    R_down = rot_z(phi) @ rot_x(tilt) @ rot_z(-phi) @ rot_x(np.pi)
    R_world_tcp = R_down @ rot_z(rng.uniform(-np.pi, np.pi))
    p_tcp = np.array([0.0, 0.0, TCP_HEIGHT])
    T_world_tcp = T_from_Rt(R_world_tcp, p_tcp)
    d = rng.uniform(*DISTANCE_RANGE)
    el, az = rng.uniform(*ELEVATION_RANGE), rng.uniform(-np.pi, np.pi)
    view_dir = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
    p_cam = p_tcp - d * view_dir
    T_world_cam = _look_at(p_cam, p_tcp + rng.normal(0.0, AIM_SIGMA, 3))
    if rng.random() < 0.6:
        half = np.array([rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.6), rng.uniform(0.02, 0.4)])
        behind = p_tcp + (rng.uniform(*BOX_GAP_RANGE) + np.linalg.norm(half)) * view_dir
        T_world_box = T_from_Rt(rot_z(rng.uniform(-np.pi, np.pi)), behind)
    else:
        half = np.zeros(3)
        T_world_box = T_from_Rt(np.eye(3), PARKED)
    q = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)])
    return ViewParams(shape, T_tcp_part, width, T_world_tcp, q, T_world_cam, T_world_box, half)


@dataclass(frozen=True)
class VariantView:
    """A rendered view: ``frame`` the noisy window of the PTSS image (depth in m, NaN holes;
    ``frame.T_world_cam`` the optical frame; colour is not rendered: zeros), ``T_world_tcp``
    (4, 4) the TCP as the robot's forward kinematics reports it, ``params`` the view's truth."""

    frame: RGBDFrame
    T_world_tcp: F64
    params: ViewParams


class _DepthIdRenderer(CameraRenderer):
    """One segmentation pass that returns metric depth and per-pixel geom ids together (half
    the cost of :meth:`CameraRenderer.render` with ``segmentation``; no colour image)."""

    def depth_ids(
        self, data: mujoco.MjData, camera: str, side: int
    ) -> tuple[F32, NDArray[np.int32]]:
        """Depth (side, side) float32 in m (NaN: nothing hit) and geom ids, −1 background, of
        ``camera`` whose model resolution is ``side`` × ``side`` (≤ the renderer's size)."""
        if tuple(self._model.cam_resolution[camera_id(self._model, camera)]) != (side, side):
            raise ValueError(f"camera '{camera}' is not {side}×{side}")
        if side > min(self._w, self._h):
            raise ValueError(f"a {side}×{side} view exceeds the {self._w}×{self._h} renderer")
        self._rect = mujoco.MjrRect(0, 0, side, side)
        self._rgb = np.empty((side, side, 3), np.uint8)
        self._zbuf = np.empty((side, side), np.float32)
        self._cam.fixedcamid = camera_id(self._model, camera)
        self._make_current()
        mujoco.mjv_updateScene(
            self._model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._rgb, self._zbuf, self._rect, self._ctx)
        z = np.flipud(self._zbuf).astype(np.float64)
        with np.errstate(divide="ignore"):
            depth = self._d / (z + self._c)
        depth[(z <= 0.0) | (depth >= 0.99 * self._far)] = np.nan
        rgb = np.flipud(self._rgb).astype(np.int64)
        seg = rgb[..., 0] + (rgb[..., 1] << 8) + (rgb[..., 2] << 16)
        n = self._scene.ngeom
        lut = np.full(n + 1, -1, np.int32)
        for g in self._scene.geoms[:n]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        return depth.astype(np.float32), lut[np.clip(seg, 0, n)]


class VariantScene:
    """The render world (see module docstring) with one renderer; not thread-safe."""

    CAMERA = "variant_cam"

    def __init__(
        self,
        distractors: tuple[SupportSpec | OutlierShape, ...] = (),
        window_px: int = WINDOW_PX,
        robot: str = DEFAULT_ROBOT,
    ) -> None:
        self.robot = load_robot(robot)
        self.distractors = {s.code: s for s in distractors}
        self.window_px = window_px
        with warnings.catch_warnings():  # names are kept as in the robot MJCF on purpose
            warnings.filterwarnings("ignore", message="Attach")
            self.model = self._build().compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._mocap = {
            m.body(i).name: int(m.body_mocapid[i]) for i in range(m.nbody) if m.body_mocapid[i] >= 0
        }
        self._wrist = self.robot.arm.joint_names[-2:]
        fingers = self.robot.gripper.finger_joints
        self._qadr = {j: int(m.jnt_qposadr[m.joint(j).id]) for j in (*self._wrist, *fingers)}
        self._tcp = m.site(self.robot.arm.tip).id
        self._shape_geom = {
            name: m.geom(f"shape_{name}_visual").id for name in (*_KNOWN_SHAPES, *self.distractors)
        }
        self._shown: str | None = None
        self._cid = camera_id(m, self.CAMERA)
        self._box_geom = m.geom("background_box").id
        self._renderer = _DepthIdRenderer(m, window_px, window_px)
        self._material_lut = self._materials()

    @property
    def info(self) -> CameraInfo:
        """Intrinsics of the largest window (PTSS focal lengths, principal point centred);
        each view renders a sub-window of it (:meth:`window_info`)."""
        n = self.window_px
        c = (n - 1) / 2.0
        i = self.robot.scene_camera.info
        return CameraInfo(n, n, i.fx, i.fy, c, c)

    def _build(self) -> mujoco.MjSpec:
        spec = mujoco.MjSpec()
        spec.modelname = "variant_renders"
        spec.visual.map.znear = 0.01
        spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, self.window_px)
        spec.visual.global_.offheight = max(spec.visual.global_.offheight, self.window_px)
        spec.stat.extent = 4.0
        spec.add_material(name=METAL_MATERIAL, **METAL_LOOK)
        spec.add_material(name=RUBBER_MATERIAL, **RUBBER_LOOK)
        wb = spec.worldbody
        wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
        box = wb.add_body(name="background", mocap=True, pos=PARKED)
        box.add_geom(
            name="background_box",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.3, 0.3, 0.3],
            rgba=[0.62, 0.47, 0.32, 1.0],
        )
        robot = mujoco.MjSpec.from_file(str(self.robot.model_path))
        arm = wb.add_body(name="arm", mocap=True)
        arm.add_frame().attach_body(robot.body(self.robot.arm.bodies[-2]))  # the wrist on
        for name in _KNOWN_SHAPES:
            mesh = spec.add_mesh(name=f"mesh_{name}", file=str(mesh_path(name)))
            mat = RUBBER_MATERIAL if name == "pipe" else METAL_MATERIAL
            self._add_shape(spec, name, mesh.name, mat)
        for code, s in self.distractors.items():
            tm = support_mesh(s) if isinstance(s, SupportSpec) else outlier_mesh(s)
            mesh = spec.add_mesh(name=f"mesh_{code}")
            mesh.uservert = np.asarray(tm.vertices, dtype=np.float64).ravel().tolist()
            mesh.userface = np.asarray(tm.faces, dtype=np.int32).ravel().tolist()
            self._add_shape(spec, code, mesh.name, METAL_MATERIAL)
        cam_body = wb.add_body(name="camera", mocap=True)
        info = self.info
        ppx, ppy = principal_pixel(info)
        cam_body.add_camera(
            name=self.CAMERA,
            resolution=[self.window_px, self.window_px],
            sensor_size=[self.window_px * 1e-5, self.window_px * 1e-5],
            focal_pixel=[info.fx, info.fy],
            principal_pixel=[ppx, ppy],
        )
        return spec

    @staticmethod
    def _add_shape(spec: mujoco.MjSpec, name: str, mesh: str, material: str) -> None:
        body = spec.worldbody.add_body(name=f"shape_{name}", mocap=True, pos=PARKED)
        body.add_geom(
            name=f"shape_{name}_visual",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh,
            material=material,
            contype=0,
            conaffinity=0,
            group=HIDDEN_GROUP,
        )

    def _materials(self) -> NDArray[np.uint8]:
        m = self.model
        lut = np.zeros(m.ngeom + m.nskin + 1, np.uint8)
        metal = m.material(METAL_MATERIAL).id
        rubber = m.material(RUBBER_MATERIAL).id
        lut[1 : m.ngeom + 1][m.geom_matid == metal] = depth_noise.Material.METAL
        lut[1 : m.ngeom + 1][m.geom_matid == rubber] = depth_noise.Material.RUBBER
        return lut

    def _set_mocap(self, body: str, T: F64) -> None:
        k = self._mocap[body]
        self.data.mocap_pos[k] = T[:3, 3]
        self.data.mocap_quat[k] = R_to_quat(T[:3, :3])

    def _T_world_tcp(self) -> F64:
        d = self.data
        return T_from_Rt(d.site_xmat[self._tcp].reshape(3, 3).copy(), d.site_xpos[self._tcp].copy())

    def pose(self, v: ViewParams) -> None:
        """Place gripper, wrist, part, background and camera for view ``v``."""
        if v.shape not in (*_KNOWN_SHAPES, *self.distractors):
            raise InputError(f"shape {v.shape!r} is not in this scene")
        m, d = self.model, self.data
        d.qpos[self._qadr[self._wrist[0]]] = v.q_wrist[0]
        d.qpos[self._qadr[self._wrist[1]]] = v.q_wrist[1]
        for j in self.robot.gripper.finger_joints:
            d.qpos[self._qadr[j]] = v.width / 2
        self._set_mocap("arm", np.eye(4))
        mujoco.mj_kinematics(m, d)
        T_arm_tcp = self._T_world_tcp()
        self._set_mocap("arm", v.T_world_tcp @ invert(T_arm_tcp))
        if self._shown is not None:
            self._set_mocap(f"shape_{self._shown}", T_from_Rt(np.eye(3), PARKED))
            m.geom_group[self._shape_geom[self._shown]] = HIDDEN_GROUP
        self._set_mocap(f"shape_{v.shape}", v.T_world_tcp @ v.T_tcp_part)
        m.geom_group[self._shape_geom[v.shape]] = 0
        self._shown = v.shape
        m.geom_size[self._box_geom] = np.where(v.box_half > 0, v.box_half, 0.01)
        self._set_mocap("background", v.T_world_box)
        self._set_mocap("camera", v.T_world_cam @ np.diag([1.0, -1.0, -1.0, 1.0]))
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)

    def window_info(
        self, T_world_cam: F64, T_world_tcp: F64, field_m: float = FIELD_M
    ) -> CameraInfo:
        """Intrinsics of the sub-window of :attr:`info` rendered for a TCP at ``T_world_tcp``
        seen from the optical frame ``T_world_cam`` (both (4, 4), world): ``field_m`` at the
        TCP's depth plus ``BORDER_PX``, centred on the TCP's pixel; the whole window when the
        TCP is behind the camera or the sub-window would not be smaller."""
        full = self.info
        p_cam = (invert(T_world_cam) @ T_world_tcp[:, 3])[:3]
        half = BORDER_PX + int(np.ceil(full.fx * field_m / max(p_cam[2], 1e-9) / 2))
        if p_cam[2] <= 0.0 or 2 * half + 1 >= self.window_px:
            return full
        uv = full.project(p_cam[None, :])[0]
        u0, v0 = round(uv[0]) - half, round(uv[1]) - half
        side = 2 * half + 1
        return CameraInfo(side, side, full.fx, full.fy, full.cx - u0, full.cy - v0)

    def _set_window(self, info: CameraInfo) -> None:
        """Give the model's camera the intrinsics ``info`` (pixel pitch 10 µm)."""
        k = 1e-5
        ppx, ppy = principal_pixel(info)
        m = self.model
        m.cam_resolution[self._cid] = [info.width, info.height]
        m.cam_sensorsize[self._cid] = [info.width * k, info.height * k]
        m.cam_intrinsic[self._cid] = [info.fx * k, info.fy * k, ppx * k, ppy * k]

    def render(
        self,
        v: ViewParams,
        rng: np.random.Generator,
        noisy: bool = True,
        field_m: float = FIELD_M,
    ) -> VariantView:
        """Render view ``v`` (the sub-window of :meth:`window_info` for ``field_m``); with
        ``noisy`` the depth goes through the PTSS noise model."""
        self.pose(v)
        T_cam = T_world_optical(self.data, self._cid)
        info = self.window_info(T_cam, self._T_world_tcp(), field_m)
        self._set_window(info)
        depth, ids = self._renderer.depth_ids(self.data, self.CAMERA, info.width)
        if noisy:
            material = self._material_lut[ids + 1]
            depth = depth_noise.corrupt_depth(
                depth,
                info,
                rng,
                depth_noise.camera_model(self.robot.scene_camera.noise).depth,
                material,
            )
        color = np.zeros((*depth.shape, 3), np.uint8)
        frame = RGBDFrame(color, depth, info, T_cam, 0.0, self.CAMERA)
        return VariantView(frame, self._T_world_tcp(), v)

    def close(self) -> None:
        """Free the renderer."""
        self._renderer.close()


__all__ = [
    "BORDER_PX",
    "DISTANCE_RANGE",
    "FIELD_M",
    "WIDE_FIELD_M",
    "WIDE_WINDOW_PX",
    "WINDOW_PX",
    "VariantScene",
    "VariantView",
    "ViewParams",
    "sample_view",
]
