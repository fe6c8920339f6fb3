"""Is there a part in a kit compartment? Judged from depth points (the wrist camera's, after the
release), so the mission reports a part as kitted only when it sees it there.

The compartment is given by ``T_world_slot`` (the inner floor centre, x along its length, z up)
and its inner size. Points inside the inner outline (kept ``wall_margin`` off the walls, whose
own points and mixed pixels lie there) are *seen*; those between ``min_height`` above the floor
and ``above_rim`` above the rim (a long pipe rests on the rims) — and below a given ceiling,
under the camera's own fingers — are *content*. Each compartment
takes one part (the plan's slots are unique), so the compartment is empty before the place.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.transforms import invert, transform_points

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class CompartmentParams:
    """Thresholds (m, point counts of the sampled cloud).

    ``min_seen``: fewer points inside the outline means the compartment was not in view (no
    verdict). ``min_content``: content points that make the compartment occupied.
    """

    wall_margin: float = 0.012
    min_height: float = 0.015
    above_rim: float = 0.08
    min_seen: int = 150
    min_content: int = 40


@dataclass(frozen=True)
class CompartmentView:
    """What the points showed: ``seen`` points inside the outline, ``content`` of them above the
    floor, ``top_m`` the highest content point above the floor (0 if none), and the verdicts."""

    seen: int
    content: int
    top_m: float
    in_view: bool
    occupied: bool


def look_into_compartment(
    points_world: F64,
    T_world_slot: F64,
    inner_size: tuple[float, float],
    depth: float,
    ceiling: float = np.inf,
    params: CompartmentParams | None = None,
) -> CompartmentView:
    """Judge the compartment at ``T_world_slot`` (4, 4) of inner ``(length, width)`` m and
    ``depth`` m (floor to rim) from ``points_world`` (k, 3) m; ``ceiling`` m above the floor:
    nothing above it counts (e.g. the gripper's fingers, seen by the wrist camera)."""
    p = params or CompartmentParams()
    q = transform_points(invert(T_world_slot), np.asarray(points_world, float).reshape(-1, 3))
    half = np.array(inner_size) / 2 - p.wall_margin
    top = min(depth + p.above_rim, ceiling)
    inside = np.all(np.abs(q[:, :2]) <= half, axis=1) & (q[:, 2] <= top)
    z = q[inside, 2]
    above = z[z >= p.min_height]
    seen, content = int(inside.sum()), int(above.size)
    in_view = seen >= p.min_seen
    return CompartmentView(
        seen=seen,
        content=content,
        top_m=float(above.max()) if content else 0.0,
        in_view=in_view,
        occupied=in_view and content >= p.min_content,
    )
