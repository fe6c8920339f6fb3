"""Ground truth of the kit (benchmarks and the demo's verdict only): which parts lie in which of
the robot's kit compartments, and which are still in their containers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.transforms import invert, transform_points
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.world import World

F64 = NDArray[np.float64]

ABOVE_RIM_M = 0.05
"""m: a part whose centre is at most this far above a kit box's rim (and inside its outline)
counts as in it (a long pipe rests on the rims)."""


@dataclass(frozen=True)
class PartTruth:
    """Where one part is: its ``kind``, the container it started in, and ``kit_slot`` (1-based
    compartment it lies in, 0 if none)."""

    body: str
    kind: str
    container: str
    kit_slot: int
    position_world: F64


def _part_centre(sim: Simulation, world: World, body: str) -> F64:
    for pipe in world.pipes:
        if pipe.body_name == body:
            return np.mean([sim.body_pose(s)[:3, 3] for s in pipe.segments], axis=0)
    return sim.body_pose(body)[:3, 3]


def part_truths(sim: Simulation, world: World) -> tuple[PartTruth, ...]:
    """Every part of the world with the kit compartment it lies in now (0: none)."""
    kit = world.robot.kit
    boxes = [invert(sim.body_pose(b)) for b in kit.boxes]
    half = np.array(kit.outer_m[:2]) / 2
    out = []
    for c in world.containers:
        for body in c.part_bodies:
            p = _part_centre(sim, world, body)
            slot = 0
            for k, T_box_world in enumerate(boxes, start=1):
                q = transform_points(T_box_world, p[None])[0]
                inside = bool(np.all(np.abs(q[:2]) <= half))
                if inside and -kit.floor_below_rim_m - 0.02 <= q[2] <= ABOVE_RIM_M:
                    slot = k
            out.append(PartTruth(body, c.part_kind, c.name, slot, p))
    return tuple(out)


def kit_contents(sim: Simulation, world: World) -> dict[int, tuple[str, ...]]:
    """Part kinds per kit compartment (1-based), from the twin's ground truth."""
    contents: dict[int, list[str]] = {k: [] for k in range(1, len(world.robot.kit.boxes) + 1)}
    for t in part_truths(sim, world):
        if t.kit_slot:
            contents[t.kit_slot].append(t.kind)
    return {k: tuple(v) for k, v in contents.items()}
