"""Noisy wrist-camera frames of a :class:`FreeGripperWorld`, with per-part ground-truth masks.

The free gripper carries the robot's ``wrist_rgbd`` camera. :class:`WristCamera` puts the gripper
at a TCP pose (kinematically, at rest: the arm holding still for the picture), renders colour,
depth and segmentation in one pass and corrupts colour and depth with the wrist camera's noise
model, material per pixel as in ``sim/simulation.py``. The frame's ``T_world_cam`` is the optical
frame where the camera actually is (the robot knows it from its joint encoders). The masks (one
per part body, from the segmentation render) are ground truth: benchmarks and tests only.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import TracebackType

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.config.robot import load_robot
from kittingbot.core.records import CameraInfo, RGBDFrame
from kittingbot.core.transforms import R_to_quat, invert
from kittingbot.sensors import depth_noise
from kittingbot.sim.cameras import (
    CameraRenderer,
    T_world_optical,
    camera_id,
    camera_info,
    material_lut,
    object_root_bodies,
)
from kittingbot.sim.free_gripper import FreeGripperWorld

F64 = NDArray[np.float64]
B8 = NDArray[np.bool_]


@dataclass(frozen=True)
class WristView:
    """One wrist frame: ``frame`` (noisy RGB-D, ``T_world_cam`` the optical frame in world) and
    ``masks``: part body name → (h, w) bool, the pixels where that part is the nearest surface
    (ground truth)."""

    frame: RGBDFrame
    masks: dict[str, B8]


def place_tcp(world: FreeGripperWorld, T_world_tcp: F64) -> None:
    """Put the free gripper (and its mocap target) at a TCP pose (4, 4) at rest, kinematically."""
    m, d = world.model, world.data
    T = np.asarray(T_world_tcp, dtype=float) @ invert(world.T_gripper_tcp)
    mocap = int(m.body_mocapid[m.body("gripper_target").id])
    d.mocap_pos[mocap], d.mocap_quat[mocap] = T[:3, 3], R_to_quat(T[:3, :3])
    qa = int(m.jnt_qposadr[m.joint("gripper_free").id])
    d.qpos[qa : qa + 3], d.qpos[qa + 3 : qa + 7] = T[:3, 3], R_to_quat(T[:3, :3])
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)


class WristCamera:
    """The wrist camera of a free-gripper world (one offscreen renderer; close it, or use
    ``with``)."""

    def __init__(self, world: FreeGripperWorld) -> None:
        self.world = world
        self.spec = load_robot(world.params.robot).wrist_camera
        self.info: CameraInfo = camera_info(world.model, self.spec.name)
        self._cid = camera_id(world.model, self.spec.name)
        self._noise = depth_noise.camera_model(self.spec.noise)
        self._renderer = CameraRenderer(world.model)
        self._material = material_lut(world.model)
        self._roots = object_root_bodies(world.model)

    def T_world_cam(self) -> F64:
        """Where the camera's optical frame is now (4, 4)."""
        return T_world_optical(self.world.data, self._cid)

    def capture(self, T_world_tcp: F64, rng: np.random.Generator) -> WristView:
        """Move the gripper to ``T_world_tcp`` (4, 4) and take one noisy frame."""
        world = self.world
        place_tcp(world, T_world_tcp)
        clean = self._renderer.render(world.data, self.spec.name, segmentation=True)
        assert clean.object_id is not None
        material = self._material[clean.object_id + 1]
        color, depth = depth_noise.corrupt_rgbd(
            clean.color, clean.depth, self.info, rng, self._noise, material
        )
        roots = self._roots[clean.object_id + 1]
        masks = {p.body: roots == world.model.body(p.body).id for p in world.parts}
        frame = RGBDFrame(
            color, depth, self.info, self.T_world_cam(), float(world.data.time), self.spec.name
        )
        return WristView(frame, masks)

    def close(self) -> None:
        """Release the renderer."""
        self._renderer.close()

    def __enter__(self) -> WristCamera:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


__all__ = ["WristCamera", "WristView", "place_tcp"]
