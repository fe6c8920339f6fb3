"""Speed and separation monitoring (ISO 13855 / ISO/TS 15066) near workers, from sensor points.

People are detected from points (depth and laser, in world) that neither the robot nor the known
scene explains: the points are binned into voxels, connected voxels form clusters, and clusters
are tracked between frames by nearest centroid (constant-velocity estimate). A track becomes a
*person* once it is tall (a body standing on the floor) or moves faster than a standing object
could be measured to, and stays one for a while after it last moved (a hand held still is still
a hand). Small static clusters are obstacles for the replanner, not people.

The protective separation distance follows ISO 13855: ``S = K·T + C`` with the approach speed
K = 2.0 m/s (reaching) when that gives S ≤ 0.5 m, else K = 1.6 m/s (walking) with S ≥ 0.5 m;
T is the measured stopping time of the arm (detection latency + braking) and C the intrusion
allowance. The arm's speed scale is 0 when the separation predicted T ahead (the person's
tracked approach speed times T subtracted) is at or below S, 1 beyond S + ``slow_band_m``, and
linear between: monotonic in the separation. So the stop is initiated early enough that it has
completed before the person reaches S. A person's separation is measured to their sensed points
less ``body_margin_m`` (torso and arms beyond the legs the laser scanners see). A fresh tracker
must observe for ``warmup_s`` before the arm may start (a walking person is classified by their
motion, which takes several frames).

A person who stands still and is seen only by the laser scanners (legs at 0.2 m) cannot be told
apart from a static post by shape: the caller passes the laser points that the static map at
laser height (walls, table legs) does not explain separately (``laser_world`` of
:meth:`PersonTracker.update`), and a cluster made of such points alone with a footprint of a
standing person's legs (≤ ``standing_footprint_m``) is a person, of unknown height (its
separation is measured up to head height). Without that map (the points passed with the rest)
such a cluster is only a person once it moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from kittingbot.planning.kinematics import sphere_centers
from kittingbot.planning.robot_model import RobotModel

F64 = NDArray[np.float64]

K_WALK = 1.6
"""m/s: ISO 13855 approach speed of a walking person (used when S > 0.5 m)."""
K_REACH = 2.0
"""m/s: ISO 13855 approach speed of a hand or arm (used when S ≤ 0.5 m)."""
S_SWITCH = 0.5
"""m: ISO 13855 distance that selects K (2.0 m/s below, 1.6 m/s above, never below 0.5 m)."""


@dataclass(frozen=True)
class SSMParams:
    """Speed and separation monitoring parameters (all configurable).

    ``stopping_time_s`` T: from a person entering the sensed zone to the arm at rest: the
    ``min_track_frames`` frames it takes to classify a moving person (0.2 s at 15 Hz) plus the
    braking from full speed (0.39–0.49 s measured in the twin by ``bench replanning``, which
    reports the sum as ``stopping_time_s``: 0.59 s at N = 60, 0.69 s at N = 200), rounded up
    to 0.8 s. ``intrusion_m`` C: ISO 13855 allowance for reaching past the detection (0.2 m:
    a conservative value for a body-detecting sensor without a reach guard; 0.85 m would be
    the standard's value for reaching over a low barrier).
    ``slow_band_m`` width of the linear slow-down zone beyond S. ``min_scale``: scales below it
    are rounded to 0 (no crawling). Detection: ``voxel_m`` cluster voxel size, ``min_points``
    per cluster (few: a person's legs give a laser scanner about 20 returns), points below
    ``floor_z_m`` (floor) or above ``max_z_m`` ignored;
    ``person_height_m`` a cluster reaching this high from below ``person_foot_z_m`` is a body;
    ``person_speed_mps`` a track seen ``min_track_frames`` times and faster than this is a
    person, and stays one ``person_hold_s`` s after it last moved; its speed is that of the
    centre of the voxels seen over ``motion_window_s`` (occlusion does not look like motion);
    ``track_gate_m`` the largest
    centroid jump associated between frames; ``forget_s`` a track unseen this long is dropped.
    ``standing_footprint_m`` the largest horizontal extent of a laser-only cluster taken for a
    standing person's legs (two legs ≈ 0.35 m apart, a stride up to ≈ 0.7 m).
    ``body_margin_m`` is subtracted from a person's sensed separation (the torso and arms reach
    past the legs the laser scanners see: shoulders ≈ 0.23 m from the body axis, the legs'
    outer surface ≈ 0.17 m). ``warmup_s`` how long a fresh tracker observes before the arm may
    start (a person walking at 0.8 m/s is classified within it).
    """

    stopping_time_s: float = 0.8
    intrusion_m: float = 0.2
    slow_band_m: float = 0.5
    min_scale: float = 0.1
    voxel_m: float = 0.08
    min_points: int = 8
    floor_z_m: float = 0.05
    max_z_m: float = 2.3
    person_height_m: float = 1.0
    person_foot_z_m: float = 0.6
    person_speed_mps: float = 0.4
    min_track_frames: int = 3
    person_hold_s: float = 5.0
    motion_window_s: float = 0.5
    track_gate_m: float = 0.6
    forget_s: float = 0.5
    body_margin_m: float = 0.1
    warmup_s: float = 0.5
    standing_footprint_m: float = 0.8

    def __post_init__(self) -> None:
        if self.stopping_time_s <= 0 or self.intrusion_m < 0 or self.slow_band_m <= 0:
            raise ValueError(
                "SSMParams needs stopping_time_s > 0, intrusion_m ≥ 0, slow_band_m > 0"
            )
        if not 0.0 <= self.min_scale < 1.0 or self.voxel_m <= 0 or self.min_points < 1:
            raise ValueError("SSMParams needs 0 ≤ min_scale < 1, voxel_m > 0, min_points ≥ 1")


def protective_distance(params: SSMParams) -> float:
    """ISO 13855 minimum distance S (m) for the stopping time and intrusion allowance."""
    s = K_REACH * params.stopping_time_s + params.intrusion_m
    if s <= S_SWITCH:
        return s
    return max(S_SWITCH, K_WALK * params.stopping_time_s + params.intrusion_m)


def speed_scale(separation_m: float, approach_mps: float, params: SSMParams) -> float:
    """Speed scale in [0, 1] for a person at ``separation_m`` approaching at ``approach_mps``
    (negative: leaving). 0 at or inside the protective distance (after subtracting the approach
    over the stopping time), 1 beyond it plus the slow band; monotonic non-decreasing in the
    separation and non-increasing in the approach speed."""
    if not np.isfinite(separation_m):
        return 1.0
    d = separation_m - max(approach_mps, 0.0) * params.stopping_time_s
    s = (d - protective_distance(params)) / params.slow_band_m
    s = float(np.clip(s, 0.0, 1.0))
    return 0.0 if s < params.min_scale else s


@dataclass(frozen=True)
class Cluster:
    """A connected group of unexplained points: ``points`` (m, 3) world m, ``centroid`` (3,),
    ``lo``/``hi`` (3,) the bounding box; ``laser_only``: all its points are laser points
    unexplained by the static map (its height is unknown)."""

    points: F64
    centroid: F64
    lo: F64
    hi: F64
    laser_only: bool = False


def cluster_points(
    points_world: F64, params: SSMParams, laser_world: F64 | None = None
) -> list[Cluster]:
    """Clusters of points (m, 3) in world: 26-connected occupied voxels of ``voxel_m``, at least
    ``min_points`` each, floor and ceiling points dropped. ``laser_world`` (k, 3) optional
    laser points unexplained by the static map, clustered with the others; a cluster of them
    alone is ``laser_only``."""
    p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    las = np.zeros((0, 3)) if laser_world is None else np.asarray(laser_world, np.float64)
    is_las = np.r_[np.zeros(p.shape[0], bool), np.ones(las.shape[0], bool)]
    p = np.concatenate([p, las.reshape(-1, 3)])
    keep = np.all(np.isfinite(p), axis=1) & (p[:, 2] > params.floor_z_m)
    keep &= p[:, 2] < params.max_z_m
    p, is_las = p[keep], is_las[keep]
    if p.shape[0] < params.min_points:
        return []
    lo = p.min(axis=0)
    idx = np.floor((p - lo) / params.voxel_m).astype(np.int64)
    shape = tuple(int(v) for v in idx.max(axis=0) + 1)
    occ = np.zeros(shape, bool)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    labels, n = ndimage.label(occ, structure=np.ones((3, 3, 3), bool))
    lab = labels[idx[:, 0], idx[:, 1], idx[:, 2]]
    out = []
    order = np.argsort(lab, kind="stable")
    bounds = np.searchsorted(lab[order], np.arange(1, n + 2))
    for k in range(n):
        sel = order[bounds[k] : bounds[k + 1]]
        if sel.shape[0] >= params.min_points:
            q = p[sel]
            only = bool(is_las[sel].all())
            out.append(Cluster(q, q.mean(axis=0), q.min(axis=0), q.max(axis=0), only))
    return out


@dataclass(frozen=True)
class Track:
    """A tracked cluster: ``track_id``, last ``centroid`` (3,) m and ``velocity`` (3,) m/s in
    world, ``points`` (m, 3) of the last detection, ``last_seen`` s, ``is_person``, ``frames``
    seen, ``last_moving`` s (the last time it was a moving person or a body; −inf: never),
    ``history`` (time, voxel keys (k, 3)) of the last ``motion_window_s`` and the centre of
    those voxels ``motion_centroid`` (3,) m with its rate of change ``motion_velocity`` (3,)
    m/s (robust to occlusion: classifies motion), while ``velocity`` follows the detection's
    centroid (quick: the approach speed, conservative when occlusion makes it jump)."""

    track_id: int
    centroid: F64
    velocity: F64
    points: F64
    last_seen: float
    is_person: bool
    frames: int = 1
    last_moving: float = -np.inf
    history: tuple[tuple[float, NDArray[np.int64]], ...] = ()
    motion_centroid: F64 = field(default_factory=lambda: np.zeros(3))
    motion_velocity: F64 = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class SeparationReport:
    """Outcome of one SSM update: ``separation_m`` the smallest distance (m) from a person's
    points to the robot's collision surface (inf: nobody), ``approach_mps`` that person's speed
    towards the robot (m/s, negative when leaving), ``scale`` the allowed speed scale,
    ``protective_m`` S, ``n_people`` tracked people, ``n_clusters`` clusters this frame."""

    separation_m: float
    approach_mps: float
    scale: float
    protective_m: float
    n_people: int
    n_clusters: int


PERSON_COLUMN_Z = (0.1, 0.5, 0.9, 1.3, 1.7)
"""m: heights at which a person's detected footprint is replicated for the separation (a person
seen only by the laser scanners, at leg height, still occupies the space up to head height)."""


def _full_height(points: F64, params: SSMParams) -> F64:
    """A person's points (m, 3) on a vertical grid: their (x, y) at every ``PERSON_COLUMN_Z``
    (one point per ``voxel_m`` cell), plus the points themselves."""
    cells = np.unique(np.floor(points[:, :2] / params.voxel_m).astype(np.int64), axis=0)
    xy = (cells + 0.5) * params.voxel_m
    col = np.concatenate([np.c_[xy, np.full(len(xy), z)] for z in PERSON_COLUMN_Z])
    return np.concatenate([points, col])


def is_body(c: Cluster, params: SSMParams) -> bool:
    """Whether a cluster is a standing body: tall, reaching down to the floor; or seen only
    by the laser scanners (unexplained by the static map) with the footprint of a person's
    legs."""
    if c.laser_only:
        return bool(np.max(c.hi[:2] - c.lo[:2]) <= params.standing_footprint_m)
    return bool(c.lo[2] < params.person_foot_z_m and c.hi[2] - c.lo[2] >= params.person_height_m)


class PersonTracker:
    """Detects and tracks people near the robot; :meth:`update` gives the speed scale. One
    tracker can live across arm motions (it then needs no warm-up before the next one)."""

    def __init__(self, model: RobotModel, params: SSMParams | None = None) -> None:
        self.model = model
        self.params = params if params is not None else SSMParams()
        self.tracks: list[Track] = []
        self._next_id = 0
        self.t_last = -np.inf  # sim time (s) of the last update
        self._t_first = np.inf  # start of the current unbroken run of updates

    def warmed_up(self, t: float) -> bool:
        """Whether the tracker has observed continuously up to sim time ``t`` for at least
        ``warmup_s`` (tracks are kept ``forget_s``): its person classification is current."""
        return self._t_first <= t - self.params.warmup_s and (
            t - self.t_last <= self.params.forget_s
        )

    def _motion_centroid(self, history: tuple[tuple[float, NDArray[np.int64]], ...]) -> F64:
        """Centre (3,) m of the voxels a track occupied over its history window: occlusion (the
        arm passing in front of a static object) removes voxels for a while but the window
        still holds them, so a static object does not seem to move; a moving one does."""
        keys = np.unique(np.concatenate([k for _, k in history]), axis=0)
        out: F64 = (keys.astype(np.float64) + 0.5).mean(axis=0) * self.params.voxel_m
        return out

    def _associate(self, clusters: list[Cluster], t: float) -> None:
        prm = self.params
        old = [tr for tr in self.tracks if t - tr.last_seen <= prm.forget_s]
        used: set[int] = set()
        new: list[Track] = []
        for c in clusters:
            keys = np.unique(np.floor(c.points / prm.voxel_m).astype(np.int64), axis=0)
            best, best_d = -1, prm.track_gate_m
            for i, tr in enumerate(old):
                if i in used:
                    continue
                pred = tr.centroid + tr.velocity * (t - tr.last_seen)
                d = float(np.linalg.norm(c.centroid - pred))
                if d < best_d:
                    best, best_d = i, d
            body = is_body(c, prm)
            hist: tuple[tuple[float, NDArray[np.int64]], ...] = ((t, keys),)
            if best < 0:
                new.append(
                    Track(self._next_id, c.centroid, np.zeros(3), c.points, t, body, 1,
                          t if body else -np.inf, hist, self._motion_centroid(hist))
                )  # fmt: skip
                self._next_id += 1
                continue
            tr = old[best]
            used.add(best)
            hist = (*(h for h in tr.history if t - h[0] <= prm.motion_window_s), (t, keys))
            mc = self._motion_centroid(hist)
            dt = max(t - tr.last_seen, 1e-3)
            v = 0.5 * tr.velocity + 0.5 * (c.centroid - tr.centroid) / dt
            vm = 0.5 * tr.motion_velocity + 0.5 * (mc - tr.motion_centroid) / dt
            frames = tr.frames + 1
            fast = frames >= prm.min_track_frames and np.linalg.norm(vm) > prm.person_speed_mps
            last = t if fast or body else tr.last_moving
            person = t - last <= prm.person_hold_s
            new.append(
                Track(tr.track_id, c.centroid, v, c.points, t, person, frames, last, hist, mc, vm)
            )
        # tracks not seen this frame are kept (coasting) until forgotten
        new += [tr for i, tr in enumerate(old) if i not in used]
        self.tracks = new

    def update(
        self,
        points_world: F64,
        t: float,
        q: F64,
        T_world_root: F64,
        laser_world: F64 | None = None,
    ) -> SeparationReport:
        """Cluster the unexplained points (m, 3) seen at time ``t`` s, track, and measure the
        separation of every person to the arm at configuration ``q`` (n,) on base pose
        ``T_world_root`` (4, 4). ``laser_world`` (k, 3): laser points that the static map at
        laser height does not explain either (see the module docstring; None: no map, any laser
        points are in ``points_world``)."""
        prm = self.params
        clusters = cluster_points(points_world, prm, laser_world)
        if t - self.t_last > prm.forget_s:
            self._t_first = t
        self._associate(clusters, t)
        self.t_last = t
        people = [tr for tr in self.tracks if tr.is_person]
        S = protective_distance(prm)
        if not people:
            return SeparationReport(float("inf"), 0.0, 1.0, S, 0, len(clusters))
        c = sphere_centers(self.model, np.asarray(q, float)[None], T_world_root)[0]
        r = self.model.sphere_radius
        best_d, best_v, scale = float("inf"), 0.0, 1.0
        for tr in people:
            pts = _full_height(tr.points, prm)
            d2 = ((pts[:, None, :] - c[None]) ** 2).sum(axis=2)
            dist = np.sqrt(d2) - r[None] - prm.body_margin_m
            k = np.unravel_index(int(np.argmin(dist)), dist.shape)
            d = float(max(dist[k], 0.0))
            toward = c[k[1]] - pts[k[0]]
            nrm = float(np.linalg.norm(toward))
            v = float(tr.velocity @ toward / nrm) if nrm > 1e-9 else 0.0
            s = speed_scale(d, v, prm)
            if s < scale or (s == scale and d < best_d):
                scale = s
            if d < best_d:
                best_d, best_v = d, v
        return SeparationReport(best_d, best_v, scale, S, len(people), len(clusters))
