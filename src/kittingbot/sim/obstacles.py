"""Unforeseen obstacles for tests and benchmarks: boxes, a worker's arm reaching in, a person
walking by, inserted into a running twin at a given time.

Each obstacle is a mocap body ``obstacle_<name>`` added to the world spec at build time and
parked far outside the room until its time comes; :class:`ObstacleDriver` moves the bodies
every control period as the sim clock advances, so the robot's sensors see them appear and
move. Benchmark-only (ground
truth lives here, never in the algorithms).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.config.schema import Scenario
from kittingbot.core.transforms import R_to_quat
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.world import World, build_world

F64 = NDArray[np.float64]

PARK = np.array([50.0, 50.0, -5.0])
"""m: where obstacles wait (outside the room, below the floor: no sensor sees them)."""
OBSTACLE_RGBA = (0.85, 0.75, 0.2, 1.0)
PERSON_RADIUS = 0.22  # m, torso (assumption: shoulder breadth ≈ 0.45 m, DIN 33402-2)
PERSON_HALF_HEIGHT = 0.65  # m, capsule half length: 0.22 + 0.65 + 0.65 + 0.22 ≈ 1.74 m stature
ARM_RADIUS = 0.045  # m (as the twin's workers)
ARM_HALF_LENGTH = 0.35  # m


@dataclass(frozen=True)
class Obstacle:
    """An obstacle's geometry and motion (world frame, m, s).

    ``kind``: ``"box"`` (half sizes ``size`` (3,)), ``"arm"`` (a capsule along its motion,
    radius/half length ``size[:2]``) or ``"person"`` (a standing capsule, radius/half height
    ``size[:2]``). It appears at ``t_appear`` at ``p_start`` (3,) (the centre) and moves in a
    straight line to ``p_end`` (3,) at ``speed`` m/s (0: stays); with a finite ``hold_s`` it
    goes back to ``p_start`` after ``hold_s`` s at ``p_end`` and then disappears (an arm
    reaching in, the worker it belongs to).
    """

    name: str
    kind: str
    size: F64
    t_appear: float
    p_start: F64
    p_end: F64
    speed: float = 0.0
    hold_s: float = float("inf")

    def position(self, t: float) -> F64:
        """Centre (3,) m at sim time ``t`` (``PARK`` before it appears)."""
        if t < self.t_appear:
            return PARK.copy()
        u = t - self.t_appear
        d = self.p_end - self.p_start
        L = float(np.linalg.norm(d))
        if self.speed <= 0 or L < 1e-9:
            return self.p_start.copy()
        t_move = L / self.speed
        if u <= t_move:
            return self.p_start + d * (u / t_move)
        if not np.isfinite(self.hold_s):
            return self.p_end.copy()
        u -= t_move + self.hold_s
        if u <= 0:
            return self.p_end.copy()
        if u <= t_move:
            return self.p_end - d * (u / t_move)
        return PARK.copy()

    def R_world(self) -> F64:
        """Orientation (3, 3): an arm's capsule axis (z) along its motion."""
        if self.kind != "arm":
            return np.eye(3)
        z = self.p_end - self.p_start
        z = z / max(float(np.linalg.norm(z)), 1e-9)
        x = np.cross([0.0, 0.0, 1.0], z)
        if np.linalg.norm(x) < 1e-6:
            x = np.array([1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        return np.stack([x, np.cross(z, x), z], axis=1)

    def segment(self, t: float) -> tuple[F64, F64, float]:
        """The obstacle as a swept sphere: segment end points (3,) each and radius (m); a box
        by its bounding sphere."""
        c = self.position(t)
        if self.kind == "box":
            return c, c, float(np.linalg.norm(self.size))
        axis = self.R_world()[:, 2] * self.size[1]
        return c - axis, c + axis, float(self.size[0])


def add_obstacle_bodies(spec: mujoco.MjSpec, obstacles: list[Obstacle]) -> None:
    """Add one parked mocap body with its geom per obstacle to ``spec``."""
    for ob in obstacles:
        body = spec.worldbody.add_body(name=f"obstacle_{ob.name}", pos=list(PARK), mocap=True)
        if ob.kind == "box":
            kind, size = mujoco.mjtGeom.mjGEOM_BOX, list(ob.size)
        elif ob.kind in ("arm", "person"):
            kind, size = mujoco.mjtGeom.mjGEOM_CAPSULE, [ob.size[0], ob.size[1], 0.0]
        else:
            raise ValueError(f"unknown obstacle kind '{ob.kind}' (box, arm or person)")
        body.add_geom(name=f"obstacle_{ob.name}", type=kind, size=size, rgba=list(OBSTACLE_RGBA))


def add_parked_boxes(spec: mujoco.MjSpec, prefix: str, half_sizes: F64) -> None:
    """Add parked mocap boxes ``<prefix>_<k>`` with half sizes (k, 3) in m (e.g. table clutter,
    placed per episode with :meth:`Simulation.move_mocap`)."""
    for k, half in enumerate(np.asarray(half_sizes, dtype=float)):
        body = spec.worldbody.add_body(name=f"{prefix}_{k}", mocap=True, pos=list(PARK))
        body.add_geom(
            name=f"{prefix}_{k}_box",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(half),
            rgba=[0.35, 0.5, 0.7, 1.0],
        )


def add_parked_person(spec: mujoco.MjSpec, name: str, radius: float, height: float) -> None:
    """Add a parked mocap person ``name``: one upright capsule of ``radius`` standing ``height``
    m tall on its body origin (placed with :meth:`Simulation.move_mocap` at floor height)."""
    body = spec.worldbody.add_body(name=name, mocap=True, pos=list(PARK))
    body.add_geom(
        name=f"{name}_torso",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, radius, 0, 0, height - radius],
        size=[radius, 0, 0],
        rgba=[0.8, 0.4, 0.2, 1.0],
    )


def parked_clutter_and_person(
    prefix: str, half_sizes: F64, person: str, radius: float, height: float
) -> Callable[[mujoco.MjSpec], None]:
    """A ``build_world(extend_spec=...)`` hook adding parked clutter boxes and one person."""

    def extend(spec: mujoco.MjSpec) -> None:
        add_parked_boxes(spec, prefix, half_sizes)
        add_parked_person(spec, person, radius, height)

    return extend


def build_world_with_obstacles(
    scenario: Scenario, obstacle_slots: list[Obstacle], seed: int | None = None
) -> World:
    """The scenario's world with the obstacles' mocap bodies added (parked). The slots fix names
    and geometry; motions can be swapped per episode with :meth:`ObstacleRobot.set_obstacles` as
    long as names and geometry match."""
    return build_world(
        scenario, seed, extend_spec=lambda spec: add_obstacle_bodies(spec, obstacle_slots)
    )


class ObstacleDriver:
    """Moves the obstacles' mocap bodies of a :class:`Simulation` as its clock advances."""

    def __init__(self, sim: Simulation, obstacles: list[Obstacle]) -> None:
        self.sim = sim
        self.set_obstacles(obstacles)

    def set_obstacles(self, obstacles: list[Obstacle]) -> None:
        """Use these motions (bodies ``obstacle_<name>`` must exist) and place them now."""
        m = self.sim.model
        self.obstacles = list(obstacles)
        self._mocap = [int(m.body_mocapid[m.body(f"obstacle_{o.name}").id]) for o in obstacles]
        self.place(self.sim.time)
        mujoco.mj_forward(m, self.sim.data)

    def place(self, t: float) -> None:
        """Put every obstacle where it is at sim time ``t``."""
        d = self.sim.data
        for ob, k in zip(self.obstacles, self._mocap, strict=True):
            d.mocap_pos[k] = ob.position(t)
            d.mocap_quat[k] = R_to_quat(ob.R_world())

    def step(self, seconds: float) -> None:
        """Advance the sim by ``seconds`` (whole control periods), moving the obstacles."""
        dt = self.sim.dt_control
        for _ in range(int(np.ceil(seconds / dt - 1e-9))):
            self.place(self.sim.time)
            self.sim.step(dt)
