"""Conservative sphere models of link meshes: every point of the mesh surface lies inside a sphere.

The surface is cut into small triangles (each a piece of an original triangle, edges at most
``max_edge``). Each piece's centroid is moved inward to the centre of the largest ball tangent
there that holds no other surface sample (a point near the medial axis: the shrinking-ball
construction of medial sphere-tree methods). Pieces are clustered by these points (weighted
k-means, in the spirit of the bounding sphere sets of Bradshaw and O'Sullivan), so that a
cluster spans the link's cross-section, and each cluster gets the smallest ball that holds the
three corners of each of its pieces. A ball holds a triangle if and only if it holds its
corners, so coverage is exact by construction, not sampled. Starting from one cluster, the
sphere that reaches farthest beyond the mesh is split in two until none reaches more than
``max_protrusion`` beyond it (measured: points on each sphere outside the other spheres and
outside the mesh — generalized winding number — against their distance to the surface) or
``max_spheres`` is reached. Then each sphere gives up pieces that another sphere already holds
and shrinks to what it keeps.

Fits are cached by the mesh file's content hash (and scale, parameters and algorithm version)
as ``.npy`` files under ``~/.cache/kittingbot/mesh_spheres`` (or ``$KITTINGBOT_CACHE``, or the
folder given): a mesh is fitted once per machine.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numba as nb
import numpy as np

from kittingbot.core.errors import InputError
from kittingbot.planning.robot_model.model import F64

FIT_VERSION = 1
"""Bumped whenever the fitting changes what it returns (invalidates the cache)."""
ROUND_OFF = 1e-6
"""m added to every fitted radius so that floating-point round-off cannot uncover a corner."""


@dataclass(frozen=True)
class MeshSphereParams:
    """How a link mesh becomes covering spheres (see the module doc)."""

    max_protrusion: float = 0.02
    """m: the spheres reach at most this far beyond the mesh surface (unless ``max_spheres``
    stops the refinement first)."""
    max_spheres: int = 32
    """Most spheres for one mesh."""
    max_edge: float = 0.02
    """m: the surface is cut into pieces with edges at most this long before clustering."""
    kmeans_iterations: int = 30
    """Lloyd iterations of each k-means clustering."""
    probes_per_sphere: int = 64
    """Points on each sphere at which its protrusion is measured."""

    def __post_init__(self) -> None:
        if self.max_protrusion <= 0 or self.max_edge <= 0 or self.max_spheres < 1:
            raise ValueError("MeshSphereParams needs max_protrusion > 0, max_edge > 0, ≥ 1 sphere")


def default_cache_dir() -> Path:
    """``$KITTINGBOT_CACHE/mesh_spheres`` if set, else ``~/.cache/kittingbot/mesh_spheres``."""
    base = os.environ.get("KITTINGBOT_CACHE")
    root = Path(base) if base else Path.home() / ".cache" / "kittingbot"
    return root / "mesh_spheres"


def load_mesh(path: Path, scale: F64 | None = None) -> tuple[F64, np.ndarray]:
    """Vertices (V, 3) m (times ``scale`` (3,)) and faces (F, 3) of a mesh file (OBJ, STL, PLY,
    OFF, GLB); InputError naming the file when it cannot be read or has no triangles."""
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh", process=True)
    except Exception as e:  # trimesh raises many types for unreadable or unknown files
        raise InputError(f"{path}: cannot read the mesh ({e})") from e
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), np.int64)
    if faces.shape[0] == 0:
        raise InputError(f"{path}: the mesh has no triangles")
    v = np.asarray(mesh.vertices, np.float64)  # type: ignore[attr-defined]
    if scale is not None:
        v = v * np.asarray(scale, np.float64)
    return v, faces


def fit_mesh_spheres(
    path: Path,
    scale: F64 | None = None,
    params: MeshSphereParams | None = None,
    cache_dir: Path | None = None,
) -> F64:
    """Spheres (K, 4): x, y, z, r m in the mesh's frame, covering the surface of the mesh file at
    ``path`` (vertices times ``scale``); cached (see the module doc)."""
    prm = params if params is not None else MeshSphereParams()
    sc = np.ones(3) if scale is None else np.asarray(scale, np.float64).reshape(3)
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise InputError(f"{path}: cannot read the mesh ({e})") from e
    h = hashlib.sha256(data)
    h.update(np.asarray(sc, np.float64).tobytes())
    return _cached(h, prm, cache_dir, lambda: load_mesh(Path(path), sc))


def fit_array_spheres(
    vertices: F64,
    faces: np.ndarray,
    params: MeshSphereParams | None = None,
    cache_dir: Path | None = None,
) -> F64:
    """Spheres (K, 4) covering a mesh given as vertices (V, 3) m and faces (F, 3) (e.g. a
    scene's mesh object); cached by the arrays' content."""
    v = np.ascontiguousarray(vertices, np.float64)
    f = np.ascontiguousarray(faces, np.int64)
    h = hashlib.sha256(v.tobytes())
    h.update(f.tobytes())
    return _cached(h, params or MeshSphereParams(), cache_dir, lambda: (v, f))


def _cached(
    h: hashlib._Hash,
    prm: MeshSphereParams,
    cache_dir: Path | None,
    mesh: Callable[[], tuple[F64, np.ndarray]],
) -> F64:
    """The fit of ``mesh()`` under the content hash ``h``: from the cache or fitted and stored."""
    h.update(repr((FIT_VERSION, prm)).encode())
    folder = cache_dir if cache_dir is not None else default_cache_dir()
    cached = folder / f"{h.hexdigest()[:32]}.npy"
    if cached.exists():
        return np.load(cached)
    v, f = mesh()
    spheres = fit_spheres(v, f, prm)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_suffix(f".{os.getpid()}.tmp.npy")
        np.save(tmp, spheres)
        tmp.replace(cached)
    except OSError:
        pass  # a read-only cache only costs a refit next time
    return spheres


def fit_spheres(vertices: F64, faces: np.ndarray, params: MeshSphereParams) -> F64:
    """Spheres (K, 4) covering the surface of the triangle mesh (see the module doc)."""
    import trimesh

    mesh_tri = np.ascontiguousarray(vertices[faces], np.float64)
    v, f = trimesh.remesh.subdivide_to_size(vertices, faces, params.max_edge)
    tri = np.ascontiguousarray(np.asarray(v, np.float64)[np.asarray(f, np.int64)])  # pieces
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    keep = area > 1e-14
    tri, cross, area = tri[keep], cross[keep], area[keep]
    medial = _medial_points(tri, cross / (2 * area[:, None]), mesh_tri)
    probes = _fibonacci(params.probes_per_sphere)
    label = np.zeros(len(tri), np.int64)
    balls = [_ball(tri[label == 0])]
    prot = [_protrusion_each(np.array(balls), mesh_tri, probes)[0]]
    while len(balls) < params.max_spheres:
        j = int(np.argmax(prot))
        if prot[j] <= params.max_protrusion:
            break
        members = np.flatnonzero(label == j)
        if len(members) < 2:
            break
        half = _kmeans(medial[members], area[members], 2, params.kmeans_iterations)
        if half.min() == half.max():  # medial points coincide: split the surface instead
            half = _kmeans(tri[members].mean(axis=1), area[members], 2, params.kmeans_iterations)
        label[members[half == 1]] = len(balls)
        old = balls[j]
        balls[j] = _ball(tri[label == j])
        balls.append(_ball(tri[label == len(balls)]))
        B = np.array(balls)
        # only spheres that met the old one can have had probes hidden by it
        near = np.linalg.norm(B[:, :3] - old[:3], axis=1) < B[:, 3] + old[3]
        prot.append(0.0)
        idx = np.flatnonzero(near)
        P = np.array(prot)
        P[idx] = _protrusion_each(B, mesh_tri, probes, idx)
        prot = list(P)
    out = _shrink(tri, np.array(balls))
    out[:, 3] += ROUND_OFF
    return out


def _ball(tri: F64) -> F64:
    """(4,): the enclosing ball of the corners of pieces (T, 3, 3)."""
    c, r = enclosing_ball(tri.reshape(-1, 3))
    return np.array([c[0], c[1], c[2], r])


@nb.njit(cache=True)
def _ray_distance(o, d, tri):  # pragma: no cover
    """Distance along the unit ray o + t d (t > 1e-7) to the first triangle hit, inf if none
    (Möller–Trumbore)."""
    best = np.inf
    for t in range(tri.shape[0]):
        a = tri[t, 0]
        e1 = tri[t, 1] - a
        e2 = tri[t, 2] - a
        px = d[1] * e2[2] - d[2] * e2[1]
        py = d[2] * e2[0] - d[0] * e2[2]
        pz = d[0] * e2[1] - d[1] * e2[0]
        det = e1[0] * px + e1[1] * py + e1[2] * pz
        if abs(det) < 1e-14:
            continue
        inv = 1.0 / det
        s = o - a
        u = (s[0] * px + s[1] * py + s[2] * pz) * inv
        if u < 0.0 or u > 1.0:
            continue
        qx = s[1] * e1[2] - s[2] * e1[1]
        qy = s[2] * e1[0] - s[0] * e1[2]
        qz = s[0] * e1[1] - s[1] * e1[0]
        v = (d[0] * qx + d[1] * qy + d[2] * qz) * inv
        if v < 0.0 or u + v > 1.0:
            continue
        h = (e2[0] * qx + e2[1] * qy + e2[2] * qz) * inv
        if 1e-7 < h < best:
            best = h
    return best


@nb.njit(cache=True)
def _medial_kernel(c, n, q, tri, out):  # pragma: no cover
    """Near-medial points (M, 3) of surface points c with outward normals n (M, 3): the centre
    of the largest ball tangent at c, on the inner side, that holds no surface sample q (Q, 3)
    (the shrinking-ball construction), its radius capped at half the distance across the solid
    along the inward normal. Points whose normal points outward the wrong way (inconsistent
    winding) use the other side; points with no opposite side stay where they are."""
    for m in range(c.shape[0]):
        d = -n[m]
        t = _ray_distance(c[m], d, tri)
        if not np.isfinite(t):
            d = n[m]
            t = _ray_distance(c[m], d, tri)
        if not np.isfinite(t):
            out[m] = c[m]
            continue
        r = 0.5 * t
        for k in range(q.shape[0]):
            e0 = q[k, 0] - c[m, 0]
            e1 = q[k, 1] - c[m, 1]
            e2 = q[k, 2] - c[m, 2]
            along = e0 * d[0] + e1 * d[1] + e2 * d[2]
            if along > 1e-9:
                r = min(r, (e0 * e0 + e1 * e1 + e2 * e2) / (2.0 * along))
        out[m] = c[m] + r * d


def _medial_points(tri: F64, normals: F64, mesh_tri: F64) -> F64:
    """Near-medial points (M, 3) of surface pieces (M, 3, 3) (see :func:`_medial_kernel`)."""
    c = np.ascontiguousarray(tri.mean(axis=1))
    q = np.ascontiguousarray(np.concatenate([c, tri.reshape(-1, 3)]))
    out = np.empty_like(c)
    _medial_kernel(c, np.ascontiguousarray(normals), q, mesh_tri, out)
    return out


def _fibonacci(n: int) -> F64:
    """n unit vectors spread evenly over the sphere."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    th = np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)


def _kmeans(x: F64, w: F64, k: int, iters: int) -> np.ndarray:
    """Cluster labels (N,) of weighted points (N, 3): deterministic k-means++ seeding, Lloyd."""
    rng = np.random.default_rng(0)
    c = np.empty((k, 3))
    c[0] = x[int(np.argmax(w))]
    d2 = ((x - c[0]) ** 2).sum(axis=1)
    for j in range(1, k):
        p = w * d2
        c[j] = x[int(rng.choice(len(x), p=p / p.sum()))] if p.sum() > 0 else x[j % len(x)]
        d2 = np.minimum(d2, ((x - c[j]) ** 2).sum(axis=1))
    label = np.zeros(len(x), np.int64)
    for _ in range(iters):
        new = np.argmin(((x[:, None] - c[None]) ** 2).sum(axis=2), axis=1)
        if _ and np.array_equal(new, label):
            break
        label = new
        for j in range(k):
            sel = label == j
            if np.any(sel):
                c[j] = (x[sel] * w[sel, None]).sum(axis=0) / w[sel].sum()
    return label


@nb.njit(cache=True)
def _ball_kernel(p, iters, out):  # pragma: no cover
    """Bădoiu–Clarkson iterations toward the minimum enclosing ball of p (m, 3), then the exact
    largest distance: ``out`` (4,) = centre, radius."""
    c = np.zeros(3)
    for k in range(p.shape[0]):
        c += p[k]
    c /= p.shape[0]
    for i in range(1, iters + 1):
        best, far = -1.0, 0
        for k in range(p.shape[0]):
            d = (p[k, 0] - c[0]) ** 2 + (p[k, 1] - c[1]) ** 2 + (p[k, 2] - c[2]) ** 2
            if d > best:
                best, far = d, k
        c += (p[far] - c) / (i + 1)
    r2 = 0.0
    for k in range(p.shape[0]):
        r2 = max(r2, (p[k, 0] - c[0]) ** 2 + (p[k, 1] - c[1]) ** 2 + (p[k, 2] - c[2]) ** 2)
    out[:3] = c
    out[3] = np.sqrt(r2)


def enclosing_ball(p: F64, iters: int = 300) -> tuple[F64, float]:
    """A small ball (centre (3,), radius m) holding every point of p (m, 3) (near-minimal)."""
    out = np.empty(4)
    _ball_kernel(np.ascontiguousarray(p, dtype=np.float64), iters, out)
    return out[:3].copy(), float(out[3])


def _holds(spheres: F64, tri: F64) -> np.ndarray:
    """(T, K): whether sphere k holds all three corners of piece t."""
    d = np.linalg.norm(tri[:, :, None, :] - spheres[None, None, :, :3], axis=3)  # (T, 3, K)
    return (d <= spheres[None, None, :, 3]).all(axis=1)


def _shrink(tri: F64, spheres: F64) -> F64:
    """Spheres shrunk, largest first, to the pieces no other sphere holds (coverage kept)."""
    sph = spheres.copy()
    hold = _holds(sph, tri)
    owner = np.argmax(hold, axis=1)  # some sphere holds each piece (its own cluster's ball)
    for j in np.argsort(-sph[:, 3]):
        others = hold.copy()
        others[:, j] = False
        mine = (owner == j) | (hold[:, j] & ~others.any(axis=1))
        need = mine & ~others.any(axis=1)
        if not np.any(need):
            sph[j, 3] = 0.0
            hold[:, j] = False
            continue
        c, r = enclosing_ball(tri[need].reshape(-1, 3))
        if r < sph[j, 3]:
            sph[j, :3], sph[j, 3] = c, r
        hold[:, j] = (np.linalg.norm(tri - sph[j, :3], axis=2) <= sph[j, 3]).all(axis=1)
        owner = np.where(hold[:, j] & need, j, owner)
    keep = sph[:, 3] > 0
    assert _holds(sph[keep], tri).any(axis=1).all()
    return sph[keep]


@nb.njit(cache=True)
def _tri_dist2(p, a, b, c):  # pragma: no cover
    """Squared distance from point p to triangle (a, b, c) (closest-point regions, Ericson)."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = ab @ ap
    d2 = ac @ ap
    if d1 <= 0 and d2 <= 0:
        q = a
    else:
        bp = p - b
        d3 = ab @ bp
        d4 = ac @ bp
        if d3 >= 0 and d4 <= d3:
            q = b
        else:
            vc = d1 * d4 - d3 * d2
            if vc <= 0 and d1 >= 0 and d3 <= 0:
                q = a + ab * (d1 / (d1 - d3))
            else:
                cp = p - c
                d5 = ab @ cp
                d6 = ac @ cp
                if d6 >= 0 and d5 <= d6:
                    q = c
                else:
                    vb = d5 * d2 - d1 * d6
                    if vb <= 0 and d2 >= 0 and d6 <= 0:
                        q = a + ac * (d2 / (d2 - d6))
                    else:
                        va = d3 * d6 - d5 * d4
                        if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
                            q = b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
                        else:
                            den = 1.0 / (va + vb + vc)
                            q = a + ab * (vb * den) + ac * (vc * den)
    d = p - q
    return d @ d


@nb.njit(cache=True)
def surface_distance_and_winding(points, tri, dist, wind):  # pragma: no cover
    """Distance (m) to the surface of triangles ``tri`` (T, 3, 3) and generalized winding number
    (≈ 1 inside a closed surface, 0 outside) of each point (M, 3), into ``dist``, ``wind`` (M,)."""
    for m in range(points.shape[0]):
        p = points[m]
        best = np.inf
        w = 0.0
        for t in range(tri.shape[0]):
            best = min(best, _tri_dist2(p, tri[t, 0], tri[t, 1], tri[t, 2]))
            A = tri[t, 0] - p
            B = tri[t, 1] - p
            C = tri[t, 2] - p
            la = np.sqrt(A @ A)
            lb = np.sqrt(B @ B)
            lc = np.sqrt(C @ C)
            cr = np.array([B[1] * C[2] - B[2] * C[1], B[2] * C[0] - B[0] * C[2],
                           B[0] * C[1] - B[1] * C[0]])  # fmt: skip
            num = A @ cr
            den = la * lb * lc + (A @ B) * lc + (A @ C) * lb + (B @ C) * la
            w += 2.0 * np.arctan2(num, den)
        dist[m] = np.sqrt(best)
        wind[m] = w / (4.0 * np.pi)


def _protrusion_each(
    spheres: F64, mesh_tri: F64, probes: F64, which: np.ndarray | None = None
) -> F64:
    """How far (m) each sphere (K,) (or those of index ``which``) reaches beyond the mesh: the
    largest surface distance of its probe points that lie outside every other sphere and
    outside the mesh (0 if none)."""
    K = len(spheres)
    idx = np.arange(K) if which is None else np.asarray(which)
    pts = (spheres[idx, None, :3] + spheres[idx, None, 3:] * probes[None]).reshape(-1, 3)
    own = np.repeat(idx, len(probes))
    d = np.linalg.norm(pts[:, None] - spheres[None, :, :3], axis=2) - spheres[None, :, 3]
    d[np.arange(len(pts)), own] = np.inf
    outer = (d > 0).all(axis=1)
    out = np.zeros(K)
    if not np.any(outer):
        return out
    dist = np.empty(int(outer.sum()))
    wind = np.empty_like(dist)
    surface_distance_and_winding(np.ascontiguousarray(pts[outer]), mesh_tri, dist, wind)
    outside = wind < 0.5
    np.maximum.at(out, own[outer][outside], dist[outside])
    return out[idx]


def protrusion(spheres: F64, vertices: F64, faces: np.ndarray, n_probes: int = 256) -> float:
    """How far (m) the union of spheres (K, 4) reaches beyond a triangle mesh at most (probed)."""
    tri = np.ascontiguousarray(np.asarray(vertices, np.float64)[faces])
    return float(_protrusion_each(spheres, tri, _fibonacci(n_probes)).max())
