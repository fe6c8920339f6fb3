"""Picking poses and navigation maps derived from scenarios; keep-out zones the scanners miss;
the moving-obstacle tracker."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.assets.tables import TABLE_LEG_INSET_M, TABLE_LEG_RADIUS_M
from kittingbot.config import apply_overrides, load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.errors import InputError
from kittingbot.navigation.docking import segments_from_boxes
from kittingbot.navigation.local_planner import LocalPlanner
from kittingbot.navigation.localization import build_likelihood_field
from kittingbot.navigation.navigator import Navigator, points_near_base
from kittingbot.navigation.picking import picking_pose, picking_poses
from kittingbot.navigation.records import CommandMode, Footprint, MotionLimits, Path2D
from kittingbot.navigation.scenario_map import build_scenario_map
from kittingbot.navigation.tracking import MovingObstacles

ROBOT = load_robot()
FP = Footprint.of(ROBOT.base)


def _base_corners(pose: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    q = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * [0.5 * FP.length, 0.5 * FP.width]
    return pose[:2] + q @ np.array([[c, s], [-s, c]])


def _in_table_frame(sc, table: str, xy: np.ndarray) -> np.ndarray:
    t = sc.table(table)
    c, s = np.cos(t.yaw), np.sin(t.yaw)
    return (np.atleast_2d(xy) - np.asarray(t.centre_m)) @ np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("name", ["showcase", "compact"])
def test_picking_pose_faces_the_nearest_free_edge_at_the_gap(name: str) -> None:
    sc = load_scenario(name)
    poses = picking_poses(sc, gap=0.05)
    assert [p.container for p in poses] == [c.name for c in sc.containers]
    for p in poses:
        t = sc.table(p.table)
        half = np.asarray(t.size_m[:2]) / 2
        # in the table frame the base's front edge is parallel to the table's −y edge, 5 cm out
        corners = _in_table_frame(sc, p.table, _base_corners(p.pose_world))
        assert corners[:, 1].max() == pytest.approx(-half[1] - 0.05, abs=1e-9)
        front = _in_table_frame(
            sc,
            p.table,
            p.pose_world[:2] + 0.54 * np.array([np.cos(p.pose_world[2]), np.sin(p.pose_world[2])]),
        )[0]
        assert front[1] == pytest.approx(-half[1] - 0.05, abs=1e-9)
        # the arm's axis lies on the line from the edge to the container's centre
        box = sc.T_world_container(p.container)[:2, 3]
        mount = p.pose_world[:2] + ROBOT.arm.mount_in_base_m[0] * np.array(
            [np.cos(p.pose_world[2]), np.sin(p.pose_world[2])]
        )
        assert _in_table_frame(sc, p.table, mount)[0, 0] == pytest.approx(
            _in_table_frame(sc, p.table, box)[0, 0], abs=1e-9
        )
        assert p.reach_m == pytest.approx(float(np.linalg.norm(box - mount)))
        assert p.reach_m < 0.8  # the iiwa reaches 0.82 m
        # inside the room
        sx, sy = sc.room.size_m
        assert np.all(np.abs(_base_corners(p.pose_world)) < [0.5 * sx, 0.5 * sy])
        assert p.approach_base == (1.0, 0.0)


def test_showcase_es1_pose_by_hand() -> None:
    p = picking_pose(load_scenario("showcase"), "es1_box")
    # table 1: centre x = −4.3, 0.8 m deep → front edge at x = −3.9; front 5 cm off; half length
    assert p.pose_world == pytest.approx([-3.9 + 0.05 + 0.54, 0.0, np.pi])


def test_edge_against_the_wall_is_skipped_and_rotated_tables_are_followed() -> None:
    sc = load_scenario("showcase")
    # container near table 1's back edge (0.3 m from the wall): the base still stands in front
    near_wall = apply_overrides(
        sc,
        [
            "workers=[]",
            "containers[0].jitter={position_m: 0.0, yaw_deg: 0.0}",
            "containers[0].offset_m=[0, 0.15]",
        ],
    )
    assert picking_pose(near_wall, "es1_box").pose_world[:2] == pytest.approx([-3.31, 0.0])
    turned = apply_overrides(sc, ["tables[1].yaw_deg=-84.0"])
    p = picking_pose(turned, "es2_box")
    assert p.pose_world[2] == pytest.approx(np.deg2rad(6.0))  # faces the turned edge
    with pytest.raises(InputError, match="no edge of table 'table1'"):
        picking_pose(sc, "es1_box", clearance=2.0)


def test_scenario_map_sees_walls_and_legs_and_keeps_out_of_table_tops() -> None:
    sc = load_scenario("showcase")
    m = build_scenario_map(sc, resolution=0.0125)
    occ, keep = m.grid.occupied(), m.planning_grid.occupied()

    def cell(x: float, y: float) -> tuple[int, int]:
        ix, iy = m.grid.world_to_cell(np.array([[x, y]]))[0]
        return int(iy), int(ix)

    assert occ[cell(5.05, 0.0)] and occ[cell(0.0, -2.55)]  # walls
    assert not occ[cell(4.95, 0.0)] and not keep[cell(0.0, 0.0)]  # free room
    assert not occ[cell(-4.3, 0.0)] and keep[cell(-4.3, 0.0)]  # under the top: unseen, keep out
    assert len(m.leg_circles) == 8
    assert np.all(m.leg_circles[:, 2] == TABLE_LEG_RADIUS_M)
    for x, y, _ in m.leg_circles:
        assert occ[cell(x, y)]
    # each leg 6 cm inside a corner along both table axes
    for k, t in enumerate(sc.tables):
        legs = _in_table_frame(sc, t.name, m.leg_circles[4 * k : 4 * k + 4, :2])
        half = np.asarray(t.size_m[:2]) / 2 - TABLE_LEG_INSET_M
        assert np.abs(legs) == pytest.approx(np.tile(half, (4, 1)))
    # the docking walls are the room's inner faces
    assert np.abs(m.wall_segments).max(axis=(0, 1)) == pytest.approx([5.0, 2.5])


def test_navigator_keepout_outline_lies_on_the_table_tops_edges() -> None:
    sc = load_scenario("compact")
    m = build_scenario_map(sc, resolution=0.025)
    nav = Navigator(
        m.grid,
        np.zeros(3),
        np.eye(3) * 1e-4,
        footprint=FP,
        limits=MotionLimits.of(ROBOT.base),
        planning_grid=m.planning_grid,
    )
    pts = nav.keepout_world
    assert len(pts) > 100
    edges = segments_from_boxes(m.table_centers, m.table_sizes, m.table_yaws)
    a, e = edges[None, :, 0], edges[None, :, 1] - edges[None, :, 0]
    t = np.clip(((pts[:, None] - a) * e).sum(-1) / (e**2).sum(-1), 0, 1)
    d = np.linalg.norm(pts[:, None] - (a + t[..., None] * e), axis=-1).min(axis=1)
    assert d.max() < 0.025 * 1.5  # within a cell (plus the rasterization's half cell)
    # in the base frame of a base standing 1 m in front of table 1's front edge
    front = np.array([-2.4 + 1.0, 0.3, np.pi])
    q = points_near_base(nav.keepout_world, front)
    assert q[:, 0].min() > 0.9  # the outline is ahead, ≈ 1 m away
    assert q[:, 0].min() < 1.05


def test_obstacle_beyond_the_goal_does_not_trigger_a_detour() -> None:
    lp = LocalPlanner(FP, MotionLimits.of(ROBOT.base))
    lp.set_path(Path2D(np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]])))
    wall = np.column_stack([np.full(40, 2.1 + 0.54), np.linspace(-1, 1, 40)])  # 0.6 m past goal
    cmd = lp.step(np.array([0.5, 0.0, 0.0]), np.array([0.5, 0.0, 0.0]), wall - [0.5, 0.0], 0.0, 0.1)
    assert cmd.mode is not CommandMode.AVOID
    assert abs(cmd.twist_base[1]) < 1e-9 and cmd.twist_base[0] > 0.0


def _edge_points(seg: np.ndarray) -> np.ndarray:
    e = np.linspace(0, 1, 200)[:, None]
    return (seg[:, None, 0] + e[None] * (seg[:, None, 1] - seg[:, None, 0])).reshape(-1, 2)


def test_tracker_predicts_a_walking_person_and_ignores_the_map() -> None:
    m = build_scenario_map(load_scenario("compact"), resolution=0.025)
    field = build_likelihood_field(m.grid)
    tr = MovingObstacles(field)
    walls = _edge_points(m.wall_segments)
    a = np.linspace(0, np.pi, 12)
    ring = 0.2 * np.stack([np.cos(a), np.sin(a)], axis=1)
    v = np.array([0.0, 1.0])  # walking +y at 1 m/s
    for k in range(6):
        person = np.array([0.5, -1.0]) + v * 0.08 * k
        tr.update(np.vstack([walls, person + ring]), np.zeros(2), 0.08 * k)
    moving = tr.moving()
    assert len(moving) == 1  # the walls are the map: no track
    centroid, vel = moving[0]
    assert centroid == pytest.approx(person + ring.mean(axis=0), abs=1e-9)
    assert vel == pytest.approx(v, abs=0.05)
    pred = tr.predicted_points()
    # the corridor reaches 1.5 s ahead along +y, not sideways
    assert pred[:, 1].max() == pytest.approx(person[1] + 0.2 + 1.5, abs=0.1)
    assert np.abs(pred[:, 0] - 0.5).max() < 0.25
    # a person standing still is an obstacle in the scan, but has no corridor
    still = MovingObstacles(field)
    for k in range(6):
        still.update(np.array([0.5, -1.0]) + ring, np.zeros(2), 0.08 * k)
    assert still.moving() == [] and len(still.predicted_points()) == 0
