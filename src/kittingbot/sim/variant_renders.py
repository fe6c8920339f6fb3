"""Synthetic PTSS depth of a part hanging in the gripper, for the variant recognizer (paper §4.3).

:class:`VariantScene` is a small MjSpec world: the robot's ``iiwa_link_6`` subtree (link 6 and 7,
the gripper and its fingers, copied from the robot MJCF like ``sim/free_gripper.py`` copies the
gripper), one mocap body per part shape (the CAD meshes ``es1``, ``es2``, ``pipe`` and optional
distractor supports), a floor, a table-like box in the background and a camera with the PTSS
D435 focal lengths. Every body is placed kinematically (no physics): a part is rigidly attached
at its grasp in the TCP frame.

To keep a sample cheap the camera renders only a window of the PTSS image (same focal lengths
and pixel grid as a ``WINDOW_PX`` × ``WINDOW_PX`` image centred on the optical axis, which is
aimed at the TCP with a small aiming error): the square of pixels centred on the TCP's
projection that spans ``FIELD_M`` at the TCP's depth plus ``BORDER_PX`` (a pinhole sub-image;
its ``CameraInfo`` carries the shifted principal point). Far views cost a fraction of near ones.
The clean depth goes through the sensors' noise model
(:func:`~kittingbot.sensors.depth_noise.corrupt_depth` with the PTSS parameters and a material
image: the supports are metal, the pipe rubber).

Randomized per view (:func:`sample_view`): grasp offset along the plate / hose, grasp depth,
the part's swing about the closing axis, which finger holds the flange, the finger opening
(± 1 mm), the gripper's orientation (approach down ± 20°, any yaw), wrist joints 6 and 7, the
PTSS distance 0.6–1.5 m and its elevation, the background box, and the sensor noise.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import manifold3d
import mujoco
import numpy as np
import trimesh
from numpy.typing import NDArray

from kittingbot.assets.parts.cad import (
    PIPE,
    SUPPORTS,
    Boss,
    Hole,
    Rib,
    SupportSpec,
    mesh_path,
    support_mesh,
)
from kittingbot.assets.robot import (
    FINGER_JOINTS,
    GRIPPER,
    ROBOT_XML,
    TCP_SITE,
    mujoco_principal_pixel,
)
from kittingbot.assets.robot import PTSS_CAMERA as PTSS_SPEC
from kittingbot.core.errors import InputError
from kittingbot.core.records import CameraInfo, RGBDFrame
from kittingbot.core.transforms import R_to_quat, T_from_Rt, invert, rot_x, rot_y, rot_z
from kittingbot.sensors import depth_noise
from kittingbot.sim.cameras import CameraRenderer, T_world_optical, camera_id
from kittingbot.sim.parts import METAL_LOOK, METAL_MATERIAL, RUBBER_LOOK, RUBBER_MATERIAL

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]

WINDOW_PX = 296
"""Side (px) of the largest rendered window, centred on the optical axis: 0.29 m at the nearest
distance (f ≈ 612 px). Views nearer than ≈ 0.63 m, whose TCP-centred field would not fit, render
all of it."""
FIELD_M = 0.3
"""m, side of the rendered field at the TCP's depth (the recognizer crops 0.28 m)."""
BORDER_PX = 4
"""px added on each side of the field (room for the noise model's filters)."""
DISTANCE_RANGE = (0.6, 1.5)
"""m, PTSS optical centre to TCP."""
ELEVATION_RANGE = (0.15, 0.8)
"""rad, angle below the horizontal of the PTSS's line of sight to the TCP (it looks down)."""
AIM_SIGMA = 0.015
"""m, σ per axis of the point the PTSS aims at around the TCP (the pan-tilt's pointing error)."""
TILT_MAX = 0.35
"""rad, largest tilt of the approach axis from straight down."""
SWING_MAX = 0.25
"""rad, largest swing of the part about the closing axis (it turns in the pads while lifted)."""
TCP_HEIGHT = 1.2
"""m, height of the TCP above the floor while the part is inspected."""
BOX_GAP_RANGE = (0.25, 1.2)
"""m, gap along the line of sight between the TCP and the nearest possible point of the
background box (the box never occludes the part)."""
PARKED = np.array([0.0, 0.0, -50.0])
"""Where unused shapes wait (below the floor, out of every view)."""
HIDDEN_GROUP = 5
"""Geom group of the shapes not in the current view: not drawn (the renderer shows groups
0–2), so a scene with hundreds of outlier meshes renders as fast as one with three."""

_KNOWN_SHAPES = ("es1", "es2", "pipe")


def distractor_specs(n: int, rng: np.random.Generator) -> tuple[SupportSpec, ...]:
    """``n`` random bracket shapes that are neither ES1 nor ES2 (seeded).

    Plate 0.10–0.22 × 0.06–0.14 m, flange 0–0.08 m, 0–3 ribs, 0–5 holes; a shape whose plate is
    within 20 mm of the supports' and whose flange is within 10 mm of ES1's or ES2's is redrawn.
    """
    out: list[SupportSpec] = []
    while len(out) < n:
        L, H = rng.uniform(0.10, 0.22), rng.uniform(0.06, 0.14)
        fl = rng.uniform(0.0, 0.08)
        near = abs(L - 0.165) < 0.02 and abs(H - 0.10) < 0.02
        if near and min(abs(fl - 0.040), abs(fl - 0.055)) < 0.01:
            continue
        t = rng.uniform(0.005, 0.01)
        ribs = tuple(
            Rib(float(x), 0.008, max(0.6 * fl, 0.005), rng.uniform(0.015, 0.035))
            for x in np.sort(rng.uniform(-0.4 * L, 0.4 * L, size=int(rng.integers(0, 4))))
            if fl > 0.015
        )
        holes = []
        for _ in range(int(rng.integers(0, 6))):
            d = min(rng.uniform(0.008, 0.025), (H - 0.012) / 2 - 0.001)
            holes.append(
                Hole(
                    float(rng.uniform(-L / 2 + d, L / 2 - d)),
                    float(rng.uniform(d, H - 0.012 - d)),
                    float(d),
                )
            )
        k = len(out)
        out.append(
            SupportSpec(f"distractor {k}", f"d{k}", L, H, t, max(fl, 0.0), t, ribs, tuple(holes))
        )
    return tuple(out)


def _fit_holes(holes: tuple[Hole, ...], L: float, H: float, t_flange: float) -> tuple[Hole, ...]:
    """The holes that still lie inside a plate of length ``L`` and height ``H`` (m)."""
    return tuple(
        h
        for h in holes
        if abs(h.x) + h.diameter / 2 < L / 2 - 0.003
        and h.diameter / 2 + 0.003 < h.z < H - t_flange - h.diameter / 2 - 0.003
    )


def _ribs_under(
    xs: F64, flange: float, H: float, t_flange: float, rng: np.random.Generator
) -> tuple[Rib, ...]:
    """Ribs at ``xs`` under a flange of length ``flange`` (none below 15 mm of flange)."""
    if flange < 0.015:
        return ()
    leg_z_max = max(0.6 * (H - t_flange), 0.01)
    return tuple(
        Rib(
            float(x),
            float(rng.uniform(0.005, 0.012)),
            float(rng.uniform(0.5, 0.9) * flange),
            float(min(rng.uniform(0.02, 0.045), leg_z_max)),
        )
        for x in xs
    )


def _like_a_support(s: SupportSpec) -> bool:
    """Whether ``s`` has the envelope (plate, flange within 8–15 mm), rib count and boss of ES1
    or ES2: too close to call an outlier."""
    return any(
        abs(s.plate_length - k.plate_length) < 0.015
        and abs(s.plate_height - k.plate_height) < 0.012
        and abs(s.plate_thickness - k.plate_thickness) < 0.006
        and abs(s.flange_length - k.flange_length) < 0.01
        and len(s.ribs) == len(k.ribs)
        and bool(s.bosses) == bool(k.bosses)
        for k in SUPPORTS.values()
    )


def _mutant_spec(code: str, rng: np.random.Generator) -> SupportSpec:
    """ES1 or ES2 with one to three visible changes (flange ±12–30 mm, plate length ±20–50 mm,
    plate height ±15–40 mm, other ribs, boss added/removed/moved, a much thicker plate, 0–5
    holes Ø 6–26 mm re-drawn); a rib change alone is too subtle and comes with a flange change;
    redrawn while :func:`_like_a_support` (so a hole change always comes with another)."""
    while True:
        spec = _mutate(code, rng)
        if not _like_a_support(spec):
            return spec


def _mutate(code: str, rng: np.random.Generator) -> SupportSpec:
    base = SUPPORTS["es1" if rng.random() < 0.5 else "es2"]
    L, H, t = base.plate_length, base.plate_height, base.plate_thickness
    fl, tf = base.flange_length, base.flange_thickness
    ribs, bosses, holes = base.ribs, base.bosses, base.holes
    changes = list(rng.choice(7, size=int(rng.integers(1, 4)), replace=False))
    if changes == [3]:
        changes = [3, 0]
    for c in changes:
        sign = 1.0 if rng.random() < 0.5 else -1.0
        if c == 0:
            fl = float(np.clip(fl + sign * rng.uniform(0.012, 0.03), 0.0, 0.09))
            fl = fl if fl >= 0.008 else 0.0
        elif c == 1:
            L = float(L + sign * rng.uniform(0.02, 0.05))
        elif c == 2:
            H = float(H + sign * rng.uniform(0.015, 0.04))
        elif c == 3:
            n_ribs = int(rng.choice([k for k in range(4) if k != len(ribs)]))
            xs = np.sort(rng.uniform(-0.4 * L, 0.4 * L, n_ribs)) if n_ribs > 1 else np.zeros(n_ribs)
            ribs = _ribs_under(xs, max(fl, 0.016), H, tf, rng)
        elif c == 4:
            if bosses and rng.random() < 0.5:
                bosses = ()
            else:
                x, z = rng.uniform(-0.3, 0.3) * L, rng.uniform(0.3, 0.6) * H
                d = rng.uniform(0.02, 0.035)
                bosses = (Boss(float(x), float(z), float(d), float(rng.uniform(0.008, 0.02))),)
                holes = (*holes, Hole(float(x), float(z), float(0.45 * d)))
        elif c == 5:
            t = float(rng.uniform(0.015, 0.03))
        else:
            holes = tuple(
                Hole(float(rng.uniform(-0.4, 0.4) * L), float(rng.uniform(0.15, 0.6) * H), d)
                for d in rng.uniform(0.006, 0.026, int(rng.integers(0, 6)))
            )
    ribs = tuple(r for r in ribs if abs(r.x) < L / 2 - r.thickness) if fl >= 0.015 else ()
    ribs = tuple(
        Rib(r.x, r.thickness, min(r.leg_y, 0.9 * fl), min(r.leg_z, 0.6 * (H - tf))) for r in ribs
    )
    holes = _fit_holes(holes, L, H, tf)
    bores = {(h.x, h.z) for h in holes}
    bosses = tuple(b for b in bosses if (b.x, b.z) in bores)
    return SupportSpec(f"mutant {code}", code, L, H, t, fl, tf, ribs, holes, bosses)


@dataclass(frozen=True)
class Solid:
    """A CSG primitive of an :class:`OutlierShape` (m, deg). ``kind`` "box": ``size`` its
    (x, y, z) extents; "cylinder": ``size`` = (outer diameter, inner diameter — 0 for a solid
    one, length) along its local z; "wedge": a right-triangle prism, ``size`` = (thickness
    along x, leg along +y, leg along −z) with the right angle at ``center``. ``center`` (3,)
    and ``rotation_deg`` (3,) (about the global x, then y, then z axis, as ``manifold3d``)
    place it in the shape frame. Any numbers given are stored as tuples of 3 Python floats
    (hashable, comparable)."""

    kind: str
    size: tuple[float, ...]
    center: tuple[float, ...] = (0.0, 0.0, 0.0)
    rotation_deg: tuple[float, ...] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("size", "center", "rotation_deg"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != 3:
                raise ValueError(f"Solid.{name} needs 3 numbers, got {len(v)}")
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class OutlierShape:
    """A procedural training outlier (not a support): the union of ``solids`` minus ``cuts``,
    in a frame with z up (it is grasped from above across its top section, fingers closing
    along y). ``family``: plate, angle (L/T/U/Z profiles), block, ring, tube or csg."""

    name: str
    code: str
    family: str
    solids: tuple[Solid, ...]
    cuts: tuple[Solid, ...] = ()


_SEGMENTS = 24
"""Segments of a cylinder's circle in outlier meshes."""


def _manifold(s: Solid) -> manifold3d.Manifold:
    if s.kind == "box":
        m = manifold3d.Manifold.cube(s.size, center=True)
    elif s.kind == "wedge":
        t, ly, lz = s.size
        pts = [(x, y, z) for x in (-t / 2, t / 2) for y, z in ((0, 0), (ly, 0), (0, -lz))]
        m = manifold3d.Manifold.hull_points(pts)
    elif s.kind == "cylinder":
        d, d_in, length = s.size
        m = manifold3d.Manifold.cylinder(length, d / 2, circular_segments=_SEGMENTS, center=True)
        if d_in > 0.0:
            bore = manifold3d.Manifold.cylinder(
                length + 0.002, d_in / 2, circular_segments=_SEGMENTS, center=True
            )
            m = m - bore
    else:
        raise ValueError(f"unknown primitive kind {s.kind!r}")
    return m.rotate(s.rotation_deg).translate(s.center)


@functools.lru_cache(maxsize=1024)
def outlier_mesh(shape: OutlierShape) -> trimesh.Trimesh:
    """Watertight mesh (m, shape frame) of ``shape`` (cached)."""
    body = manifold3d.Manifold.batch_boolean(
        [_manifold(s) for s in shape.solids], manifold3d.OpType.Add
    )
    if shape.cuts:
        cuts = manifold3d.Manifold.batch_boolean(
            [_manifold(s) for s in shape.cuts], manifold3d.OpType.Add
        )
        body = body - cuts
    mesh = body.to_mesh()
    return trimesh.Trimesh(
        np.asarray(mesh.vert_properties[:, :3], np.float64),
        np.asarray(mesh.tri_verts, np.int64),
        process=False,
    )


@functools.lru_cache(maxsize=1024)
def _top_section(shape: OutlierShape) -> tuple[float, float, float, float, float]:
    """(x_lo, x_hi, y_lo, y_hi, z_top) m of the mesh's vertices within 15 mm of its top: where
    the fingers close."""
    v = outlier_mesh(shape).vertices
    z_top = float(v[:, 2].max())
    top = v[v[:, 2] >= z_top - 0.015]
    lo, hi = top.min(axis=0), top.max(axis=0)
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), z_top


def _y_holes(
    rng: np.random.Generator, n: int, x_half: float, z_lo: float, z_hi: float, d_max: float
) -> list[Solid]:
    """``n`` through-holes along y, Ø 5 mm … ``d_max``, inside x ∈ ±x_half, z ∈ [z_lo, z_hi]."""
    out = []
    for _ in range(n):
        d = rng.uniform(0.005, max(d_max, 0.0055))
        if x_half <= d / 2 + 0.002 or z_hi - z_lo <= d + 0.004:
            continue
        x = rng.uniform(-x_half + d / 2 + 0.002, x_half - d / 2 - 0.002)
        z = rng.uniform(z_lo + d / 2 + 0.002, z_hi - d / 2 - 0.002)
        out.append(Solid("cylinder", (d, 0.0, 0.2), (x, 0.0, z), (90.0, 0.0, 0.0)))
    return out


def _plate_shape(rng: np.random.Generator) -> tuple[tuple[Solid, ...], tuple[Solid, ...]]:
    """An upright plate 0.05–0.32 × 0.03–0.22 m, 3–20 mm thick, 0–8 holes, 0–2 slots."""
    L, H, t = rng.uniform(0.05, 0.32), rng.uniform(0.03, 0.22), rng.uniform(0.003, 0.02)
    cuts = _y_holes(rng, int(rng.integers(0, 9)), L / 2, 0.0, H, min(0.04, 0.6 * H))
    for _ in range(int(rng.integers(0, 3))):
        w, ln = rng.uniform(0.006, 0.015), rng.uniform(0.015, min(0.06, 0.6 * L))
        x, z = rng.uniform(-0.3, 0.3) * L, rng.uniform(0.25, 0.6) * H
        cuts.append(Solid("box", (ln, 0.2, w), (x, 0.0, z)))
    plate = Solid("box", (L, t, H), (0.0, 0.0, H / 2))
    return (plate,), tuple(cuts)


def _angle_shape(rng: np.random.Generator) -> tuple[tuple[Solid, ...], tuple[Solid, ...]]:
    """An L (55 %: the supports' own topology, the hardest negatives), T, U or Z profile: plate
    0.04–0.34 × 0.03–0.24 m, 3–16 mm thick, flanges 10–110 mm, 0–4 stiffeners, 0–7 plate holes,
    0–3 flange holes; never ES1/ES2-like (an L profile within 20 mm of their plate and 12 mm of
    their flanges is redrawn)."""
    while True:
        form = str(rng.choice(["L", "T", "U", "Z"], p=[0.55, 0.15, 0.15, 0.15]))
        L, H = rng.uniform(0.04, 0.34), rng.uniform(0.03, 0.24)
        t, f, tf = rng.uniform(0.003, 0.016), rng.uniform(0.01, 0.11), rng.uniform(0.003, 0.016)
        near = abs(L - 0.165) < 0.02 and abs(H - 0.10) < 0.02
        if not (form == "L" and near and min(abs(f - 0.040), abs(f - 0.055)) < 0.012):
            break
    solids = [Solid("box", (L, t, H), (0.0, 0.0, H / 2))]
    top = H - tf / 2
    if form == "T":
        solids.append(Solid("box", (L, 2 * f + t, tf), (0.0, 0.0, top)))
    else:
        solids.append(Solid("box", (L, f + t, tf), (0.0, f / 2, top)))
    if form in ("U", "Z"):
        sign = 1.0 if form == "U" else -1.0
        solids.append(Solid("box", (L, f + t, tf), (0.0, sign * f / 2, tf / 2)))
    for x in rng.uniform(-0.45 * L, 0.45 * L, int(rng.integers(0, 5))):
        if f > 0.015:
            size = (rng.uniform(0.004, 0.012), rng.uniform(0.4, 0.9) * f, rng.uniform(0.3, 0.7) * H)
            solids.append(Solid("wedge", size, (float(x), t / 2 - 0.001, H - tf + 0.001)))
    cuts = _y_holes(rng, int(rng.integers(0, 8)), L / 2, tf, H - tf, min(0.035, 0.5 * H))
    for _ in range(int(rng.integers(0, 4))):
        d = rng.uniform(0.005, min(0.025, max(0.8 * f, 0.0055)))
        if f > d + 0.006:
            x = rng.uniform(-0.45, 0.45) * L
            cuts.append(Solid("cylinder", (d, 0.0, 0.1), (x, t / 2 + f / 2, top)))
    return tuple(solids), tuple(cuts)


def _block_shape(rng: np.random.Generator) -> tuple[tuple[Solid, ...], tuple[Solid, ...]]:
    """A block 20–180 mm per side with 0–2 pockets, 0–4 holes and maybe a chamfered edge."""
    size = rng.uniform(0.02, 0.18, 3)
    body = (Solid("box", tuple(size), (0.0, 0.0, size[2] / 2)),)
    cuts = []
    for _ in range(int(rng.integers(0, 3))):
        p = size * rng.uniform(0.2, 0.6, 3)
        c = (rng.uniform(-0.3, 0.3, 3) * size) + np.array([0.0, 0.0, size[2] / 2])
        c[int(rng.integers(3))] += size[2] / 2  # open to one face
        cuts.append(Solid("box", tuple(p), tuple(c)))
    for _ in range(int(rng.integers(0, 5))):
        d = rng.uniform(0.005, 0.4 * min(size[0], size[2]))
        x, z = rng.uniform(-0.35, 0.35) * size[0], rng.uniform(0.15, 0.85) * size[2]
        cuts.append(Solid("cylinder", (d, 0.0, 1.0), (x, 0.0, z), (90.0, 0.0, 0.0)))
    if rng.random() < 0.4:
        e = rng.uniform(0.3, 0.7) * min(size[1], size[2])
        cuts.append(Solid("box", (1.0, e, e), (0.0, size[1] / 2, size[2]), (45.0, 0.0, 0.0)))
    return tuple(body), tuple(cuts)


def _ring_shape(rng: np.random.Generator) -> tuple[tuple[Solid, ...], tuple[Solid, ...]]:
    """An upright ring or disc: Ø 40–220 mm, bore 0–85 % of it, 5–40 mm thick (axis y)."""
    d = rng.uniform(0.04, 0.22)
    bore = rng.uniform(0.3, 0.85) * d if rng.random() < 0.8 else 0.0
    t = rng.uniform(0.005, 0.04)
    ring = Solid("cylinder", (d, bore, t), (0.0, 0.0, d / 2), (90.0, 0.0, 0.0))
    cuts = _y_holes(rng, int(rng.integers(0, 5)), 0.35 * d, 0.15 * d, 0.85 * d, 0.15 * d)
    return (ring,), tuple(cuts) if bore == 0.0 else ()


def _tube_shape(rng: np.random.Generator) -> tuple[tuple[Solid, ...], tuple[Solid, ...]]:
    """A straight tube or rod along x, 50–380 mm long, Ø 12–90 mm (hollow to 85 %), maybe with
    a branch below or a flange ring at one end."""
    length, d = rng.uniform(0.05, 0.38), rng.uniform(0.012, 0.09)
    bore = rng.uniform(0.4, 0.85) * d if rng.random() < 0.7 else 0.0
    solids = [Solid("cylinder", (d, bore, length), (0.0, 0.0, 0.0), (0.0, 90.0, 0.0))]
    u = rng.random()
    if u < 0.3:
        db, lb = rng.uniform(0.3, 0.9) * d, rng.uniform(0.03, 0.15)
        x = rng.uniform(-0.35, 0.35) * length
        solids.append(Solid("cylinder", (db, 0.0, lb), (x, 0.0, -lb / 2)))
    elif u < 0.5:
        df, tf = rng.uniform(1.4, 2.5) * d, rng.uniform(0.005, 0.02)
        x = (length / 2 - tf / 2) * (1.0 if rng.random() < 0.5 else -1.0)
        solids.append(Solid("cylinder", (df, bore, tf), (x, 0.0, 0.0), (0.0, 90.0, 0.0)))
    return tuple(solids), ()


def _csg_shape(rng: np.random.Generator) -> tuple[tuple[Solid, ...], tuple[Solid, ...]]:
    """A random union of 2–6 boxes and cylinders (each centred inside the previous one's
    bounds, turned by multiples of 15°) minus 0–3 cylinders."""
    solids: list[Solid] = []
    c = np.zeros(3)
    for _ in range(int(rng.integers(2, 7))):
        rot = tuple(float(15.0 * k) for k in rng.integers(0, 12, 3))
        if rng.random() < 0.6:
            size = rng.uniform(0.008, 0.15, 3)
            solids.append(Solid("box", tuple(size), tuple(c), rot))
            extent = size
        else:
            d, ln = rng.uniform(0.01, 0.1), rng.uniform(0.005, 0.2)
            bore = rng.uniform(0.3, 0.8) * d if rng.random() < 0.3 else 0.0
            solids.append(Solid("cylinder", (d, bore, ln), tuple(c), rot))
            extent = np.array([d, d, ln])
        c = c + rng.uniform(-0.45, 0.45, 3) * extent.max()
    cuts = [
        Solid(
            "cylinder",
            (rng.uniform(0.005, 0.03), 0.0, 0.4),
            tuple(rng.uniform(-0.05, 0.05, 3)),
            tuple(float(90.0 * k) for k in rng.integers(0, 2, 3)),
        )
        for _ in range(int(rng.integers(0, 4)))
    ]
    return tuple(solids), tuple(cuts)


_FAMILIES = {
    "plate": _plate_shape,
    "angle": _angle_shape,
    "block": _block_shape,
    "ring": _ring_shape,
    "tube": _tube_shape,
    "csg": _csg_shape,
}
_FAMILY_WEIGHTS = {"plate": 0.15, "angle": 0.35, "block": 0.1, "ring": 0.1, "tube": 0.1, "csg": 0.2}


def outlier_shape(code: str, rng: np.random.Generator) -> OutlierShape:
    """One procedural outlier of a family drawn by ``_FAMILY_WEIGHTS`` (seeded)."""
    names = list(_FAMILY_WEIGHTS)
    family = names[int(rng.choice(len(names), p=list(_FAMILY_WEIGHTS.values())))]
    solids, cuts = _FAMILIES[family](rng)
    return OutlierShape(f"{family} {code}", code, family, solids, cuts)


def exposure_specs(n: int, rng: np.random.Generator) -> tuple[SupportSpec | OutlierShape, ...]:
    """``n`` outlier-exposure shapes for training (seeded), codes ``x<k>``: half mutants of
    ES1/ES2 (one to three visible changes; :class:`SupportSpec`), half procedural shapes of six
    families (:func:`outlier_shape`: plates, L/T/U/Z profiles, blocks, rings, tubes, random
    CSG unions). Other code and parameter ranges than :func:`distractor_specs` (the
    benchmark's unknown brackets), which training never uses."""
    return tuple(
        _mutant_spec(f"x{k}", rng) if rng.random() < 0.5 else outlier_shape(f"x{k}", rng)
        for k in range(n)
    )


@dataclass(frozen=True)
class ViewParams:
    """One randomized view. ``shape``: the shape's name in the scene; ``T_tcp_part`` (4, 4) the
    part in the TCP frame; ``width`` (m) finger opening; ``T_world_tcp`` (4, 4); ``q_wrist``
    (2,) rad of iiwa joints 6, 7; ``T_world_cam`` (4, 4) the window camera's optical frame;
    ``T_world_box`` (4, 4) and ``box_half`` (3,) m of the background box (``box_half`` zeros:
    none)."""

    shape: str
    T_tcp_part: F64
    width: float
    T_world_tcp: F64
    q_wrist: F64
    T_world_cam: F64
    T_world_box: F64
    box_half: F64


def _support_grasp(spec: SupportSpec, rng: np.random.Generator) -> tuple[F64, float]:
    """A top grasp across the support's top section (as ``free_gripper.support_grasp``) with a
    random offset along the plate, depth, swing and side; returns ``T_tcp_part`` and width."""
    x = rng.uniform(-0.3, 0.3) * spec.plate_length
    depth = rng.uniform(0.008, min(0.02, 0.5 * spec.plate_height))
    p = np.array([x, spec.flange_length / 2, spec.plate_height - depth])
    R_part_tcp = np.diag([-1.0, 1.0, -1.0])
    T_part_tcp = T_from_Rt(R_part_tcp, p)
    swing = T_from_Rt(rot_y(rng.uniform(-SWING_MAX, SWING_MAX)) @ rot_z(rng.normal(0, 0.03)), 0 * p)
    if rng.random() < 0.5:
        swing = swing @ T_from_Rt(rot_z(np.pi), 0 * p)
    width = spec.plate_thickness + spec.flange_length + rng.uniform(-0.001, 0.001)
    return swing @ invert(T_part_tcp), float(width)


def _shape_grasp(shape: OutlierShape, rng: np.random.Generator) -> tuple[F64, float]:
    """A top grasp across the top section of a procedural outlier (fingers along y), at a
    random offset along it, 8–20 mm deep, with the supports' swing; returns ``T_tcp_part`` and
    the finger opening (≤ the gripper's stroke)."""
    x_lo, x_hi, y_lo, y_hi, z_top = _top_section(shape)
    x = (x_lo + x_hi) / 2 + rng.uniform(-0.3, 0.3) * (x_hi - x_lo)
    depth = rng.uniform(0.008, 0.02)
    p = np.array([x, (y_lo + y_hi) / 2, z_top - depth])
    T_part_tcp = T_from_Rt(np.diag([-1.0, 1.0, -1.0]), p)
    swing = T_from_Rt(rot_y(rng.uniform(-SWING_MAX, SWING_MAX)) @ rot_z(rng.normal(0, 0.03)), 0 * p)
    if rng.random() < 0.5:
        swing = swing @ T_from_Rt(rot_z(np.pi), 0 * p)
    width = min(y_hi - y_lo + rng.uniform(-0.001, 0.001), GRIPPER.stroke)
    return swing @ invert(T_part_tcp), float(width)


def _pipe_grasp(rng: np.random.Generator) -> tuple[F64, float]:
    """A top grasp across the hose (as ``free_gripper.pipe_grasp``) at a random arc length."""
    c = PIPE.centerline(201)
    k = int(rng.integers(20, 181))
    t = c[k + 1] - c[k - 1]
    t /= np.linalg.norm(t)
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, t)
    R_pipe_tcp = np.column_stack([np.cross(y, z), y, z])
    T_pipe_tcp = T_from_Rt(R_pipe_tcp, c[k] + np.array([0.0, 0.0, 0.012]))
    swing = T_from_Rt(rot_y(rng.uniform(-2 * SWING_MAX, 2 * SWING_MAX)), np.zeros(3))
    return swing @ invert(T_pipe_tcp), float(PIPE.outer_diameter + rng.uniform(-0.002, 0.0))


def _look_at(p_cam: F64, target: F64) -> F64:
    """Optical frame (z forward, x right, y down) at ``p_cam`` looking at ``target``, no roll."""
    z = target - p_cam
    z /= np.linalg.norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    return T_from_Rt(np.column_stack([x, np.cross(z, x), z]), p_cam)


def sample_view(
    shape: str,
    rng: np.random.Generator,
    specs: Mapping[str, SupportSpec | OutlierShape] | None = None,
) -> ViewParams:
    """Random view of ``shape`` ("es1", "es2", "pipe" or a distractor code in ``specs``)."""
    all_specs: dict[str, SupportSpec | OutlierShape] = {**SUPPORTS, **(specs or {})}
    spec = all_specs.get(shape)
    if shape == "pipe":
        T_tcp_part, width = _pipe_grasp(rng)
    elif isinstance(spec, SupportSpec):
        T_tcp_part, width = _support_grasp(spec, rng)
    elif isinstance(spec, OutlierShape):
        T_tcp_part, width = _shape_grasp(spec, rng)
    else:
        raise InputError(f"unknown shape {shape!r}; known: pipe, {', '.join(all_specs)}")
    tilt = rng.uniform(0.0, TILT_MAX)
    phi = rng.uniform(-np.pi, np.pi)
    R_down = rot_z(phi) @ rot_x(tilt) @ rot_z(-phi) @ rot_x(np.pi)
    R_world_tcp = R_down @ rot_z(rng.uniform(-np.pi, np.pi))
    p_tcp = np.array([0.0, 0.0, TCP_HEIGHT])
    T_world_tcp = T_from_Rt(R_world_tcp, p_tcp)
    d = rng.uniform(*DISTANCE_RANGE)
    el, az = rng.uniform(*ELEVATION_RANGE), rng.uniform(-np.pi, np.pi)
    view_dir = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
    p_cam = p_tcp - d * view_dir
    T_world_cam = _look_at(p_cam, p_tcp + rng.normal(0.0, AIM_SIGMA, 3))
    if rng.random() < 0.6:
        half = np.array([rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.6), rng.uniform(0.02, 0.4)])
        behind = p_tcp + (rng.uniform(*BOX_GAP_RANGE) + np.linalg.norm(half)) * view_dir
        T_world_box = T_from_Rt(rot_z(rng.uniform(-np.pi, np.pi)), behind)
    else:
        half = np.zeros(3)
        T_world_box = T_from_Rt(np.eye(3), PARKED)
    q = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)])
    return ViewParams(shape, T_tcp_part, width, T_world_tcp, q, T_world_cam, T_world_box, half)


@dataclass(frozen=True)
class VariantView:
    """A rendered view: ``frame`` the noisy window of the PTSS image (depth in m, NaN holes;
    ``frame.T_world_cam`` the optical frame; colour is not rendered: zeros), ``T_world_tcp``
    (4, 4) the TCP as the robot's forward kinematics reports it, ``params`` the view's truth."""

    frame: RGBDFrame
    T_world_tcp: F64
    params: ViewParams


class _DepthIdRenderer(CameraRenderer):
    """One segmentation pass that returns metric depth and per-pixel geom ids together (half
    the cost of :meth:`CameraRenderer.render` with ``segmentation``; no colour image)."""

    def depth_ids(
        self, data: mujoco.MjData, camera: str, side: int
    ) -> tuple[F32, NDArray[np.int32]]:
        """Depth (side, side) float32 in m (NaN: nothing hit) and geom ids, −1 background, of
        ``camera`` whose model resolution is ``side`` × ``side`` (≤ the renderer's size)."""
        if tuple(self._model.cam_resolution[camera_id(self._model, camera)]) != (side, side):
            raise ValueError(f"camera '{camera}' is not {side}×{side}")
        if side > min(self._w, self._h):
            raise ValueError(f"a {side}×{side} view exceeds the {self._w}×{self._h} renderer")
        self._rect = mujoco.MjrRect(0, 0, side, side)
        self._rgb = np.empty((side, side, 3), np.uint8)
        self._zbuf = np.empty((side, side), np.float32)
        self._cam.fixedcamid = camera_id(self._model, camera)
        self._make_current()
        mujoco.mjv_updateScene(
            self._model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._rgb, self._zbuf, self._rect, self._ctx)
        z = np.flipud(self._zbuf).astype(np.float64)
        with np.errstate(divide="ignore"):
            depth = self._d / (z + self._c)
        depth[(z <= 0.0) | (depth >= 0.99 * self._far)] = np.nan
        rgb = np.flipud(self._rgb).astype(np.int64)
        seg = rgb[..., 0] + (rgb[..., 1] << 8) + (rgb[..., 2] << 16)
        n = self._scene.ngeom
        lut = np.full(n + 1, -1, np.int32)
        for g in self._scene.geoms[:n]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        return depth.astype(np.float32), lut[np.clip(seg, 0, n)]


class VariantScene:
    """The render world (see module docstring) with one renderer; not thread-safe."""

    CAMERA = "variant_cam"

    def __init__(self, distractors: tuple[SupportSpec | OutlierShape, ...] = ()) -> None:
        self.distractors = {s.code: s for s in distractors}
        with warnings.catch_warnings():  # names are kept as in the robot MJCF on purpose
            warnings.filterwarnings("ignore", message="Attach")
            self.model = self._build().compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._mocap = {
            m.body(i).name: int(m.body_mocapid[i]) for i in range(m.nbody) if m.body_mocapid[i] >= 0
        }
        self._qadr = {
            j: int(m.jnt_qposadr[m.joint(j).id])
            for j in ("iiwa_joint_6", "iiwa_joint_7", *FINGER_JOINTS)
        }
        self._tcp = m.site(TCP_SITE).id
        self._shape_geom = {
            name: m.geom(f"shape_{name}_visual").id for name in (*_KNOWN_SHAPES, *self.distractors)
        }
        self._shown: str | None = None
        self._cid = camera_id(m, self.CAMERA)
        self._box_geom = m.geom("background_box").id
        self._renderer = _DepthIdRenderer(m, WINDOW_PX, WINDOW_PX)
        self._material_lut = self._materials()

    @property
    def info(self) -> CameraInfo:
        """Intrinsics of the largest window (PTSS focal lengths, principal point centred);
        each view renders a sub-window of it (:meth:`window_info`)."""
        c = (WINDOW_PX - 1) / 2.0
        i = PTSS_SPEC.info
        return CameraInfo(WINDOW_PX, WINDOW_PX, i.fx, i.fy, c, c)

    def _build(self) -> mujoco.MjSpec:
        spec = mujoco.MjSpec()
        spec.modelname = "variant_renders"
        spec.visual.map.znear = 0.01
        spec.stat.extent = 4.0
        spec.add_material(name=METAL_MATERIAL, **METAL_LOOK)
        spec.add_material(name=RUBBER_MATERIAL, **RUBBER_LOOK)
        wb = spec.worldbody
        wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
        box = wb.add_body(name="background", mocap=True, pos=PARKED)
        box.add_geom(
            name="background_box",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.3, 0.3, 0.3],
            rgba=[0.62, 0.47, 0.32, 1.0],
        )
        robot = mujoco.MjSpec.from_file(str(ROBOT_XML))
        arm = wb.add_body(name="arm", mocap=True)
        arm.add_frame().attach_body(robot.body("iiwa_link_6"))
        for name in _KNOWN_SHAPES:
            mesh = spec.add_mesh(name=f"mesh_{name}", file=str(mesh_path(name)))
            mat = RUBBER_MATERIAL if name == "pipe" else METAL_MATERIAL
            self._add_shape(spec, name, mesh.name, mat)
        for code, s in self.distractors.items():
            tm = support_mesh(s) if isinstance(s, SupportSpec) else outlier_mesh(s)
            mesh = spec.add_mesh(name=f"mesh_{code}")
            mesh.uservert = np.asarray(tm.vertices, dtype=np.float64).ravel().tolist()
            mesh.userface = np.asarray(tm.faces, dtype=np.int32).ravel().tolist()
            self._add_shape(spec, code, mesh.name, METAL_MATERIAL)
        cam_body = wb.add_body(name="camera", mocap=True)
        info = self.info
        ppx, ppy = mujoco_principal_pixel(info)
        cam_body.add_camera(
            name=self.CAMERA,
            resolution=[WINDOW_PX, WINDOW_PX],
            sensor_size=[WINDOW_PX * 1e-5, WINDOW_PX * 1e-5],
            focal_pixel=[info.fx, info.fy],
            principal_pixel=[ppx, ppy],
        )
        return spec

    @staticmethod
    def _add_shape(spec: mujoco.MjSpec, name: str, mesh: str, material: str) -> None:
        body = spec.worldbody.add_body(name=f"shape_{name}", mocap=True, pos=PARKED)
        body.add_geom(
            name=f"shape_{name}_visual",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh,
            material=material,
            contype=0,
            conaffinity=0,
            group=HIDDEN_GROUP,
        )

    def _materials(self) -> NDArray[np.uint8]:
        m = self.model
        lut = np.zeros(m.ngeom + m.nskin + 1, np.uint8)
        metal = m.material(METAL_MATERIAL).id
        rubber = m.material(RUBBER_MATERIAL).id
        lut[1 : m.ngeom + 1][m.geom_matid == metal] = depth_noise.Material.METAL
        lut[1 : m.ngeom + 1][m.geom_matid == rubber] = depth_noise.Material.RUBBER
        return lut

    def _set_mocap(self, body: str, T: F64) -> None:
        k = self._mocap[body]
        self.data.mocap_pos[k] = T[:3, 3]
        self.data.mocap_quat[k] = R_to_quat(T[:3, :3])

    def _T_world_tcp(self) -> F64:
        d = self.data
        return T_from_Rt(d.site_xmat[self._tcp].reshape(3, 3).copy(), d.site_xpos[self._tcp].copy())

    def pose(self, v: ViewParams) -> None:
        """Place gripper, wrist, part, background and camera for view ``v``."""
        if v.shape not in (*_KNOWN_SHAPES, *self.distractors):
            raise InputError(f"shape {v.shape!r} is not in this scene")
        m, d = self.model, self.data
        d.qpos[self._qadr["iiwa_joint_6"]] = v.q_wrist[0]
        d.qpos[self._qadr["iiwa_joint_7"]] = v.q_wrist[1]
        for j in FINGER_JOINTS:
            d.qpos[self._qadr[j]] = v.width / 2
        self._set_mocap("arm", np.eye(4))
        mujoco.mj_kinematics(m, d)
        T_arm_tcp = self._T_world_tcp()
        self._set_mocap("arm", v.T_world_tcp @ invert(T_arm_tcp))
        if self._shown is not None:
            self._set_mocap(f"shape_{self._shown}", T_from_Rt(np.eye(3), PARKED))
            m.geom_group[self._shape_geom[self._shown]] = HIDDEN_GROUP
        self._set_mocap(f"shape_{v.shape}", v.T_world_tcp @ v.T_tcp_part)
        m.geom_group[self._shape_geom[v.shape]] = 0
        self._shown = v.shape
        m.geom_size[self._box_geom] = np.where(v.box_half > 0, v.box_half, 0.01)
        self._set_mocap("background", v.T_world_box)
        self._set_mocap("camera", v.T_world_cam @ np.diag([1.0, -1.0, -1.0, 1.0]))
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)

    def window_info(self, T_world_cam: F64, T_world_tcp: F64) -> CameraInfo:
        """Intrinsics of the sub-window of :attr:`info` rendered for a TCP at ``T_world_tcp``
        seen from the optical frame ``T_world_cam`` (both (4, 4), world): ``FIELD_M`` at the
        TCP's depth plus ``BORDER_PX``, centred on the TCP's pixel; the whole window when the
        TCP is behind the camera or the sub-window would not be smaller."""
        full = self.info
        p_cam = (invert(T_world_cam) @ T_world_tcp[:, 3])[:3]
        half = BORDER_PX + int(np.ceil(full.fx * FIELD_M / max(p_cam[2], 1e-9) / 2))
        if p_cam[2] <= 0.0 or 2 * half + 1 >= WINDOW_PX:
            return full
        uv = full.project(p_cam[None, :])[0]
        u0, v0 = round(uv[0]) - half, round(uv[1]) - half
        side = 2 * half + 1
        return CameraInfo(side, side, full.fx, full.fy, full.cx - u0, full.cy - v0)

    def _set_window(self, info: CameraInfo) -> None:
        """Give the model's camera the intrinsics ``info`` (pixel pitch 10 µm)."""
        k = 1e-5
        ppx, ppy = mujoco_principal_pixel(info)
        m = self.model
        m.cam_resolution[self._cid] = [info.width, info.height]
        m.cam_sensorsize[self._cid] = [info.width * k, info.height * k]
        m.cam_intrinsic[self._cid] = [info.fx * k, info.fy * k, ppx * k, ppy * k]

    def render(self, v: ViewParams, rng: np.random.Generator, noisy: bool = True) -> VariantView:
        """Render view ``v`` (the sub-window of :meth:`window_info`); with ``noisy`` the depth
        goes through the PTSS noise model."""
        self.pose(v)
        T_cam = T_world_optical(self.data, self._cid)
        info = self.window_info(T_cam, self._T_world_tcp())
        self._set_window(info)
        depth, ids = self._renderer.depth_ids(self.data, self.CAMERA, info.width)
        if noisy:
            material = self._material_lut[ids + 1]
            depth = depth_noise.corrupt_depth(
                depth, info, rng, depth_noise.PTSS_CAMERA.depth, material
            )
        color = np.zeros((*depth.shape, 3), np.uint8)
        frame = RGBDFrame(color, depth, info, T_cam, 0.0, self.CAMERA)
        return VariantView(frame, self._T_world_tcp(), v)

    def close(self) -> None:
        """Free the renderer."""
        self._renderer.close()


__all__ = [
    "BORDER_PX",
    "DISTANCE_RANGE",
    "FIELD_M",
    "WINDOW_PX",
    "OutlierShape",
    "Solid",
    "VariantScene",
    "VariantView",
    "ViewParams",
    "distractor_specs",
    "exposure_specs",
    "outlier_mesh",
    "outlier_shape",
    "sample_view",
]
