"""Picking poses: where the base stands to pick from a container, derived from the scenario.

For each container the base faces ("front") the edge of its table top nearest to the container's
nominal centre, ``gap`` m away from the edge, with the arm's mounting point on the line from the
edge to the container (the arm is on the base's x axis). Edges where the base, or its staging pose
``backoff`` m behind, would come closer than ``clearance`` to a wall or another table are skipped
(e.g. a table's back against the wall). The nominal placement is used: the container's placement
noise is for perception to find, not known to the navigation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.schema import Scenario
from kittingbot.core.errors import InputError
from kittingbot.navigation.docking import pose_at_edge, segments_from_boxes, staging_pose
from kittingbot.navigation.records import Footprint
from kittingbot.navigation.scenario_map import table_boxes

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class PickingPose:
    """The base pose for picking from one container.

    pose_world (3,): base pose x, y in m, yaw in rad (world frame). approach_base (2,): unit
    direction in the base frame along which the base moves into the pose (for
    ``Navigator.set_goal(pose_world, dock=True, approach_base=...)``). edge_world (2, 2): the table
    top's edge it faces, m. gap_m: distance of the base's front from that edge. reach_m:
    horizontal distance from the arm's first axis to the container's nominal centre.
    """

    container: str
    table: str
    pose_world: F64
    approach_base: tuple[float, float]
    edge_world: F64
    gap_m: float
    reach_m: float


def _rect_corners(center: F64, half: F64, yaw: float) -> F64:
    c, s = np.cos(yaw), np.sin(yaw)
    q = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64) * half
    return np.asarray(center + q @ np.array([[c, s], [-s, c]]), dtype=np.float64)


def _overlap(a: F64, b: F64) -> bool:
    """Separating-axis test of two convex quadrilaterals (4, 2) given by their corners."""
    for poly in (a, b):
        for k in range(4):
            e = poly[(k + 1) % 4] - poly[k]
            n = np.array([-e[1], e[0]])
            pa, pb = a @ n, b @ n
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return False
    return True


def _fits(scenario: Scenario, pose: F64, half: F64, skip_table: int) -> bool:
    """Whether the base rectangle (half extents ``half``) at ``pose`` is inside the room and off
    every table but ``skip_table``."""
    corners = _rect_corners(pose[:2], half, float(pose[2]))
    sx, sy = scenario.room.size_m
    if np.any(np.abs(corners[:, 0]) > 0.5 * sx) or np.any(np.abs(corners[:, 1]) > 0.5 * sy):
        return False
    tc, ts, ty = table_boxes(scenario)
    return not any(
        _overlap(corners, _rect_corners(tc[k], 0.5 * ts[k], float(ty[k])))
        for k in range(len(tc))
        if k != skip_table
    )


def picking_pose(
    scenario: Scenario,
    container: str,
    gap: float = 0.05,
    clearance: float = 0.1,
    backoff: float = 0.15,
    footprint: Footprint | None = None,
) -> PickingPose:
    """The picking pose for ``container`` (see the module docstring); InputError if no edge of
    its table leaves room for the base."""
    robot = scenario.robot.description
    fp = footprint or Footprint.of(robot.base)
    mount_x = robot.arm.mount_in_base_m[0]  # the arm's first axis in the base frame, m
    c = scenario.container(container)
    names = [t.name for t in scenario.tables]
    k_table = names.index(c.table)
    tc, ts, ty = table_boxes(scenario)
    edges = segments_from_boxes(tc[k_table], ts[k_table], ty[k_table : k_table + 1])
    p_box = scenario.T_world_container(container)[:2, 3]
    half = np.array([0.5 * fp.length, 0.5 * fp.width]) + clearance
    order = []
    for e in edges:
        t = e[1] - e[0]
        length = float(np.linalg.norm(t))
        t /= length
        n = np.array([t[1], -t[0]])  # outward normal (right of a → b)
        mid = 0.5 * (e[0] + e[1])
        along = float(np.clip((p_box - mid) @ t, -0.5 * length, 0.5 * length))
        order.append((float((mid - p_box) @ n), along, e))
    for _, along, e in sorted(order, key=lambda o: o[0]):
        pose, approach = pose_at_edge(e, gap, along, "front", footprint=fp)
        stage = staging_pose(pose, approach, backoff)
        if _fits(scenario, pose, half, k_table) and _fits(scenario, stage, half, k_table):
            mount = pose[:2] + mount_x * np.array([np.cos(pose[2]), np.sin(pose[2])])
            return PickingPose(
                container,
                c.table,
                pose,
                approach,
                e.copy(),
                gap,
                float(np.linalg.norm(p_box - mount)),
            )
    raise InputError(
        f"scenario '{scenario.name}': no edge of table '{c.table}' leaves room for the base to "
        f"pick from container '{container}' ({clearance:g} m clearance to walls and tables)"
    )


def picking_poses(
    scenario: Scenario, gap: float = 0.05, clearance: float = 0.1
) -> tuple[PickingPose, ...]:
    """The picking pose of every container, in scenario order."""
    return tuple(picking_pose(scenario, c.name, gap, clearance) for c in scenario.containers)
