"""MJCF attribute resolution (defaults, classes, angle units, frames) and the body tree."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kittingbot.core.errors import InputError
from kittingbot.core.transforms import T_from_Rt, quat_to_R
from kittingbot.planning.robot_model.model import F64

UNSUPPORTED_IN_BODY = ("replicate", "composite", "flexcomp", "attach", "include", "flex")
"""MJCF elements that can add geometry to a body but are not read: an error, never skipped."""


def floats(s: str | None, n: int | None = None) -> F64 | None:
    """The numbers of an attribute (None if absent); InputError if there are not ``n``."""
    if s is None:
        return None
    v = np.array([float(x) for x in s.split()], dtype=np.float64)
    if n is not None and v.shape[0] != n:
        raise InputError(f"expected {n} numbers, got {s!r}")
    return v


def axis_angle_R(axis: F64, angle: float) -> F64:
    """Rotation matrix (3, 3) of ``angle`` rad about ``axis`` (3,)."""
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


class Mjcf:
    """Attribute resolution (defaults, classes, angle units) of one MJCF file."""

    def __init__(self, path: Path, root: ET.Element | None = None) -> None:
        self.path = path
        if root is not None:
            self.root = root
        else:
            try:
                self.root = ET.parse(path).getroot()
            except (ET.ParseError, OSError) as e:
                raise InputError(f"{path}: cannot read MJCF ({e})") from e
        for tag in ("include",):
            if self.root.find(f".//{tag}") is not None:
                raise InputError(f"{path}: <{tag}> is not supported by the planning loader")
        comp = self.root.find("compiler")
        self.degree = comp is None or comp.get("angle", "degree") == "degree"
        self.eulerseq = "xyz" if comp is None else comp.get("eulerseq", "xyz")
        base = path.parent
        asset_dir = comp.get("assetdir") if comp is not None else None
        mesh_dir = comp.get("meshdir", asset_dir) if comp is not None else None
        self.mesh_dir = base / mesh_dir if mesh_dir else base
        self.classes: dict[str, dict[str, dict[str, str]]] = {}
        for d in self.root.findall("default"):
            self._read_default(d, {})
        opt = self.root.find("option")
        g = floats(opt.get("gravity")) if opt is not None else None
        self.gravity = g if g is not None else np.array([0.0, 0.0, -9.81])
        self.meshes: dict[str, dict[str, str]] = {}
        for asset in self.root.findall("asset"):
            for me in asset.findall("mesh"):
                a = self.attrs(me, "main")
                name = a.get("name") or Path(a.get("file", "")).stem
                self.meshes[name] = a

    def _read_default(self, d: ET.Element, parent: dict[str, dict[str, str]]) -> None:
        name = d.get("class", "main")
        own = {k: dict(v) for k, v in parent.items()}
        for child in d:
            if child.tag != "default":
                own.setdefault(child.tag, {}).update(child.attrib)
        self.classes[name] = own
        for child in d.findall("default"):
            self._read_default(child, own)

    def attrs(self, el: ET.Element, childclass: str) -> dict[str, str]:
        """The element's attributes over those of its default class."""
        cls = el.get("class", childclass)
        if cls not in self.classes and cls != "main":
            raise InputError(f"{self.path}: unknown default class {cls!r} on <{el.tag}>")
        out = dict(self.classes.get(cls, {}).get(el.tag, {}))
        out.update(el.attrib)
        return out

    def angle(self, x: float) -> float:
        """An angle of the file in rad."""
        return math.radians(x) if self.degree else x

    def rotation(self, a: Mapping[str, str]) -> F64:
        """Rotation (3, 3) of an element's orientation attributes."""
        if "quat" in a:
            return quat_to_R(floats(a["quat"], 4))  # type: ignore[arg-type]
        if "axisangle" in a:
            v = floats(a["axisangle"], 4)
            assert v is not None
            return axis_angle_R(v[:3], self.angle(v[3]))
        if "euler" in a:
            v = floats(a["euler"], 3)
            assert v is not None
            R = np.eye(3)
            for ax, ang in zip(self.eulerseq, v, strict=True):
                unit = np.eye(3)["xyz".index(ax.lower())]
                Ri = axis_angle_R(unit, self.angle(ang))
                # lower case: rotations about the moving (intrinsic) axes, upper case: fixed axes
                R = R @ Ri if ax.islower() else Ri @ R
            return R
        if "xyaxes" in a:
            v = floats(a["xyaxes"], 6)
            assert v is not None
            x = v[:3] / np.linalg.norm(v[:3])
            y = v[3:] - x * (x @ v[3:])
            y /= np.linalg.norm(y)
            return np.stack([x, y, np.cross(x, y)], axis=1)
        if "zaxis" in a:
            z = floats(a["zaxis"], 3)
            assert z is not None
            return zaxis_R(z)
        return np.eye(3)

    def frame(self, a: Mapping[str, str]) -> F64:
        """Pose (4, 4) of an element in its parent from pos and orientation attributes."""
        p = floats(a.get("pos"), 3)
        return T_from_Rt(self.rotation(a), p if p is not None else np.zeros(3))


def zaxis_R(z: F64) -> F64:
    """The smallest rotation (3, 3) taking the z axis to ``z`` (3,)."""
    z = z / np.linalg.norm(z)
    ez = np.array([0.0, 0.0, 1.0])
    c = float(ez @ z)
    axis = np.cross(ez, z)
    if np.linalg.norm(axis) < 1e-12:
        return np.eye(3) if c > 0 else axis_angle_R(np.array([1.0, 0, 0]), math.pi)
    return axis_angle_R(axis, math.atan2(float(np.linalg.norm(axis)), c))


@dataclass
class Body:
    """One MJCF body: its geoms and sites (attributes and pose in the body, ``<frame>``
    elements resolved), its joints' attributes, its parent and children."""

    name: str
    el: ET.Element
    childclass: str
    parent: Body | None
    T_parent_body: F64
    joints: list[dict[str, str]] = field(default_factory=list)
    geoms: list[tuple[dict[str, str], F64]] = field(default_factory=list)
    sites: list[tuple[dict[str, str], F64]] = field(default_factory=list)
    children: list[Body] = field(default_factory=list)


def parse_bodies(m: Mjcf) -> Body:
    """The body tree under ``<worldbody>`` (the world is the root body, named ``world``)."""
    wb = m.root.find("worldbody")
    if wb is None:
        raise InputError(f"{m.path}: no <worldbody>")

    def fill(b: Body, el: ET.Element, cc: str, T_body_el: F64) -> None:
        """Read the children of ``el`` (the body itself or a frame in it at ``T_body_el``)."""
        for c in el:
            if c.tag == "joint":
                b.joints.append(m.attrs(c, cc))
            elif c.tag == "freejoint":
                b.joints.append({"type": "free", "name": c.get("name", "")})
            elif c.tag == "geom":
                a = m.attrs(c, cc)
                b.geoms.append((a, T_body_el @ m.frame(a)))
            elif c.tag == "site":
                a = m.attrs(c, cc)
                b.sites.append((a, T_body_el @ m.frame(a)))
            elif c.tag == "frame":
                fc = c.get("childclass", cc)
                fill(b, c, fc, T_body_el @ m.frame(m.attrs(c, cc)))
            elif c.tag == "body":
                b.children.append(body(c, b, cc, T_body_el))
            elif c.tag in UNSUPPORTED_IN_BODY:
                raise InputError(
                    f"{m.path}: <{c.tag}> in body {b.name!r} is not supported by the planning "
                    "loader (expand it into bodies and geoms)"
                )

    def body(el: ET.Element, parent: Body | None, childclass: str, T_parent_el: F64) -> Body:
        a = m.attrs(el, childclass) if el.tag == "body" else {}
        cc = el.get("childclass", childclass)
        T = T_parent_el @ m.frame(a) if el.tag == "body" else np.eye(4)
        b = Body(el.get("name", "world"), el, cc, parent, T)
        fill(b, el, cc, np.eye(4))
        return b

    return body(wb, None, "main", np.eye(4))


def find_body(b: Body, name: str) -> Body | None:
    """The body named ``name`` in the tree below ``b`` (itself included), or None."""
    if b.name == name:
        return b
    for c in b.children:
        r = find_body(c, name)
        if r is not None:
            return r
    return None


def find_site(b: Body, name: str) -> tuple[Body, F64] | None:
    """The body carrying site ``name`` below ``b`` and the site's pose in it, or None."""
    for a, T in b.sites:
        if a.get("name") == name:
            return b, T
    for c in b.children:
        r = find_site(c, name)
        if r is not None:
            return r
    return None


def body_and_tip(m: Mjcf, body: str, tip: str) -> tuple[Body, Body, F64]:
    """Body ``body``, the body carrying the tip below it and the tip's pose in that body; the
    tip is a site of that name or else a body (its own frame). InputError if either is missing."""
    root_b = find_body(parse_bodies(m), body)
    if root_b is None:
        raise InputError(f"{m.path}: no body named {body!r}")
    found = find_site(root_b, tip)
    if found is not None:
        return root_b, found[0], found[1]
    tb = find_body(root_b, tip)
    if tb is None or tb is root_b:
        raise InputError(f"{m.path}: no site or body named {tip!r} below body {body!r}")
    return root_b, tb, np.eye(4)


def root_pose(b: Body) -> F64:
    """Pose of body b in the world at the reference configuration (all joints at zero)."""
    T = np.eye(4)
    x: Body | None = b
    while x is not None:
        T = x.T_parent_body @ T
        x = x.parent
    return T
