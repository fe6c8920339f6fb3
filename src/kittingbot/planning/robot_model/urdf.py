"""A serial-arm model for planning read from URDF (converted to the MJCF subset of ``mjcf``).

Collision geometry: box, cylinder, sphere and mesh (fitted with covering spheres); mesh files
are found by path relative to the URDF, ``file://`` or ``package://PKG/rest`` (looked up in
``package_dirs`` and beside the URDF). Mimic joints follow their leader.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from kittingbot.core.errors import InputError
from kittingbot.core.transforms import R_to_quat
from kittingbot.planning.robot_model.mesh_spheres import MeshSphereParams
from kittingbot.planning.robot_model.mjcf import load_mjcf
from kittingbot.planning.robot_model.mjcf_parse import floats
from kittingbot.planning.robot_model.model import F64, JointLimits, RobotModel


def _rpy_quat(rpy: F64) -> str:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r / 2),
        math.sin(r / 2),
        math.cos(p / 2),
        math.sin(p / 2),
        math.cos(y / 2),
        math.sin(y / 2),
    )
    q = (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )  # URDF rpy = fixed-axis x, then y, then z
    return " ".join(f"{v:.17g}" for v in q)


def _origin(el: ET.Element | None) -> dict[str, str]:
    o = el.find("origin") if el is not None else None
    xyz = o.get("xyz", "0 0 0") if o is not None else "0 0 0"
    rpy = floats(o.get("rpy", "0 0 0") if o is not None else "0 0 0", 3)
    assert rpy is not None
    return {"pos": xyz, "quat": _rpy_quat(rpy)}


def resolve_mesh(
    filename: str, urdf: Path, package_dirs: Mapping[str, Path] | None, where: str
) -> Path:
    """The file a URDF mesh ``filename`` names (see the module doc); InputError naming the
    link and every place looked at when there is none."""
    tried: list[Path] = []
    base = urdf.parent
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://") :].partition("/")
        if package_dirs and pkg in package_dirs:
            tried.append(Path(package_dirs[pkg]) / rest)
        tried += [base / pkg / rest, base.parent / pkg / rest, base / rest, base.parent / rest]
    elif filename.startswith("file://"):
        tried.append(Path(filename[len("file://") :]))
    else:
        p = Path(filename)
        tried.append(p if p.is_absolute() else base / p)
    for p in tried:
        if p.is_file():
            return p
    raise InputError(
        f"{urdf}: mesh {filename!r} of link {where} not found (looked at "
        + ", ".join(str(p) for p in tried)
        + ")"
    )


def load_urdf(
    path: str | Path,
    root: str,
    tip: str,
    *,
    T_tip_link_tool: F64 | None = None,
    limits: Mapping[str, JointLimits] | None = None,
    default_acceleration: float = 2.0,
    margin: float = 0.01,
    joint_values: Mapping[str, float] | None = None,
    srdf: str | Path | None = None,
    excluded_pairs: Iterable[tuple[str, str]] = (),
    never_samples: int | None = None,
    package_dirs: Mapping[str, Path] | None = None,
    mesh_params: MeshSphereParams | None = None,
    cache_dir: Path | None = None,
) -> RobotModel:
    """Read a serial arm from a URDF (``root`` link → ``tip`` link, the tool frame optionally
    offset by ``T_tip_link_tool`` (4, 4)).

    Velocity and effort limits come from the file's ``<limit>`` unless ``limits`` names the
    joint; accelerations default to ``default_acceleration``. Every ``<collision>`` (box,
    cylinder, sphere, mesh) is collision geometry, inflated by ``margin`` m. ``joint_values``
    hold joints off the chain (fingers; fixed joints are ignored, unknown names are an error).
    Self-collision: the ``srdf``'s ``disable_collisions`` and ``excluded_pairs`` (link names)
    are never checked; without an SRDF, pairs never in contact in ``never_samples`` (default
    10,000, as MoveIt Setup Assistant) sampled configurations are not checked either.
    """
    p = Path(path)
    try:
        u = ET.parse(p).getroot()
    except (ET.ParseError, OSError) as e:
        raise InputError(f"{p}: cannot read URDF ({e})") from e
    links = {lk.get("name", ""): lk for lk in u.findall("link")}
    children: dict[str, list[ET.Element]] = {}
    joints = {j.get("name", ""): j for j in u.findall("joint")}
    for j in joints.values():
        parent = j.find("parent")
        if parent is None or j.find("child") is None:
            raise InputError(f"{p}: joint {j.get('name')} lacks <parent> or <child>")
        children.setdefault(parent.get("link", ""), []).append(j)
    if root not in links or tip not in links:
        raise InputError(f"{p}: no link named {root if root not in links else tip!r}")
    values = dict(joint_values or {})
    unknown = sorted(set(values) - set(joints))
    if unknown:
        raise InputError(f"{p}: no joint named {', '.join(map(repr, unknown))}")
    values = {k: v for k, v in values.items() if joints[k].get("type", "fixed") != "fixed"}
    mj = ET.Element("mujoco", model=u.get("name", p.stem))
    ET.SubElement(mj, "compiler", angle="radian")
    asset = ET.SubElement(mj, "asset")
    wb = ET.SubElement(mj, "worldbody")
    equality = ET.SubElement(mj, "equality")
    table: dict[str, JointLimits] = dict(limits or {})
    meshes: dict[tuple[str, str], str] = {}

    def mesh_geom(b: ET.Element, shape: ET.Element, o: dict[str, str], name: str) -> None:
        f = resolve_mesh(shape.get("filename", ""), p, package_dirs, name)
        scale = shape.get("scale", "1 1 1")
        key = (str(f), scale)
        if key not in meshes:
            meshes[key] = f"mesh{len(meshes)}"
            ET.SubElement(asset, "mesh", name=meshes[key], file=str(f.resolve()), scale=scale)
        ET.SubElement(b, "geom", attrib={"type": "mesh", "mesh": meshes[key], **o})

    def body(name: str, parent_el: ET.Element, attrs: dict[str, str]) -> ET.Element:
        lk = links[name]
        b = ET.SubElement(parent_el, "body", attrib={"name": name, **attrs})
        inertial = lk.find("inertial")
        if inertial is not None:
            mass = inertial.find("mass")
            I_el = inertial.find("inertia")
            if mass is not None and I_el is not None and float(mass.get("value", "0")) > 0:
                o = _origin(inertial)
                keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
                full = " ".join(I_el.get(k, "0") for k in keys)
                ET.SubElement(
                    b,
                    "inertial",
                    pos=o["pos"],
                    quat=o["quat"],
                    mass=mass.get("value", "0"),
                    fullinertia=full,
                )
        for col in lk.findall("collision"):
            g = col.find("geometry")
            if g is None or not len(g):
                raise InputError(f"{p}: a <collision> of link {name} has no geometry")
            shape, o = g[0], _origin(col)
            if shape.tag == "box":
                sz = floats(shape.get("size"), 3)
                assert sz is not None
                ET.SubElement(
                    b, "geom", attrib={"type": "box", "size": " ".join(map(str, sz / 2)), **o}
                )
            elif shape.tag == "cylinder":
                half = float(shape.get("length", "0")) / 2
                size = f"{shape.get('radius')} {half}"
                ET.SubElement(b, "geom", attrib={"type": "cylinder", "size": size, **o})
            elif shape.tag == "sphere":
                size = shape.get("radius", "0")
                ET.SubElement(b, "geom", attrib={"type": "sphere", "size": size, **o})
            elif shape.tag == "mesh":
                mesh_geom(b, shape, o, name)
            else:
                raise InputError(
                    f"{p}: collision geometry <{shape.tag}> of link {name} is not "
                    "supported by planning (use box, cylinder, sphere or mesh)"
                )
        if name == tip:
            T = np.eye(4) if T_tip_link_tool is None else np.asarray(T_tip_link_tool, float)
            ET.SubElement(
                b,
                "site",
                name=f"{tip}__tool",
                pos=" ".join(f"{v:.17g}" for v in T[:3, 3]),
                quat=" ".join(f"{v:.17g}" for v in R_to_quat(T[:3, :3])),
            )
        for j in children.get(name, []):
            child = j.find("child")
            assert child is not None
            cb = body(child.get("link", ""), b, _origin(j))
            jt = j.get("type", "fixed")
            if jt in ("revolute", "continuous", "prismatic"):
                ax, lim = j.find("axis"), j.find("limit")
                ja = {
                    "name": j.get("name", ""),
                    "type": "slide" if jt == "prismatic" else "hinge",
                    "axis": ax.get("xyz", "1 0 0") if ax is not None else "1 0 0",
                }
                if jt != "continuous" and lim is not None:
                    ja["range"] = f"{lim.get('lower', '0')} {lim.get('upper', '0')}"
                if lim is not None and lim.get("effort"):
                    e = float(lim.get("effort", "0"))
                    ja["actuatorfrcrange"] = f"{-e} {e}"
                if lim is not None and lim.get("velocity") and ja["name"] not in table:
                    table[ja["name"]] = JointLimits(
                        float(lim.get("velocity", "1")), default_acceleration
                    )
                cb.insert(0, ET.Element("joint", attrib=ja))
                mimic = j.find("mimic")
                if mimic is not None:
                    k, off = mimic.get("multiplier", "1"), mimic.get("offset", "0")
                    ET.SubElement(
                        equality, "joint", joint1=ja["name"], joint2=mimic.get("joint", ""),
                        polycoef=f"{off} {k} 0 0 0",
                    )  # fmt: skip
            elif jt != "fixed":
                raise InputError(f"{p}: joint {j.get('name')} of type {jt!r} is not supported")
        return b

    body(root, wb, {})
    return load_mjcf(
        p,
        root,
        f"{tip}__tool",
        limits=table,
        margin=margin,
        joint_values=values,
        srdf=srdf,
        excluded_pairs=excluded_pairs,
        never_samples=(10_000 if never_samples is None else never_samples) if srdf is None else 0,
        mesh_params=mesh_params,
        cache_dir=cache_dir,
        _xml=mj,
    )
