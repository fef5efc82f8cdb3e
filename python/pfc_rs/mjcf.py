"""MJCF (MuJoCo) hands, as hand descriptions (:mod:`pfc_rs.hands`).

The MJCF body tree is translated into the URDF loader's model (:mod:`pfc_rs.urdf`: one
moving joint per body, fingers as serial chains from the palm, DH re-expression, prismatic
DOFs closing toward the approach axis), with every frame carried as an exact matrix, so a
URDF and an MJCF of the same hand give the same description.

Read (anything else that shapes the hand is a ValueError naming the element):

- ``<worldbody>`` with one top-level ``<body>``: the palm; bodies nest as the chains. Body
  and geom frames: ``pos`` with ``quat`` (w x y z), ``euler`` (``<compiler eulerseq>``,
  default ``xyz``), ``axisangle``, ``xyaxes`` or ``zaxis``; ``<compiler angle>`` (MuJoCo's
  default: degrees) for ``euler``, ``axisangle`` and hinge ranges.
- ``<joint>`` (``hinge``, the default, or ``slide``; at most one per body) with ``pos``,
  ``axis`` (default 0 0 1) and ``range`` (required; ``limited="false"`` only for a hinge,
  then +-pi). ``<freejoint>``, ``ball`` and ``free`` joints are refused.
- ``<geom>``: ``box`` (``size`` = half extents), ``sphere``, ``capsule`` and ``cylinder``
  (``size`` = radius, half length along z, or ``fromto``), ``mesh`` (``<asset><mesh file
  scale>``, STL/OBJ through trimesh, under ``<compiler meshdir>``; the collider is the convex
  hull). Geoms with ``contype="0" conaffinity="0"`` (visual only) are skipped when the body
  has collidable ones. ``plane``, ``ellipsoid``, ``hfield``, ``sdf`` are refused.
- ``<default>`` classes (nested, ``class`` / ``childclass``) for ``joint`` and ``geom``
  attributes.
- ``<equality><joint joint1 joint2 polycoef="c0 c1 0 0 0">``: ``joint1 = c0 + c1 * joint2``,
  as a URDF ``<mimic>`` (coupled fingers); a polynomial of higher degree is refused, as are
  ``connect``, ``weld``, ``tendon`` and ``flex`` equalities and ``<tendon>`` couplings.

Ignored (no effect on the kinematic hand): ``<option>``, ``<size>``, ``<visual>``,
``<statistic>``, ``<actuator>``, ``<sensor>``, ``<contact>``, ``<keyframe>``, ``<custom>``,
``<extension>``, materials, textures, inertials, sites, cameras and lights.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from pfc_rs import _core, urdf

_IGNORED_TOP = {
    "option",
    "size",
    "visual",
    "statistic",
    "actuator",
    "sensor",
    "contact",
    "keyframe",
    "custom",
    "extension",
    "compiler",
    "default",
    "asset",
    "worldbody",
    "equality",
    "tendon",
}
_IGNORED_IN_BODY = {"inertial", "site", "camera", "light", "composite", "plugin", "attach", "frame"}


def is_mjcf(path: str | Path) -> bool:
    """True when the file's root element is ``<mujoco>``."""
    try:
        for _, el in ET.iterparse(str(path), events=("start",)):
            return el.tag == "mujoco"
    except (ET.ParseError, OSError):
        return False
    return False


def _num(text: str | None, n: int | None, where: str) -> np.ndarray:
    try:
        v = np.asarray([float(x) for x in (text or "").split()], dtype=np.float64)
    except ValueError:
        raise ValueError(f"{where}: expected numbers, got {text!r}") from None
    if (n is not None and v.size != n) or not np.isfinite(v).all():
        raise ValueError(f"{where}: expected {n} finite numbers, got {text!r}")
    return v


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis / np.linalg.norm(axis)
    c, s, C = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def _quat(q: np.ndarray, where: str) -> np.ndarray:
    n = np.linalg.norm(q)
    if n < 1e-12:
        raise ValueError(f"{where}: zero quaternion")
    w, x, y, z = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class _Model:
    """Compiler settings, defaults and assets of one MJCF file."""

    def __init__(self, path: Path, root: ET.Element):
        self.path = path
        comp = root.find("compiler")
        comp = {} if comp is None else comp.attrib
        angle = comp.get("angle", "degree")
        if angle not in ("degree", "radian"):
            raise ValueError(f"{path}: <compiler angle={angle!r}>: expected degree or radian")
        self.deg = angle == "degree"
        self.eulerseq = comp.get("eulerseq", "xyz")
        if len(self.eulerseq) != 3 or any(c not in "xyzXYZ" for c in self.eulerseq):
            raise ValueError(f"{path}: <compiler eulerseq={self.eulerseq!r}>: expected three of x, y, z, X, Y, Z")
        base = path.parent
        self.meshdir = base / comp["meshdir"] if "meshdir" in comp else base
        if "assetdir" in comp and "meshdir" not in comp:
            self.meshdir = base / comp["assetdir"]
        # default classes: name -> {tag: attrs}, inheriting from the enclosing class
        self.defaults: dict[str, dict[str, dict[str, str]]] = {}

        def walk(el: ET.Element, parent: dict[str, dict[str, str]]):
            name = el.get("class", "main")
            mine = {t: dict(a) for t, a in parent.items()}
            for ch in el:
                if ch.tag != "default":
                    mine.setdefault(ch.tag, {}).update(ch.attrib)
            self.defaults[name] = mine
            for ch in el:
                if ch.tag == "default":
                    walk(ch, mine)

        for d in root.findall("default"):
            walk(d, {})
        self.meshes: dict[str, tuple[Path, np.ndarray]] = {}
        for asset in root.findall("asset"):
            for m in asset.findall("mesh"):
                file = m.get("file")
                name = m.get("name") or (Path(file).stem if file else None)
                if not file:
                    raise ValueError(f"{path}: <mesh name={name!r}> needs a file (inline vertices are not supported)")
                attrs = self.attrs(m, None)
                scale = _num(attrs.get("scale", "1 1 1"), 3, f"{path}: <mesh {name!r}> scale")
                self.meshes[name] = (self.meshdir / file, scale)

    def attrs(self, el: ET.Element, childclass: str | None) -> dict[str, str]:
        """The element's attributes over its default class's."""
        cls = el.get("class") or childclass or "main"
        if cls not in self.defaults and cls != "main":
            raise ValueError(f"{self.path}: <{el.tag}> class {cls!r}: no such <default> class")
        out = dict(self.defaults.get(cls, {}).get(el.tag, {}))
        out.update(el.attrib)
        return out

    def frame(self, a: dict[str, str], where: str) -> np.ndarray:
        """pos and orientation attributes -> 4x4."""
        m = np.eye(4)
        m[:3, 3] = _num(a.get("pos", "0 0 0"), 3, f"{where} pos")
        given = [k for k in ("quat", "euler", "axisangle", "xyaxes", "zaxis") if k in a]
        if len(given) > 1:
            raise ValueError(f"{where}: more than one orientation ({', '.join(given)})")
        unit = math.pi / 180 if self.deg else 1.0
        if "quat" in a:
            m[:3, :3] = _quat(_num(a["quat"], 4, f"{where} quat"), where)
        elif "euler" in a:
            e = _num(a["euler"], 3, f"{where} euler") * unit
            r = np.eye(3)
            for ax, ang in zip(self.eulerseq, e):
                R = _axis_angle(np.eye(3)["xyz".index(ax.lower())], ang)
                r = r @ R if ax.islower() else R @ r  # lower case: moving axes (intrinsic)
            m[:3, :3] = r
        elif "axisangle" in a:
            v = _num(a["axisangle"], 4, f"{where} axisangle")
            if np.linalg.norm(v[:3]) < 1e-12:
                raise ValueError(f"{where}: axisangle with a zero axis")
            m[:3, :3] = _axis_angle(v[:3], v[3] * unit)
        elif "xyaxes" in a:
            v = _num(a["xyaxes"], 6, f"{where} xyaxes")
            x = v[:3] / np.linalg.norm(v[:3])
            y = v[3:] - (v[3:] @ x) * x
            y /= np.linalg.norm(y)
            m[:3, :3] = np.c_[x, y, np.cross(x, y)]
        elif "zaxis" in a:
            z = _num(a["zaxis"], 3, f"{where} zaxis")
            z = z / np.linalg.norm(z)
            c = np.cross([0.0, 0.0, 1.0], z)
            if np.linalg.norm(c) < 1e-12:
                m[:3, :3] = np.eye(3) if z[2] > 0 else np.diag([1.0, -1.0, -1.0])
            else:
                m[:3, :3] = _axis_angle(c, math.atan2(np.linalg.norm(c), z[2]))
        return m


def _origin(parent: ET.Element, m: np.ndarray) -> None:
    """An URDF ``<origin>`` carrying the exact matrix (read by :func:`pfc_rs.urdf._origin`)."""
    ET.SubElement(parent, "origin", {urdf.MATRIX_ATTR: " ".join(repr(float(x)) for x in m.reshape(-1))})


def _geoms(model: _Model, body: ET.Element, cls: str | None, link: ET.Element, shift: np.ndarray, where: str):
    """The body's geoms as URDF collisions in the link frame (``shift``: body -> link frame)."""
    geoms = [(g, model.attrs(g, cls)) for g in body.findall("geom")]
    collidable = [(g, a) for g, a in geoms if not (a.get("contype", "1") == "0" and a.get("conaffinity", "1") == "0")]
    for k, (g, a) in enumerate(collidable or geoms):
        gw = f"{where} geom {g.get('name') or k}"
        t = a.get("type", "sphere")
        m = shift @ model.frame(a, gw)
        size = _num(a.get("size", ""), None, f"{gw} size") if a.get("size") else np.zeros(0)
        if "fromto" in a:
            if t not in ("capsule", "cylinder", "box"):
                raise ValueError(f"{gw}: fromto on a {t} geom is not supported")
            ft = _num(a["fromto"], 6, f"{gw} fromto")
            p0, p1 = ft[:3], ft[3:]
            d = p1 - p0
            if np.linalg.norm(d) < 1e-12:
                raise ValueError(f"{gw}: fromto of zero length")
            f = np.eye(4)
            z = d / np.linalg.norm(d)
            c = np.cross([0.0, 0.0, 1.0], z)
            if np.linalg.norm(c) > 1e-12:
                f[:3, :3] = _axis_angle(c, math.atan2(np.linalg.norm(c), z[2]))
            elif z[2] < 0:
                f[:3, :3] = np.diag([1.0, -1.0, -1.0])
            f[:3, 3] = (p0 + p1) / 2
            m = shift @ f
            half = np.linalg.norm(d) / 2
            size = np.r_[size[:1], half] if t != "box" else np.r_[size[:2], half]
        col = ET.SubElement(link, "collision")
        geo = ET.Element("geometry")
        if t == "box":
            if size.size != 3:
                raise ValueError(f"{gw}: a box needs size = 3 half extents")
            _origin(col, m)
            ET.SubElement(geo, "box", {"size": " ".join(repr(float(2 * s)) for s in size)})
        elif t == "sphere":
            if size.size < 1:
                raise ValueError(f"{gw}: a sphere needs size = radius")
            _origin(col, m)
            ET.SubElement(geo, "sphere", {"radius": repr(float(size[0]))})
        elif t in ("capsule", "cylinder"):
            if size.size < 2:
                raise ValueError(f"{gw}: a {t} needs size = radius and half length (or fromto)")
            r, h = float(size[0]), float(size[1])
            _origin(col, m)
            if t == "cylinder":
                ET.SubElement(geo, "cylinder", {"radius": repr(r), "length": repr(2 * h)})
            else:
                ET.SubElement(geo, urdf.CAPSULE_TAG, {"radius": repr(r), "length": repr(2 * h)})
        elif t == "mesh":
            name = a.get("mesh")
            if name not in model.meshes:
                raise ValueError(f"{gw}: mesh {name!r} is not in <asset>")
            file, scale = model.meshes[name]
            _origin(col, m)
            ET.SubElement(
                geo, "mesh", {"filename": str(file.resolve()), "scale": " ".join(repr(float(s)) for s in scale)}
            )
        else:
            raise ValueError(f"{gw}: geom type {t!r} is not supported (box, sphere, capsule, cylinder, mesh)")
        col.append(geo)


def to_urdf_tree(path: str | Path) -> ET.Element:
    """The MJCF hand as the URDF loader's element tree (exact frames); see the module doc."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise ValueError(f"{path}: not a readable MJCF ({e})") from None
    if root.tag != "mujoco":
        raise ValueError(f"{path}: the root element is <{root.tag}>, not <mujoco>")
    for el in root:
        if el.tag == "include":
            raise ValueError(f"{path}: <include> is not supported (give one self-contained file)")
        if el.tag not in _IGNORED_TOP:
            raise ValueError(f"{path}: element <{el.tag}> is not supported")
    if root.find("tendon") is not None and len(root.find("tendon")):
        raise ValueError(f"{path}: <tendon> couplings are not supported (use <equality><joint polycoef>)")
    model = _Model(path, root)
    wb = root.find("worldbody")
    if wb is None:
        raise ValueError(f"{path}: no <worldbody>")
    tops = wb.findall("body")
    if len(tops) != 1:
        raise ValueError(f"{path}: <worldbody> must hold exactly one <body> (the palm), found {len(tops)}")
    for el in wb:
        if el.tag == "geom":
            raise ValueError(f"{path}: <worldbody> geom {el.get('name')!r}: the hand's geometry belongs in its bodies")
    mimic: dict[str, tuple[str, float, float]] = {}
    for eq in root.findall("equality"):
        for e in eq:
            w = f"{path}: <equality><{e.tag} {e.get('name') or ''}>".replace(" >", ">")
            if e.tag != "joint":
                raise ValueError(f"{w}: only joint equalities (polycoef couplings) are supported")
            j1, j2 = e.get("joint1"), e.get("joint2")
            if not j1 or not j2:
                raise ValueError(f"{w}: needs joint1 and joint2 (a joint held fixed is not supported)")
            pc = _num(e.get("polycoef", "0 1 0 0 0"), None, f"{w} polycoef")
            if pc.size > 5 or np.any(pc[2:] != 0):
                raise ValueError(f"{w}: polycoef {e.get('polycoef')!r}: only linear couplings (c0 + c1 * joint2)")
            pc = np.r_[pc, np.zeros(2)][:2]
            mimic[j1] = (j2, float(pc[1]), float(pc[0]))

    robot = ET.Element("robot", {"name": root.get("model") or path.stem})

    def body(b: ET.Element, name: str, frame_in_parent: np.ndarray, cls: str | None, parent: str | None):
        where = f"{path}: body {name!r}"
        cls = b.get("childclass") or cls
        for el in b:
            if el.tag not in ("body", "geom", "joint", "freejoint") and el.tag not in _IGNORED_IN_BODY:
                raise ValueError(f"{where}: element <{el.tag}> is not supported")
        if b.find("freejoint") is not None:
            raise ValueError(f"{where}: <freejoint>: a hand is fixed to its palm (no free or ball joints)")
        joints = b.findall("joint")
        if len(joints) > 1:
            raise ValueError(f"{where}: {len(joints)} joints in one body (one moving joint per body is supported)")
        shift = np.eye(4)  # body frame -> link frame (the joint's position)
        jel = None
        if joints:
            ja = model.attrs(joints[0], cls)
            jname = joints[0].get("name")
            jw = f"{where} joint {jname!r}"
            if not jname:
                raise ValueError(f"{where}: its joint needs a name")
            t = ja.get("type", "hinge")
            if t not in ("hinge", "slide"):
                raise ValueError(f"{jw}: type {t!r} is not supported (hinge, slide)")
            if parent is None:
                raise ValueError(f"{jw}: the palm (top body) cannot move")
            p = _num(ja.get("pos", "0 0 0"), 3, f"{jw} pos")
            shift[:3, 3] = -p
            limited = ja.get("limited", "auto")
            if "range" in ja and limited != "false":
                lo, hi = _num(ja["range"], 2, f"{jw} range")
                if t == "hinge" and model.deg:
                    lo, hi = math.radians(lo), math.radians(hi)
            elif t == "hinge" and limited == "false":
                lo, hi = -math.pi, math.pi
            else:
                raise ValueError(f"{jw}: needs a range (the closing motion runs to a limit)")
            ax = _num(ja.get("axis", "0 0 1"), 3, f"{jw} axis")
            link_frame = frame_in_parent.copy()
            link_frame[:3, 3] = frame_in_parent[:3, :3] @ p + frame_in_parent[:3, 3]
            jel = ET.SubElement(robot, "joint", {"name": jname, "type": "revolute" if t == "hinge" else "prismatic"})
            ET.SubElement(jel, "parent", {"link": parent})
            ET.SubElement(jel, "child", {"link": name})
            _origin(jel, link_frame)
            ET.SubElement(jel, "axis", {"xyz": " ".join(repr(float(x)) for x in ax)})
            ET.SubElement(jel, "limit", {"lower": repr(float(lo)), "upper": repr(float(hi))})
            if jname in mimic:
                j2, mult, off = mimic.pop(jname)
                ET.SubElement(jel, "mimic", {"joint": j2, "multiplier": repr(mult), "offset": repr(off)})
        elif parent is not None:
            jel = ET.SubElement(robot, "joint", {"name": f"{name}_fixed", "type": "fixed"})
            ET.SubElement(jel, "parent", {"link": parent})
            ET.SubElement(jel, "child", {"link": name})
            _origin(jel, frame_in_parent)
        link = ET.SubElement(robot, "link", {"name": name})
        _geoms(model, b, cls, link, shift, where)
        for k, ch in enumerate(b.findall("body")):
            cname = ch.get("name") or f"{name}_body{k}"
            body(ch, cname, shift @ model.frame(ch.attrib, f"{path}: body {cname!r}"), cls, name)

    top = tops[0]
    body(top, top.get("name") or "palm", np.eye(4), None, None)
    if mimic:
        raise ValueError(f"{path}: <equality><joint joint1={next(iter(mimic))!r}>: no such joint in the hand")
    return robot


def load_mjcf(path: str | Path, **kwargs) -> dict:
    """An MJCF hand (see the module doc) as a hand description; keyword arguments as
    :func:`pfc_rs.urdf.load_urdf` (``held``, ``approach`` in the palm body's frame, ``mu``,
    ``material``, ``close_toward``). The top body's own ``pos``/orientation (its place in
    the world) is not part of the hand."""
    path = Path(path)
    tree = to_urdf_tree(path)
    kwargs.setdefault("mu", _core.MU)
    d = urdf.load_urdf_tree(tree, path, **kwargs)
    d["source"] = f"MJCF {path}"
    return d
