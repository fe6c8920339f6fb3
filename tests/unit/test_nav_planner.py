"""Costmap inflation, SE(2) footprint checks and the global planner against brute force."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from kittingbot.config.robot import load_robot
from kittingbot.navigation.costmap import (
    INSCRIBED,
    LETHAL,
    CostmapParams,
    build_costmap,
    footprint_collides,
    free_yaws,
    with_obstacle_points,
)
from kittingbot.navigation.global_planner import PlannerParams, _dense, cell_multipliers, plan
from kittingbot.navigation.records import Footprint, OccupancyGrid, PathPlanStatus
from kittingbot.navigation.synthetic import grid_from_boxes, room_boxes

ROBOT = load_robot()
FP = Footprint.of(ROBOT.base)


def _grid(h: int, w: int, res: float, cells: list[tuple[int, int]]) -> OccupancyGrid:
    d = np.zeros((h, w), dtype=np.int8)
    for iy, ix in cells:
        d[iy, ix] = 100
    return OccupancyGrid(d, res, (0.0, 0.0, 0.0))


def test_inflation_values_around_one_obstacle() -> None:
    fp = Footprint(0.4, 0.2, 0.0)  # inscribed 0.1 m, circumscribed ≈ 0.224 m
    prm = CostmapParams(inflation_radius=0.5, cost_scaling=4.0)
    cm = build_costmap(_grid(41, 41, 0.05, [(20, 20)]), fp, prm)
    assert cm.cost[20, 20] == LETHAL
    lower = np.sqrt(0.5) * 0.05
    # clearance: centre distance minus half a cell diagonal (a lower bound to the cell square)
    for k in (1, 3, 6, 10):
        assert cm.clearance[20, 20 + k] == pytest.approx(k * 0.05 - lower)
    assert cm.cost[20, 22] == INSCRIBED  # 0.1 − 0.035 < 0.1
    d = 6 * 0.05 - lower
    assert cm.cost[20, 26] == int(252 * np.exp(-4.0 * (d - 0.1)))
    assert cm.cost[20, 35] == 0  # beyond the inflation radius
    assert np.all(np.diff(cm.cost[20, 20:].astype(int)) <= 0)  # falls off monotonically


def test_footprint_check_depends_on_yaw() -> None:
    res = 0.025
    cm = build_costmap(_grid(80, 120, res, [(40, 78)]), FP)  # obstacle cell centre (1.9625, 1.0125)
    fp = Footprint.of(ROBOT.base)
    x = 1.9625 - 0.45
    assert footprint_collides(cm, np.array([[x, 1.0125, 0.0]]))[0]  # within the half length
    assert not footprint_collides(cm, np.array([[x, 1.0125, np.pi / 2]]))[0]  # beside the width
    # exact boundary: the long side's padded edge vs the cell
    hx = fp.half_extents[0]
    edge = 1.9625 - hx - np.sqrt(0.5) * res  # obstacle centre on the grown front edge
    assert not footprint_collides(cm, np.array([[edge - 0.001, 1.0125, 0.0]]))[0]
    assert footprint_collides(cm, np.array([[edge + 0.001, 1.0125, 0.0]]))[0]
    # leaving the map counts as a collision
    assert footprint_collides(cm, np.array([[0.3, 1.0, 0.0]]))[0]


def test_yaw_table_matches_exact_checks_and_incremental_update_matches_rebuild() -> None:
    rng = np.random.default_rng(0)
    c, s, y = room_boxes(3.0, 2.0)
    c = np.vstack([c, [[0.3, 0.2]]])
    s = np.vstack([s, [[0.4, 0.3]]])
    y = np.concatenate([y, [0.4]])
    g = grid_from_boxes(c, s, y, (3.4, 2.4), 0.025, (-1.7, -1.2))
    cm = build_costmap(g, FP)
    h, w = cm.shape
    cells = np.column_stack([rng.integers(0, w, 4000), rng.integers(0, h, 4000)])
    j = rng.integers(0, cm.n_yaw, 4000)
    poses = np.column_stack([cm.to_world(cells), j * np.pi / cm.n_yaw])
    table = cm.yaw_free[cells[:, 1], cells[:, 0], j]
    assert np.array_equal(table, ~footprint_collides(cm, poses))
    assert table.sum() > 100 and (~table).sum() > 100
    # grown by r_c·dθ/2, a free bin is free for any yaw within half a bin
    n = 36
    xy = rng.uniform([-1.3, -0.8], [1.3, 0.8], (3000, 2))
    ok = free_yaws(cm, xy, n, cm.footprint.circumscribed_radius * np.pi / n / 2)
    k, q = np.nonzero(ok)
    yaw = q * np.pi / n + rng.uniform(-np.pi / n / 2, np.pi / n / 2, len(k))
    assert len(k) > 1000
    assert not footprint_collides(cm, np.column_stack([xy[k], yaw])).any()
    # an added obstacle: incremental update equals a full rebuild
    pts = np.array([[-0.8, -0.5], [-0.79, -0.5]])
    inc = with_obstacle_points(cm, pts)
    d = g.data.copy()
    cc = g.world_to_cell(pts)
    d[cc[:, 1], cc[:, 0]] = 100
    full = build_costmap(OccupancyGrid(d, g.resolution, g.origin), FP)
    assert np.array_equal(inc.lethal, full.lethal)
    assert np.array_equal(inc.cost, full.cost)
    assert np.array_equal(inc.yaw_free, full.yaw_free)


def _brute_force_cost(mult: np.ndarray, s: tuple[int, int], t: tuple[int, int]) -> float:
    """Dijkstra over every 8-connected edge with the planner's edge cost (cell units)."""
    h, w = mult.shape
    rows, cols, vals = [], [], []
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx == dy == 0:
                continue
            for y in range(1, h - 1):
                for x in range(1, w - 1):
                    v = (y + dy, x + dx)
                    if not (0 <= v[0] < h and 0 <= v[1] < w):
                        continue
                    a, b = mult[y, x], mult[v]
                    if np.isfinite(a) and np.isfinite(b):
                        rows.append(y * w + x)
                        cols.append(v[0] * w + v[1])
                        vals.append(np.hypot(dx, dy) * 0.5 * (a + b))
    G = coo_matrix((vals, (rows, cols)), shape=(h * w, h * w)).tocsr()
    d = dijkstra(G, indices=s[1] * w + s[0])
    return float(d[t[1] * w + t[0]])


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_grid_search_is_optimal_against_dijkstra(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w, res = 24, 36, 0.05
    d = np.where(rng.random((h, w)) < 0.02, 100, 0).astype(np.int8)
    d[[0, -1], :] = 100
    d[:, [0, -1]] = 100
    fp = Footprint(0.2, 0.2, 0.0)
    prm = CostmapParams(inflation_radius=0.4, cost_scaling=8.0)
    cm = build_costmap(OccupancyGrid(d, res, (0.0, 0.0, 0.0)), fp, prm)
    pp = PlannerParams(cost_weight=2.0)
    mult = cell_multipliers(cm, pp)
    free = np.argwhere(np.isfinite(mult))
    compared = 0
    for _ in range(8):
        a, b = free[rng.choice(len(free), 2, replace=False)]
        ya = np.argmax(cm.yaw_free[a[0], a[1]]) * np.pi / cm.n_yaw  # a free yaw there
        yb = np.argmax(cm.yaw_free[b[0], b[1]]) * np.pi / cm.n_yaw
        start = np.array([*(cm.to_world(a[::-1][None])[0]), ya])
        goal = np.array([*(cm.to_world(b[::-1][None])[0]), yb])
        r = plan(cm, start, goal, pp)
        truth = _brute_force_cost(mult, (a[1], a[0]), (b[1], b[0])) * res
        if not np.isfinite(truth):
            assert r.status is PathPlanStatus.UNREACHABLE
            continue
        # in tight spots the SE(2) check between samples may reject the grid path (repair)
        assert r.ok or r.status is PathPlanStatus.FOOTPRINT_COLLISION, r.reason
        if not r.ok or r.repairs:  # a footprint repair changed the search graph
            continue
        compared += 1
        assert r.cost == pytest.approx(truth, rel=1e-9)
        # any-angle shortcuts never lengthen the path; the path stays in free cells
        assert r.path is not None
        assert r.length <= truth / 1.0 + 1e-9
        assert not footprint_collides(cm, _dense(r.path.poses, 0.01, 0.05)).any()
    assert compared >= 5


def test_open_space_gives_the_straight_line_and_trivial_plan() -> None:
    c, s, y = room_boxes(4.0, 3.0)
    cm = build_costmap(grid_from_boxes(c, s, y, (4.4, 3.4), 0.025, (-2.2, -1.7)), FP)
    start, goal = np.array([-1.0, -0.6, 0.0]), np.array([1.0, 0.5, 0.5])
    r = plan(cm, start, goal)
    assert r.ok and r.path is not None
    assert r.length == pytest.approx(np.hypot(2.0, 1.1), abs=1e-6)
    assert np.allclose(r.path.poses[0], start) and np.allclose(r.path.poses[-1], goal)
    same = plan(cm, start, start)
    assert same.ok and same.path is not None and same.length == 0.0


def test_typed_failures() -> None:
    c, s, y = room_boxes(4.0, 3.0)
    # a closed box around (1.2, 0.6): 1.4 × 1.2 m inside
    c = np.vstack([c, [[1.2, 1.3], [1.2, -0.1], [0.45, 0.6], [1.95, 0.6]]])
    s = np.vstack([s, [[1.6, 0.1], [1.6, 0.1], [0.1, 1.5], [0.1, 1.5]]])
    y = np.concatenate([y, np.zeros(4)])
    cm = build_costmap(grid_from_boxes(c, s, y, (4.4, 3.4), 0.025, (-2.2, -1.7)), FP)
    start = np.array([-1.2, -0.8, 0.0])
    r = plan(cm, start, np.array([1.2, 0.6, 0.0]))
    assert r.status is PathPlanStatus.UNREACHABLE and r.path is None and "no cell path" in r.reason
    r = plan(cm, start, np.array([0.45, 0.6, 0.0]))
    assert r.status is PathPlanStatus.GOAL_IN_COLLISION
    r = plan(cm, np.array([1.9, 0.0, 0.0]), np.array([-1.2, 0.8, 0.0]))
    assert r.status is PathPlanStatus.START_IN_COLLISION
    r = plan(cm, start, np.array([9.0, 0.0, 0.0]))
    assert r.status is PathPlanStatus.OUT_OF_MAP


def test_narrow_corridor_forces_the_long_axis_along_it() -> None:
    # a 0.8 m wide, 2 m long corridor between two rooms: only yaw ≈ 0 (or π) passes
    c, s, y = room_boxes(6.0, 3.0)
    c = np.vstack([c, [[0.0, 1.0], [0.0, -1.0]]])
    s = np.vstack([s, [[2.0, 1.0 + 0.2], [2.0, 1.0 + 0.2]]])  # gap y ∈ [-0.4, 0.4]
    y = np.concatenate([y, [0.0, 0.0]])
    cm = build_costmap(grid_from_boxes(c, s, y, (6.4, 3.4), 0.025, (-3.2, -1.7)), FP)
    start, goal = np.array([-2.2, -0.8, np.pi / 2]), np.array([2.2, 0.9, np.pi / 2])
    r = plan(cm, start, goal)
    assert r.ok and r.path is not None, r.reason
    p = r.path.poses
    mid = np.abs(p[:, 0]) < 0.9
    assert mid.any()
    assert np.all(np.abs(np.sin(p[mid, 2])) < np.sin(np.deg2rad(12)))
    assert not footprint_collides(cm, _dense(p, 0.01, np.deg2rad(1))).any()


def test_planning_time_on_a_10_by_5_m_map() -> None:
    res = 0.025
    c, s, y = room_boxes(10.0, 5.0)
    tables = np.array([[-2.0, -1.2], [1.5, 1.2], [3.5, -0.5]])
    c = np.vstack([c, tables])
    s = np.vstack([s, [[2.0, 0.8], [2.0, 0.8], [0.8, 2.0]]])
    y = np.concatenate([y, np.zeros(3)])
    g = grid_from_boxes(c, s, y, (10.0, 5.0), res, (-5.0, -2.5))
    t0 = time.perf_counter()
    cm = build_costmap(g, FP)
    t_cm = time.perf_counter() - t0
    rng = np.random.default_rng(7)
    plan(cm, np.array([-4.0, 1.5, 0.0]), np.array([4.2, 1.8, 0.0]))  # JIT warm-up
    times, ok = [], 0
    while len(times) < 10:
        q = np.column_stack(
            [rng.uniform(-4.3, 4.3, 2), rng.uniform(-1.9, 1.9, 2), rng.uniform(-np.pi, np.pi, 2)]
        )
        if footprint_collides(cm, q).any():
            continue
        r = plan(cm, q[0], q[1])
        times.append(r.time_s)
        ok += r.ok
    print(
        f"\n10 × 5 m at 2.5 cm ({g.shape[1]}×{g.shape[0]} cells): costmap {t_cm * 1e3:.0f} ms, "
        f"plan median {np.median(times) * 1e3:.1f} ms, max {np.max(times) * 1e3:.1f} ms, "
        f"{ok}/10 found"
    )
    assert ok == 10
    assert np.median(times) < 0.1  # loose bound for a loaded 2-core machine; target is 20 ms
