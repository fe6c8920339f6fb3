"""Procedural outlier shapes for the variant recognizer's training ("outlier exposure").

Parts a supermarket holds that are neither ES1 nor ES2, drawn seeded by :func:`exposure_specs`:

- ``mutant``: ES1 or ES2 with one to three visible changes (:class:`SupportSpec`);
- ``kin``: brackets of the supports' build (upright plate, top flange, gussets, holes, boss)
  around their envelope — scaled supports (0.8–1.25 per axis, features scaled along) and
  re-drawn ones (plates ± 75 × 50 mm, mostly with a flange in the supports' own 30–68 mm,
  also between ES1's 40 and ES2's 55 mm; no holes, the base's or new ones) — never within
  :data:`KIN_MARGINS` of either support (:class:`SupportSpec`);
- ``cut``: a support or a kin bracket with a piece missing — a corner notch or chamfer, a
  window or slot in the plate, a flange over part of the length (:class:`OutlierShape`);
- procedural shapes (:func:`outlier_shape`): plates, L/T/U/Z profiles, blocks, rings, tubes,
  random CSG unions (:class:`OutlierShape`).

numpy, trimesh and manifold3d only; ``sim/variant_renders.py`` grasps and renders them. The
recognition benchmark's unknown brackets come from another generator, in
``bench/recognition_suite.py``, that no training or validation pool uses.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import manifold3d
import numpy as np
import trimesh
from numpy.typing import NDArray

from kittingbot.assets.parts.cad import SUPPORTS, Boss, Hole, Rib, SupportSpec

F64 = NDArray[np.float64]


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


def like_a_support(s: SupportSpec) -> bool:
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
    redrawn while :func:`like_a_support` (so a hole change always comes with another)."""
    while True:
        spec = _mutate(code, rng)
        if not like_a_support(spec):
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
    return _assemble(f"mutant {code}", code, (L, H, t, fl, tf), ribs, holes, bosses)


def _assemble(
    name: str,
    code: str,
    envelope: tuple[float, float, float, float, float],
    ribs: tuple[Rib, ...],
    holes: tuple[Hole, ...],
    bosses: tuple[Boss, ...],
) -> SupportSpec:
    """A :class:`SupportSpec` of ``envelope`` (plate length, height, thickness, flange length,
    flange thickness; m) with the features that still fit it: ribs inside the plate and under a
    flange of ≥ 15 mm (legs shortened to 0.9 of the flange and 0.6 of the plate below it),
    holes inside the plate, bosses on a remaining hole."""
    L, H, t, fl, tf = envelope
    ribs = tuple(r for r in ribs if abs(r.x) < L / 2 - r.thickness) if fl >= 0.015 else ()
    ribs = tuple(
        Rib(r.x, r.thickness, min(r.leg_y, 0.9 * fl), min(r.leg_z, 0.6 * (H - tf))) for r in ribs
    )
    holes = _fit_holes(holes, L, H, tf)
    bores = {(h.x, h.z) for h in holes}
    bosses = tuple(b for b in bosses if (b.x, b.z) in bores)
    return SupportSpec(name, code, L, H, t, fl, tf, ribs, holes, bosses)


KIN_MARGINS = (0.015, 0.012, 0.01, 0.006)
"""m, (plate length, plate height, flange length, plate thickness): a kin bracket within all
four of ES1's or ES2's is too close to call an outlier (it is redrawn)."""


def near_envelope(s: SupportSpec) -> bool:
    """Whether ``s``'s envelope is within :data:`KIN_MARGINS` of ES1's or ES2's."""
    mL, mH, mf, mt = KIN_MARGINS
    return any(
        abs(s.plate_length - k.plate_length) < mL
        and abs(s.plate_height - k.plate_height) < mH
        and abs(s.flange_length - k.flange_length) < mf
        and abs(s.plate_thickness - k.plate_thickness) < mt
        for k in SUPPORTS.values()
    )


def _kin_spec(code: str, rng: np.random.Generator) -> SupportSpec:
    """A bracket of the supports' build around their envelope (module docstring), redrawn
    while :func:`near_envelope`: half scaled supports (plate length and height × 0.8–1.25
    each, the flange × 0.5–1.7, thicknesses × 0.6–1.6, holes, ribs and boss moved and sized
    along; a quarter lose all holes), half re-drawn (plate ± 75 × 50 mm, flange 30–68 mm —
    the supports' own range — or, 30 %, 0–90 mm, 4–13 mm thick, 0–3 gussets; no holes 40 %,
    the base's moved 30 %, 1–6 new 30 %)."""
    while True:
        spec = _kin_draw(code, rng)
        if not near_envelope(spec):
            return spec


def _kin_draw(code: str, rng: np.random.Generator) -> SupportSpec:
    base = SUPPORTS["es1" if rng.random() < 0.5 else "es2"]
    if rng.random() < 0.5:
        sx, sz = rng.uniform(0.8, 1.25, 2)
        sy = rng.uniform(0.5, 1.7)
        t, tf = base.plate_thickness * rng.uniform(0.6, 1.6, 2)
        L, H, fl = base.plate_length * sx, base.plate_height * sz, base.flange_length * sy
        s_d = float(min(sx, sz))
        ribs = tuple(Rib(r.x * sx, r.thickness, r.leg_y * sy, r.leg_z * sz) for r in base.ribs)
        holes: tuple[Hole, ...] = ()
        bosses: tuple[Boss, ...] = ()
        if rng.random() >= 0.25:
            holes = tuple(Hole(h.x * sx, h.z * sz, h.diameter * s_d) for h in base.holes)
            bosses = tuple(
                Boss(b.x * sx, b.z * sz, b.diameter * s_d, b.height) for b in base.bosses
            )
    else:
        L = base.plate_length + rng.uniform(-0.075, 0.075)
        H = base.plate_height + rng.uniform(-0.05, 0.05)
        fl = rng.uniform(0.03, 0.068) if rng.random() < 0.7 else rng.uniform(0.0, 0.09)
        fl = fl if fl >= 0.008 else 0.0
        t, tf = rng.uniform(0.004, 0.013, 2)
        n_ribs = int(rng.integers(0, 4))
        spread = rng.uniform(0.15, 0.4) * L
        xs = np.linspace(-spread, spread, n_ribs) if n_ribs > 1 else rng.uniform(-0.1, 0.1, n_ribs)
        ribs = _ribs_under(xs, fl, H, tf, rng)
        u = rng.random()
        holes, bosses = (), ()
        if 0.4 <= u < 0.7:
            kx, kz = L / base.plate_length, H / base.plate_height
            holes = tuple(Hole(h.x * kx, h.z * kz, h.diameter) for h in base.holes)
            if rng.random() < 0.5:
                bosses = tuple(Boss(b.x * kx, b.z * kz, b.diameter, b.height) for b in base.bosses)
        elif u >= 0.7:
            holes = tuple(
                Hole(float(x), float(z), float(d))
                for x, z, d in zip(
                    rng.uniform(-0.42, 0.42, 6) * L,
                    rng.uniform(0.12, 0.7, 6) * H,
                    rng.uniform(0.006, 0.028, 6),
                    strict=True,
                )
            )[: int(rng.integers(1, 7))]
    return _assemble(
        f"kin {code}",
        code,
        (float(L), float(H), float(t), float(fl), float(tf)),
        ribs,
        holes,
        bosses,
    )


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
        along y). ``family``: plate, angle (L/T/U/Z profiles), block, ring, tube, csg or cut (a
    support with a piece missing)."""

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


@functools.lru_cache(maxsize=4096)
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


_Y_AXIS = (90.0, 0.0, 0.0)
"""Rotation (deg) that turns a cylinder's axis to y (the plate normal)."""


def _support_solids(
    s: SupportSpec, flange_span: tuple[float, float] | None = None
) -> tuple[list[Solid], list[Solid]]:
    """CSG of a support spec in its own frame (as ``cad.support_mesh``): plate, flange (over
    x ∈ ``flange_span``, default the whole plate), the ribs under it and the bosses; its holes
    as cuts."""
    L, H, t = s.plate_length, s.plate_height, s.plate_thickness
    fl, tf = s.flange_length, s.flange_thickness
    x0, x1 = flange_span or (-L / 2, L / 2)
    solids = [Solid("box", (L, t, H), (0.0, 0.0, H / 2))]
    if fl > 0.0:
        flange = Solid("box", (x1 - x0, fl + 0.001, tf), ((x0 + x1) / 2, (t + fl) / 2, H - tf / 2))
        solids.append(flange)
        solids += [
            Solid("wedge", (r.thickness, r.leg_y, r.leg_z), (r.x, t / 2 - 0.001, H - tf + 0.001))
            for r in s.ribs
            if x0 + r.thickness / 2 < r.x < x1 - r.thickness / 2
        ]
    solids += [
        Solid(
            "cylinder",
            (b.diameter, 0.0, b.height + 0.001),
            (b.x, -(t + b.height) / 2, b.z),
            _Y_AXIS,
        )
        for b in s.bosses
    ]
    back = max((b.height for b in s.bosses), default=0.0)
    cuts = [
        Solid("cylinder", (h.diameter, 0.0, t + back + 0.004), (h.x, -back / 2, h.z), _Y_AXIS)
        for h in s.holes
    ]
    return solids, cuts


def _cut_shape(code: str, rng: np.random.Generator) -> OutlierShape:
    """ES1, ES2 (half) or a kin bracket with one or two pieces missing: a bottom corner
    notched (30 mm … 40 % of the length × 25 mm … half the height) or chamfered (legs
    35–70 mm), a window (30 mm … 45 % of the length × 20 mm … 40 % of the height) or a slot
    (40–80 % of the length × 10–18 mm) in the plate below the flange, or the flange (and its
    ribs) over only 45–75 % of the length, at one end or anywhere."""
    base = SUPPORTS[str(rng.choice(["es1", "es2"]))] if rng.random() < 0.5 else _kin_draw(code, rng)
    L, H, tf = base.plate_length, base.plate_height, base.flange_thickness
    span = None
    cuts: list[Solid] = []
    for c in rng.choice(5, size=int(rng.integers(1, 3)), replace=False):
        side = 1.0 if rng.random() < 0.5 else -1.0
        if c == 0:
            a, b = rng.uniform(0.03, max(0.4 * L, 0.031)), rng.uniform(0.025, 0.5 * H)
            cuts.append(Solid("box", (2 * a, 0.3, 2 * b), (side * L / 2, 0.0, 0.0)))
        elif c == 1:
            e = rng.uniform(0.035, 0.07) / np.sqrt(2.0)
            cuts.append(Solid("box", (2 * e, 0.3, 2 * e), (side * L / 2, 0.0, 0.0), (0, 45, 0)))
        elif c == 2:
            w, h = rng.uniform(0.03, 0.45 * L), rng.uniform(0.02, max(0.4 * H, 0.021))
            x = rng.uniform(-1.0, 1.0) * (L / 2 - w / 2 - 0.008)
            z = rng.uniform(0.006 + h / 2, max(H - tf - 0.006 - h / 2, 0.006 + h / 2))
            cuts.append(Solid("box", (w, 0.3, h), (x, 0.0, z)))
        elif c == 3:
            w, h = rng.uniform(0.4, 0.8) * L, rng.uniform(0.01, 0.018)
            z = rng.uniform(0.01 + h / 2, max(H - tf - 0.01 - h / 2, 0.01 + h / 2))
            cuts.append(Solid("box", (w, 0.3, h), (rng.uniform(-0.1, 0.1) * L, 0.0, z)))
        elif base.flange_length > 0.0:
            length = rng.uniform(0.45, 0.75) * L
            end = 1.0 if rng.random() < 0.5 else rng.uniform(0.0, 1.0)
            x_c = side * end * (L - length) / 2
            span = (x_c - length / 2, x_c + length / 2)
    solids, holes = _support_solids(base, span)
    return OutlierShape(f"cut {code}", code, "cut", tuple(solids), tuple(holes + cuts))


EXPOSURE_WEIGHTS = {"mutant": 0.2, "kin": 0.4, "cut": 0.15, "procedural": 0.25}
"""Share of each family group in :func:`exposure_specs` ("procedural": :func:`outlier_shape`)."""


def exposure_specs(n: int, rng: np.random.Generator) -> tuple[SupportSpec | OutlierShape, ...]:
    """``n`` outlier-exposure shapes for training (seeded), codes ``x<k>``, of the families in
    the module docstring drawn by :data:`EXPOSURE_WEIGHTS`."""
    groups = list(EXPOSURE_WEIGHTS)
    make: dict[str, Callable[[str, np.random.Generator], SupportSpec | OutlierShape]] = {
        "mutant": _mutant_spec,
        "kin": _kin_spec,
        "cut": _cut_shape,
        "procedural": outlier_shape,
    }
    p = list(EXPOSURE_WEIGHTS.values())
    return tuple(make[groups[int(rng.choice(len(groups), p=p))]](f"x{k}", rng) for k in range(n))


def family(s: SupportSpec | OutlierShape) -> str:
    """The family of an exposure shape: "mutant", "kin", or an :class:`OutlierShape`'s."""
    return s.family if isinstance(s, OutlierShape) else s.name.split()[0]


__all__ = [
    "EXPOSURE_WEIGHTS",
    "KIN_MARGINS",
    "OutlierShape",
    "Solid",
    "exposure_specs",
    "family",
    "like_a_support",
    "near_envelope",
    "outlier_mesh",
    "outlier_shape",
]
