"""Global planner: cost-weighted A* on the inflated costmap, any-angle shortcutting, SE(2) check.

1. A* over the 8-connected grid of cells whose centre keeps the inscribed radius from obstacles
   and where at least one yaw fits the footprint (the costmap's yaw table).
   An edge of length ℓ between cells a and b costs ``ℓ·(m_a + m_b)/2`` with the cell multiplier
   ``m = 1 + cost_weight·cost/252`` (Nav2 costs), so the octile distance is an admissible and
   consistent heuristic and the grid path is optimal for this metric.
2. Theta*-like shortcutting: a vertex is skipped when the straight segment over it costs no more
   (exact per-cell lengths of the segment, same metric) than the grid path it replaces.
3. Yaw along the path for the holonomic base: poses every ``check_step`` m and their free yaw
   bins (footprint grown to cover half a bin); a dynamic programme picks the collision-free yaw
   sequence with the least rotation (ties broken towards turning evenly from the start to the
   goal yaw), then the padded footprint is checked in SE(2) between the samples. Where that
   fails, the cells around the place are blocked and A* runs again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import NDArray

from kittingbot.navigation.costmap import MAX_NON_OBSTACLE, Costmap, footprint_collides, free_yaws
from kittingbot.navigation.records import Path2D, PathPlanResult, PathPlanStatus

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


@dataclass(frozen=True)
class PlannerParams:
    """Global planner tuning.

    cost_weight: weight of the inflation cost (0 = shortest path). heuristic_weight ≥ 1 inflates
    the A* heuristic (1: optimal grid path; w: cost at most w × optimal). near_penalty: extra
    multiplier where the footprint may touch at some yaw. check_step (m), check_yaw_step (rad):
    sampling of the SE(2) footprint check. n_yaw: yaw bins over a half turn for the yaw
    programme; yaw_target_weight: its tie-break towards turning evenly. max_repairs: how many
    times a colliding place may block the cells within ``repair_radius`` m before giving up.
    """

    cost_weight: float = 1.0
    heuristic_weight: float = 1.0
    near_penalty: float = 2.0
    repair_radius: float = 0.1
    yaw_target_weight: float = 0.05
    check_step: float = 0.025
    check_yaw_step: float = float(np.deg2rad(1.0))
    n_yaw: int = 72
    max_repairs: int = 8


def cell_multipliers(costmap: Costmap, params: PlannerParams) -> F64:
    """(h, w) multiplier per cell: ``1 + cost_weight·cost/252``, plus ``near_penalty`` where some
    yaw may collide (clearance below the circumscribed radius), inf where the centre is within
    the inscribed radius of an obstacle (cost ≥ 253) or where no yaw fits the footprint."""
    c = costmap.cost.astype(np.float64)
    m = 1.0 + params.cost_weight * c / MAX_NON_OBSTACLE
    m[costmap.clearance < costmap.footprint.circumscribed_radius] += params.near_penalty
    m[~costmap.any_yaw_free] = np.inf
    m[costmap.cost > MAX_NON_OBSTACLE] = np.inf
    return m


@nb.njit(cache=True)
def _heap_push(keys: F64, vals: I64, size: int, k: float, v: int) -> int:
    i = size
    keys[i] = k
    vals[i] = v
    while i > 0:
        p = (i - 1) // 2
        if keys[p] <= keys[i]:
            break
        keys[p], keys[i] = keys[i], keys[p]
        vals[p], vals[i] = vals[i], vals[p]
        i = p
    return size + 1


@nb.njit(cache=True)
def _heap_pop(keys: F64, vals: I64, size: int) -> int:
    size -= 1
    keys[0] = keys[size]
    vals[0] = vals[size]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= size:
            break
        b = a + 1
        c = b if (b < size and keys[b] < keys[a]) else a
        if keys[i] <= keys[c]:
            break
        keys[c], keys[i] = keys[i], keys[c]
        vals[c], vals[i] = vals[i], vals[c]
        i = c
    return size


@nb.njit(cache=True)
def _astar(mult: F64, sx: int, sy: int, gx: int, gy: int, eps: float) -> tuple[I64, float, int]:
    """Cell path (k, 2) as (ix, iy), its cost in cell units and the expansion count.

    8-connected, heuristic eps × octile distance (eps = 1: optimal); the outermost ring of cells
    is never entered.
    """
    h, w = mult.shape
    n = h * w
    m = mult.ravel()
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    cap = n + 16
    keys = np.empty(cap)
    vals = np.empty(cap, dtype=np.int64)
    off = np.array([1, -1, w, -w, w + 1, w - 1, -w + 1, -w - 1], dtype=np.int64)
    r2 = np.sqrt(2.0)
    step = np.array([1.0, 1.0, 1.0, 1.0, r2, r2, r2, r2])
    s, t = sy * w + sx, gy * w + gx
    g[s] = 0.0
    size = _heap_push(keys, vals, 0, 0.0, s)
    expansions = 0
    while size > 0:
        u = vals[0]
        size = _heap_pop(keys, vals, size)
        if closed[u]:
            continue
        closed[u] = True
        expansions += 1
        if u == t:
            break
        ux, uy = u % w, u // w
        if ux == 0 or uy == 0 or ux == w - 1 or uy == h - 1:
            continue
        mu = m[u]
        gu = g[u]
        for k in range(8):
            v = u + off[k]
            mv = m[v]
            if closed[v] or mv == np.inf:
                continue
            gv = gu + step[k] * 0.5 * (mu + mv)
            if gv < g[v]:
                g[v] = gv
                parent[v] = u
                dx, dy = abs(v % w - gx), abs(v // w - gy)
                hv = eps * (dx + dy + (r2 - 2.0) * min(dx, dy))
                if size >= cap:
                    nk = np.empty(2 * cap)
                    nv = np.empty(2 * cap, dtype=np.int64)
                    nk[:cap] = keys
                    nv[:cap] = vals
                    keys, vals, cap = nk, nv, 2 * cap
                size = _heap_push(keys, vals, size, gv + hv, v)
    if not np.isfinite(g[t]):
        return np.empty((0, 2), dtype=np.int64), np.inf, expansions
    k = 0
    u = t
    while u != -1:
        k += 1
        u = parent[u]
    out = np.empty((k, 2), dtype=np.int64)
    u = t
    for i in range(k - 1, -1, -1):
        out[i, 0] = u % w
        out[i, 1] = u // w
        u = parent[u]
    return out, g[t], expansions


@nb.njit(cache=True)
def _segment_cost(mult: F64, x0: float, y0: float, x1: float, y1: float) -> float:
    """∫ m ds along the segment (cell units), exact per-cell lengths; inf through blocked cells."""
    h, w = mult.shape
    dx, dy = x1 - x0, y1 - y0
    length = np.sqrt(dx * dx + dy * dy)
    ix, iy = int(np.floor(x0)), int(np.floor(y0))
    jx, jy = int(np.floor(x1)), int(np.floor(y1))
    if length == 0.0:
        return 0.0
    stepx = 1 if dx > 0 else -1
    stepy = 1 if dy > 0 else -1
    tdx = abs(1.0 / dx) if dx != 0.0 else np.inf
    tdy = abs(1.0 / dy) if dy != 0.0 else np.inf
    tmx = ((ix + 1 - x0) if dx > 0 else (x0 - ix)) * tdx if dx != 0.0 else np.inf
    tmy = ((iy + 1 - y0) if dy > 0 else (y0 - iy)) * tdy if dy != 0.0 else np.inf
    t = 0.0
    total = 0.0
    n = abs(jx - ix) + abs(jy - iy)
    for _ in range(n + 1):
        if not (0 <= ix < w and 0 <= iy < h):
            return np.inf
        m = mult[iy, ix]
        if not np.isfinite(m):
            return np.inf
        t_next = min(tmx, tmy, 1.0)
        total += (t_next - t) * length * m
        t = t_next
        if t >= 1.0:
            break
        if tmx < tmy:
            tmx += tdx
            ix += stepx
        else:
            tmy += tdy
            iy += stepy
    return total


@nb.njit(cache=True)
def _shortcut(mult: F64, pts: F64, cum: F64) -> I64:
    """Indices of the vertices kept by greedy any-angle shortcutting of the polyline ``pts``."""
    n = pts.shape[0]
    keep = np.empty(n, dtype=np.int64)
    nk = 0
    a = 0
    keep[nk] = 0
    nk += 1
    while a < n - 1:
        best = a + 1
        misses = 0
        for j in range(a + 2, n):
            c = _segment_cost(mult, pts[a, 0], pts[a, 1], pts[j, 0], pts[j, 1])
            if c <= (cum[j] - cum[a]) * (1.0 + 1e-9) + 1e-9:
                best = j
                misses = 0
            else:
                misses += 1
                if misses > 40:
                    break
        keep[nk] = best
        nk += 1
        a = best
    return keep[:nk]


def _wrap(a: F64 | float) -> F64:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@nb.njit(cache=True)
def _yaw_dp(
    free: NDArray[np.bool_], j_start: int, j_goal: int, target: F64, w_target: float
) -> tuple[I64, int]:
    """Yaw bin per sample (n,) over the free (n, K) bins, from ``j_start`` at sample 0 to
    ``j_goal`` at the last, minimising the total rotation in bins (+ w_target·|bin − target|).

    Between samples the base may turn in place at the earlier sample through free bins, then
    translate. Returns the bins and -1, or an empty array and the first unreachable sample.
    """
    n, K = free.shape
    cost = np.full((n, K), np.inf)
    back = np.full((n, K), -1, dtype=np.int64)
    cost[0, j_start] = 0.0
    f = np.empty(K)
    arg = np.empty(K, dtype=np.int64)
    for i in range(1, n):
        # turning in place at sample i-1: circular distance transform through free bins
        for j in range(K):
            f[j] = cost[i - 1, j]
            arg[j] = j
        for _ in range(2):
            for j in range(K):
                p = (j - 1) % K
                if free[i - 1, j] and free[i - 1, p] and f[p] + 1.0 < f[j]:
                    f[j] = f[p] + 1.0
                    arg[j] = arg[p]
            for j in range(K - 1, -1, -1):
                p = (j + 1) % K
                if free[i - 1, j] and free[i - 1, p] and f[p] + 1.0 < f[j]:
                    f[j] = f[p] + 1.0
                    arg[j] = arg[p]
        reach = False
        for j in range(K):
            if free[i, j] and np.isfinite(f[j]):
                dt = abs(j - target[i]) % K
                cost[i, j] = f[j] + w_target * min(dt, K - dt)
                back[i, j] = arg[j]
                reach = True
        if not reach:
            return np.empty(0, dtype=np.int64), i
    if not np.isfinite(cost[n - 1, j_goal]):
        return np.empty(0, dtype=np.int64), n - 1
    out = np.empty(n, dtype=np.int64)
    j = j_goal
    for i in range(n - 1, -1, -1):
        out[i] = j
        j = back[i, j]
    return out, -1


def _dense(poses: F64, step: float, yaw_step: float) -> F64:
    """Poses (m, 3) interpolating ``poses`` at most ``step`` m and ``yaw_step`` rad apart."""
    d = np.diff(poses, axis=0)
    dyaw = _wrap(d[:, 2])
    n = np.maximum(
        1, np.ceil(np.maximum(np.hypot(d[:, 0], d[:, 1]) / step, np.abs(dyaw) / yaw_step))
    ).astype(np.int64)
    seg = np.repeat(np.arange(len(d)), n)
    f = (np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n) + 1) / n[seg]
    out = np.empty((seg.size + 1, 3))
    out[0] = poses[0]
    out[1:, :2] = poses[seg, :2] + f[:, None] * d[seg, :2]
    out[1:, 2] = poses[seg, 2] + f * dyaw[seg]
    return out


def _assign_yaw(
    costmap: Costmap, xy: F64, yaw0: float, yaw1: float, params: PlannerParams
) -> tuple[F64 | None, F64]:
    """Poses (m, 3) along the polyline ``xy`` with collision-free yaws, or None and the position
    (2,) where it failed."""
    pos = _dense(np.column_stack([xy, np.zeros(len(xy))]), params.check_step, np.inf)[:, :2]
    pos = np.vstack([pos, pos[-1:]])  # the base may also turn in place at the goal
    n_yaw = params.n_yaw
    K = 2 * n_yaw
    dth = np.pi / n_yaw
    j0 = int(np.rint(yaw0 / dth)) % K
    j1 = int(np.rint(yaw1 / dth)) % K
    d_goal = float(_wrap(yaw1 - yaw0))
    target = (j0 + np.linspace(0.0, 1.0, len(pos)) * d_goal / dth) % K
    # first with the footprint grown by r_c·dθ/2 (then a free bin is free for every yaw within
    # half a bin), else (tight spots) with the exact bins; the dense SE(2) check decides last
    for growth in (costmap.footprint.circumscribed_radius * dth / 2, 0.0):
        free = np.tile(free_yaws(costmap, pos, n_yaw, growth), (1, 2))
        free[0, j0] = True  # the exact start and goal poses were checked
        free[-1, j1] = True
        bins, fail_at = _yaw_dp(free, j0, j1, target, params.yaw_target_weight)
        if bins.size:
            break
    if bins.size == 0:
        return None, pos[fail_at]
    steps = (np.diff(bins) + n_yaw) % K - n_yaw  # unwrap the bins into a continuous yaw
    yaw = _wrap(yaw0 + dth * np.concatenate([[0], np.cumsum(steps)]))
    yaw[-1] = yaw1
    rows = [np.array([[pos[0, 0], pos[0, 1], yaw0]])]
    for i in range(1, len(pos)):
        if abs(steps[i - 1]) > 1:  # turn in place before moving on
            rows.append(np.array([[pos[i - 1, 0], pos[i - 1, 1], yaw[i]]]))
        rows.append(np.array([[pos[i, 0], pos[i, 1], yaw[i]]]))
    poses = _dedupe(np.vstack(rows))
    dense = _dense(poses, params.check_step, params.check_yaw_step)
    bad = footprint_collides(costmap, dense)
    if bad.any():
        return None, dense[int(np.argmax(bad)), :2]
    return poses, pos[0]


def plan(
    costmap: Costmap, start: F64, goal: F64, params: PlannerParams | None = None
) -> PathPlanResult:
    """Plan a collision-free path for the footprint from ``start`` to ``goal`` (3,) = (x, y, yaw)
    in the world frame."""
    t0 = time.perf_counter()
    params = params or PlannerParams()
    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    if start.shape != (3,) or goal.shape != (3,):
        raise ValueError(f"start and goal must be (3,), got {start.shape} and {goal.shape}")

    def fail(
        status: PathPlanStatus, reason: str, expansions: int = 0, repairs: int = 0
    ) -> PathPlanResult:
        return PathPlanResult(
            status, None, np.inf, np.inf, expansions, time.perf_counter() - t0, reason, repairs
        )

    inside = costmap.contains(np.stack([start[:2], goal[:2]]))
    if not inside.all():
        which = "start" if not inside[0] else "goal"
        return fail(PathPlanStatus.OUT_OF_MAP, f"the {which} lies outside the map")
    hits = footprint_collides(costmap, np.stack([start, goal]))
    if hits[0]:
        return fail(
            PathPlanStatus.START_IN_COLLISION, "the footprint at the start overlaps an obstacle"
        )
    if hits[1]:
        return fail(
            PathPlanStatus.GOAL_IN_COLLISION, "the footprint at the goal overlaps an obstacle"
        )
    res = costmap.resolution
    o = np.array(costmap.origin_xy)
    s_cell = costmap.to_cell(start[:2])[0]
    g_cell = costmap.to_cell(goal[:2])[0]
    mult = cell_multipliers(costmap, params)
    for c in (s_cell, g_cell):  # free footprint there: only a rounding tie can block the centre
        if not np.isfinite(mult[c[1], c[0]]):
            mult[c[1], c[0]] = 1.0 + params.cost_weight
    expansions = 0
    r = int(np.ceil(params.repair_radius / res))
    jj, ii = np.mgrid[-r : r + 1, -r : r + 1]
    disk = np.column_stack([ii[ii**2 + jj**2 <= r * r], jj[ii**2 + jj**2 <= r * r]])
    for repairs in range(params.max_repairs + 1):
        cells, cost, n_exp = _astar(
            mult,
            int(s_cell[0]),
            int(s_cell[1]),
            int(g_cell[0]),
            int(g_cell[1]),
            params.heuristic_weight,
        )
        expansions += n_exp
        if cells.shape[0] == 0 and repairs == 0:
            return fail(
                PathPlanStatus.UNREACHABLE,
                "no cell path keeps the inscribed radius from the obstacles",
                expansions,
            )
        if cells.shape[0] == 0:
            break
        pts = cells.astype(np.float64) + 0.5
        pts[0] = (start[:2] - o) / res
        pts[-1] = (goal[:2] - o) / res
        cum = np.concatenate(
            [
                [0.0],
                np.cumsum(
                    np.linalg.norm(np.diff(pts, axis=0), axis=1)
                    * 0.5
                    * (mult[cells[:-1, 1], cells[:-1, 0]] + mult[cells[1:, 1], cells[1:, 0]])
                ),
            ]
        )
        xy = o + pts[_shortcut(mult, pts, cum)] * res
        poses, bad_xy = _assign_yaw(costmap, xy, float(start[2]), float(goal[2]), params)
        if poses is not None:
            path = Path2D(poses)
            return PathPlanResult(
                PathPlanStatus.SUCCESS,
                path,
                float(cost * res),
                path.length,
                expansions,
                time.perf_counter() - t0,
                repairs=repairs,
            )
        blk = disk + costmap.to_cell(bad_xy)[0]
        h, w = mult.shape
        blk = blk[(blk[:, 0] >= 0) & (blk[:, 1] >= 0) & (blk[:, 0] < w) & (blk[:, 1] < h)]
        blk = blk[~((blk == s_cell).all(axis=1) | (blk == g_cell).all(axis=1))]
        mult[blk[:, 1], blk[:, 0]] = np.inf
    return fail(
        PathPlanStatus.FOOTPRINT_COLLISION,
        "every candidate path makes the footprint touch an obstacle",
        expansions,
        params.max_repairs,
    )


def _dedupe(poses: F64) -> F64:
    """Drop poses equal to their predecessor (same position and yaw)."""
    d = np.diff(poses, axis=0)
    keep = np.ones(len(poses), dtype=bool)
    keep[1:] = (np.abs(d[:, :2]).max(axis=1) > 1e-12) | (np.abs(_wrap(d[:, 2])) > 1e-12)
    return poses[keep]
