"""GraspIt!'s own model files: robots (hands), objects and their geometry.

Read from GraspIt!'s documented formats (its public source, graspit-simulator/graspit, qt5
branch, was read to learn them; nothing is copied). Units: GraspIt! files are in
millimetres and degrees; everything returned here is in metres and radians.

- :func:`load_robot`: a robot XML (``Barrett.xml`` and its kind) as a hand description
  (:mod:`pfc_rs.hands`): ``<palm>`` and ``<chain>`` link files (in the robot's ``iv/``
  folder, as GraspIt! looks for them), chain ``<transform>`` (``translation``, ``rotation``
  "angle axis", ``rotationMatrix``, ``fullTransform``, composed in file order), revolute
  DH joints (``theta`` as ``dN[*ratio][+offset]``, e.g. ``d0+90`` or ``d1*0.333333333+40``,
  ``d``/``a`` in mm, ``alpha`` and ``minValue``/``maxValue`` in degrees), prismatic DH joints
  (``type="Prismatic"``: ``d`` as ``dN[*ratio][+offset_mm]``, ``theta`` and ``alpha`` in
  degrees, ``minValue``/``maxValue`` in mm), ``<dof type="b">``
  (breakaway: in each chain every joint of the DOF after its first may keep closing alone),
  ``<dof>`` ``defaultVelocity`` (0 = held while closing, as GraspIt!'s autoGrasp holds the
  Barrett spread; > 0 closes toward the DOF maximum), link files with ``<material>`` and
  ``<geometryFile>`` (and ``geometryScaling``), ``<approachDirection>`` (its direction),
  ``<eigenGrasps>`` and ``<virtualContacts>`` files. DOF ranges are the intersection of
  their joints' limits divided by the coupling ratios, as GraspIt! derives them.
- :func:`load_object_xml`: an object XML (``<geometryFile>``, ``<geometryScaling>``, ``<mass>``,
  ``<cog>``, ``<material>``) as a mesh, CoG and material, so the torque scale uses the
  file's centre of gravity as GraspIt! does.
- :func:`read_geometry`: Open Inventor ASCII ``.iv`` (the subset GraspIt!'s models use:
  Separator, Group, TransformSeparator, Transform, Translation, Rotation, RotationXYZ,
  Scale, MatrixTransform, Coordinate3, IndexedFaceSet, FaceSet, Cube, Cylinder, Sphere,
  Cone; appearance nodes are skipped), VRML 1.0 (the same nodes) and VRML 2.0 ``.wrl``
  (Transform, Group, Shape, IndexedFaceSet, Box, Cylinder, Sphere, Cone), ``.off``,
  ``.ply``, ``.stl``, ``.obj`` (through trimesh). Any other geometry node is an error
  naming the node and the file.

Colliders: GraspIt!'s link meshes are open surfaces (not watertight), so a link's collider
is the convex hull of its mesh (:func:`pfc_rs.hands.mesh_part`); concave links (a palm with
a knuckle housing) are therefore slightly larger than GraspIt!'s. The hand's ``mu`` is the
paper's 2.0; run with ``friction="materials"`` for GraspIt!'s per-material coefficients.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pfc_rs import _core, hands

MM = 1e-3
#: Segments around round primitives (Cylinder, Sphere, Cone) when triangulated.
ROUND_SEGMENTS = 32
#: GraspIt!'s amplitude range of an eigengrasp without ``<Limits>`` (``PostureStateEigen``).
EIGEN_AMPLITUDE_LIMITS = (-4.0, 4.0)


# ---------------------------------------------------------------------------
# Open Inventor / VRML


class GeometryError(ValueError):
    """A geometry file that cannot be read (the message names the file and node)."""


# Appearance and other nodes that carry no geometry: skipped with their content.
_SKIPPED = {
    "Material",
    "ShapeHints",
    "MaterialBinding",
    "NormalBinding",
    "Normal",
    "Info",
    "Texture2",
    "Texture2Transform",
    "TextureCoordinate2",
    "TextureCoordinateBinding",
    "DrawStyle",
    "LightModel",
    "Complexity",
    "Font",
    "PerspectiveCamera",
    "OrthographicCamera",
    "DirectionalLight",
    "PointLight",
    "SpotLight",
    "Environment",
    "BaseColor",
    "PickStyle",
    "Label",
    "Appearance",
    "ImageTexture",
    "TextureTransform",
    "TextureCoordinate",
    "Color",
    "NavigationInfo",
    "Viewpoint",
    "Background",
    "WorldInfo",
    "Fog",
    "PackedColor",
    "Units",
}


@dataclass
class _Node:
    type: str
    fields: dict
    children: list


_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[{}\[\](),|]|[^\s{}\[\](),|"]+')


def _tokens(text: str) -> list[str]:
    lines = []
    for line in text.splitlines():
        # comments run from '#' to the end of the line (outside strings)
        out, in_str = [], False
        for ch in line:
            if ch == '"':
                in_str = not in_str
            if ch == "#" and not in_str:
                break
            out.append(ch)
        lines.append("".join(out))
    return _TOKEN.findall("\n".join(lines))


def _is_number(t: str) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return False


class _Parser:
    def __init__(self, tokens: list[str], where: str):
        self.t, self.i, self.where = tokens, 0, where
        self.defs: dict[str, _Node] = {}

    def peek(self, k: int = 0) -> str | None:
        j = self.i + k
        return self.t[j] if j < len(self.t) else None

    def next(self) -> str:
        if self.i >= len(self.t):
            raise GeometryError(f"{self.where}: unexpected end of file")
        self.i += 1
        return self.t[self.i - 1]

    def expect(self, tok: str) -> None:
        got = self.next()
        if got != tok:
            raise GeometryError(f"{self.where}: expected {tok!r}, got {got!r} (token {self.i})")

    def starts_node(self) -> bool:
        a = self.peek()
        if a in ("DEF", "USE"):
            return True
        return a is not None and a[0].isalpha() and self.peek(1) == "{"

    def node(self) -> _Node:
        tok = self.next()
        if tok == "USE":
            name = self.next()
            if name not in self.defs:
                raise GeometryError(f"{self.where}: USE {name} before its DEF")
            return self.defs[name]
        name = None
        if tok == "DEF":
            name, tok = self.next(), self.next()
        self.expect("{")
        n = _Node(tok, {}, [])
        while self.peek() != "}":
            if self.peek() is None:
                raise GeometryError(f"{self.where}: node {tok} is not closed")
            if self.starts_node():
                n.children.append(self.node())
                continue
            key = self.next()
            n.fields[key] = self.value()
        self.expect("}")
        if name is not None:
            self.defs[name] = n
        return n

    def value(self):
        a = self.peek()
        if a == "[":
            self.next()
            out = []
            while self.peek() != "]":
                if self.peek() is None:
                    raise GeometryError(f"{self.where}: a list is not closed")
                if self.peek() == ",":
                    self.next()
                elif self.starts_node():
                    out.append(self.node())
                else:
                    out.append(self.next())
            self.next()
            return out
        if a == "(":
            out = []
            while self.next() != ")":
                pass
            return out
        if self.starts_node():
            return self.node()
        if a is not None and _is_number(a):
            out = []
            while self.peek() is not None and _is_number(self.peek()):
                out.append(self.next())
                if self.peek() == ",":
                    self.next()
            return out
        return [self.next()]  # an enum, boolean or string


def _floats(v, where: str, n: int | None = None) -> np.ndarray:
    try:
        a = np.asarray([float(x) for x in v if x != ","], dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError(f"{where}: expected numbers") from None
    if n is not None and a.size != n:
        raise GeometryError(f"{where}: expected {n} numbers, got {a.size}")
    if not np.isfinite(a).all():
        raise GeometryError(f"{where}: non-finite number")
    return a


def _axis_angle(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(axis)
    m = np.eye(4)
    if n == 0 or angle == 0:
        return m
    x, y, z = axis / n
    c, s, C = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    m[:3, :3] = [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ]
    return m


def _translate(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def _scale(s) -> np.ndarray:
    return np.diag([*s, 1.0])


class _Mesh:
    def __init__(self):
        self.v: list[np.ndarray] = []
        self.f: list[np.ndarray] = []
        self.n = 0

    def add(self, verts: np.ndarray, faces: np.ndarray, m: np.ndarray) -> None:
        if len(faces) == 0:
            return
        vh = np.c_[verts, np.ones(len(verts))] @ m.T
        if np.linalg.det(m[:3, :3]) < 0:  # a mirroring transform flips the winding
            faces = faces[:, ::-1]
        self.v.append(vh[:, :3])
        self.f.append(faces + self.n)
        self.n += len(verts)


def _polygons(index: list[int], where: str) -> list[list[int]]:
    polys, cur = [], []
    for k in index:
        if k < 0:
            if len(cur) >= 3:
                polys.append(cur)
            cur = []
        else:
            cur.append(k)
    if len(cur) >= 3:
        polys.append(cur)
    return polys


def _fan(polys: list[list[int]]) -> np.ndarray:
    tris = [(p[0], p[j], p[j + 1]) for p in polys for j in range(1, len(p) - 1)]
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _ring(r: float, y: float, n: int = ROUND_SEGMENTS) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    # Inventor's round primitives run along y; counterclockwise seen from +y
    return np.c_[r * np.sin(a), np.full(n, y), r * np.cos(a)]


def _cylinder(r: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    n = ROUND_SEGMENTS
    v = np.r_[_ring(r, -h / 2), _ring(r, h / 2), [[0, -h / 2, 0], [0, h / 2, 0]]]
    f = []
    for i in range(n):
        j = (i + 1) % n
        f += [(i, j, n + j), (i, n + j, n + i), (2 * n, j, i), (2 * n + 1, n + i, n + j)]
    return v, np.asarray(f)


def _cone(r: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    n = ROUND_SEGMENTS
    v = np.r_[_ring(r, -h / 2), [[0, h / 2, 0], [0, -h / 2, 0]]]
    f = []
    for i in range(n):
        j = (i + 1) % n
        f += [(i, j, n), (n + 1, j, i)]
    return v, np.asarray(f)


def _sphere(r: float) -> tuple[np.ndarray, np.ndarray]:
    # a UV sphere with poles on y and the equator on a ring: its extents are exactly +-r
    n, lat = ROUND_SEGMENTS, ROUND_SEGMENTS // 2
    rings = [_ring(r * math.sin(math.pi * i / lat), r * math.cos(math.pi * i / lat), n) for i in range(1, lat)]
    v = np.vstack([[[0.0, r, 0.0]]] + rings + [[[0.0, -r, 0.0]]])
    top, bottom = 0, len(v) - 1
    f = []
    for k in range(n):
        j = (k + 1) % n
        f.append((top, 1 + k, 1 + j))
        for i in range(lat - 2):
            t, b = 1 + i * n, 1 + (i + 1) * n
            f += [(b + k, b + j, t + j), (b + k, t + j, t + k)]
        last = 1 + (lat - 2) * n
        f.append((bottom, last + j, last + k))
    return v, np.asarray(f)


def _box(w: float, h: float, d: float) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    b = trimesh.creation.box((w, h, d))
    return np.asarray(b.vertices), np.asarray(b.faces)


def _num(fields: dict, key: str, default: float, where: str) -> float:
    if key not in fields:
        return default
    return float(_floats(fields[key], f"{where}: {key}", 1)[0])


def _walk(n: _Node, m: np.ndarray, coords: list, out: _Mesh, where: str, vrml2: bool) -> np.ndarray:
    """Adds node ``n``'s geometry under transform ``m``; returns the transform after it
    (Inventor transforms accumulate along a group's children)."""
    t, f = n.type, n.fields
    w = f"{where}: node {t}"
    if t in ("Separator", "TransformSeparator", "Selection", "Anchor", "Collision", "Billboard") or (
        vrml2 and t in ("Group", "Transform", "Shape")
    ):
        local = m
        if vrml2 and t == "Transform":
            local = m @ _vrml2_transform(f, w)
        saved = list(coords)
        kids = n.children + [c for k in ("children", "geometry") for c in _nodes(f.get(k))]
        for c in kids:
            local = _walk(c, local, coords, out, where, vrml2)
        coords[:] = saved
        return m
    if t == "Group":
        for c in n.children:
            m = _walk(c, m, coords, out, where, vrml2)
        return m
    if t in _SKIPPED:
        return m
    if t == "Transform":
        tr = _floats(f.get("translation", ["0", "0", "0"]), f"{w}: translation", 3)
        rot = _floats(f.get("rotation", ["0", "0", "1", "0"]), f"{w}: rotation", 4)
        sc = _floats(f.get("scaleFactor", ["1", "1", "1"]), f"{w}: scaleFactor", 3)
        so = _floats(f.get("scaleOrientation", ["0", "0", "1", "0"]), f"{w}: scaleOrientation", 4)
        ce = _floats(f.get("center", ["0", "0", "0"]), f"{w}: center", 3)
        SO = _axis_angle(so[:3], so[3])
        return (
            m
            @ _translate(tr)
            @ _translate(ce)
            @ _axis_angle(rot[:3], rot[3])
            @ SO
            @ _scale(sc)
            @ SO.T
            @ _translate(-ce)
        )
    if t == "Translation":
        return m @ _translate(_floats(f.get("translation", ["0", "0", "0"]), f"{w}: translation", 3))
    if t == "Rotation":
        r = _floats(f.get("rotation", ["0", "0", "1", "0"]), f"{w}: rotation", 4)
        return m @ _axis_angle(r[:3], r[3])
    if t == "RotationXYZ":
        ax = (f.get("axis") or ["X"])[0].upper()
        if ax not in "XYZ" or len(ax) != 1:
            raise GeometryError(f"{w}: axis must be X, Y or Z, got {ax}")
        return m @ _axis_angle(np.eye(3)["XYZ".index(ax)], _num(f, "angle", 0.0, w))
    if t == "Scale":
        return m @ _scale(_floats(f.get("scaleFactor", ["1", "1", "1"]), f"{w}: scaleFactor", 3))
    if t == "MatrixTransform":
        a = _floats(f.get("matrix", []), f"{w}: matrix", 16).reshape(4, 4)
        return m @ a.T  # Inventor's matrices act on row vectors
    if t in ("Coordinate3", "Coordinate"):
        pts = _floats(f.get("point", []), f"{w}: point")
        if pts.size % 3:
            raise GeometryError(f"{w}: point needs x y z triples")
        coords[:] = [pts.reshape(-1, 3)]
        return m
    if t == "IndexedFaceSet":
        pts = coords[0] if coords else np.zeros((0, 3))
        if vrml2:
            c = [x for x in _nodes(f.get("coord")) if x.type == "Coordinate"]
            if c:
                pts = _floats(c[0].fields.get("point", []), f"{w}: coord").reshape(-1, 3)
        try:
            idx = [int(float(x)) for x in f.get("coordIndex", [])]
        except ValueError:
            raise GeometryError(f"{w}: coordIndex must be integers") from None
        polys = _polygons(idx, w)
        if any(k >= len(pts) for p in polys for k in p):
            raise GeometryError(f"{w}: coordIndex refers past the {len(pts)} coordinates")
        ccw = (f.get("ccw") or ["TRUE"])[0].upper() != "FALSE"
        faces = _fan(polys)
        out.add(pts, faces if ccw else faces[:, ::-1], m)
        return m
    if t == "FaceSet":
        pts = coords[0] if coords else np.zeros((0, 3))
        nv = [int(float(x)) for x in f.get("numVertices", [])]
        start = int(_num(f, "startIndex", 0, w))
        polys, k = [], start
        for c in nv:
            if c < 0:  # SO_FACE_SET_USE_REST_OF_VERTICES
                c = len(pts) - k
            polys.append(list(range(k, k + c)))
            k += c
        if k > len(pts):
            raise GeometryError(f"{w}: numVertices uses {k} coordinates, {len(pts)} given")
        out.add(pts, _fan([p for p in polys if len(p) >= 3]), m)
        return m
    if t in ("Cube", "Box"):
        if t == "Box":
            s = _floats(f.get("size", ["2", "2", "2"]), f"{w}: size", 3)
        else:
            s = [_num(f, "width", 2.0, w), _num(f, "height", 2.0, w), _num(f, "depth", 2.0, w)]
        out.add(*_box(*s), m)
        return m
    if t == "Cylinder":
        out.add(*_cylinder(_num(f, "radius", 1.0, w), _num(f, "height", 2.0, w)), m)
        return m
    if t == "Cone":
        out.add(*_cone(_num(f, "bottomRadius", 1.0, w), _num(f, "height", 2.0, w)), m)
        return m
    if t == "Sphere":
        out.add(*_sphere(_num(f, "radius", 1.0, w)), m)
        return m
    raise GeometryError(
        f"{w}: not supported (supported: Separator, Group, Transform, Translation, Rotation, "
        "RotationXYZ, Scale, MatrixTransform, Coordinate3, IndexedFaceSet, FaceSet, Cube, Cylinder, "
        "Sphere, Cone; appearance nodes are skipped)"
    )


def _nodes(v) -> list:
    if isinstance(v, _Node):
        return [v]
    if isinstance(v, list):
        return [x for x in v if isinstance(x, _Node)]
    return []


def _vrml2_transform(f: dict, w: str) -> np.ndarray:
    tr = _floats(f.get("translation", ["0", "0", "0"]), f"{w}: translation", 3)
    rot = _floats(f.get("rotation", ["0", "0", "1", "0"]), f"{w}: rotation", 4)
    sc = _floats(f.get("scale", ["1", "1", "1"]), f"{w}: scale", 3)
    so = _floats(f.get("scaleOrientation", ["0", "0", "1", "0"]), f"{w}: scaleOrientation", 4)
    ce = _floats(f.get("center", ["0", "0", "0"]), f"{w}: center", 3)
    SO = _axis_angle(so[:3], so[3])
    return _translate(tr) @ _translate(ce) @ _axis_angle(rot[:3], rot[3]) @ SO @ _scale(sc) @ SO.T @ _translate(-ce)


def read_inventor(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (n, 3), faces (m, 3))`` of an Open Inventor ASCII or VRML file, in the
    file's units. Raises :class:`GeometryError` naming the file and the node."""
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except OSError as e:
        raise GeometryError(f"{path}: cannot read ({e})") from None
    head = text.lstrip()[:40]
    if head.startswith("#Inventor") and "binary" in head:
        raise GeometryError(f"{path}: binary Open Inventor is not supported (convert it to ASCII)")
    vrml2 = head.startswith("#VRML V2") or head.startswith("#VRML V97")
    p = _Parser(_tokens(text), str(path))
    out, coords = _Mesh(), []
    m = np.eye(4)
    while p.peek() is not None:
        if not p.starts_node():
            raise GeometryError(f"{path}: expected a node, got {p.peek()!r}")
        m = _walk(p.node(), m, coords, out, str(path), vrml2)
    if not out.v:
        raise GeometryError(f"{path}: no geometry (no faces)")
    return np.concatenate(out.v), np.concatenate(out.f).astype(np.int64)


def read_geometry(path: str | Path, file_type: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, faces)`` of a geometry file in its own units: Inventor / VRML by
    :func:`read_inventor`, anything else (``.off``, ``.ply``, ``.stl``, ``.obj``) by trimesh.
    ``file_type`` is GraspIt!'s ``type`` attribute (``Inventor``, ``off``, ``ply``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"geometry file {path}: no such file")
    kind = (file_type or "").lower()
    if kind == "inventor" or (not kind and path.suffix.lower() in (".iv", ".wrl", ".vrml")):
        return read_inventor(path)
    import trimesh

    try:
        mesh = trimesh.load(str(path), file_type=kind or None, process=False, force="mesh")
    except Exception as e:  # noqa: BLE001 - trimesh raises many types
        raise GeometryError(f"{path}: not a readable mesh ({type(e).__name__}: {e})") from None
    if len(mesh.faces) == 0:
        raise GeometryError(f"{path}: no faces")
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


# ---------------------------------------------------------------------------
# XML helpers


def _xml(path: Path) -> ET.Element:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ValueError(f"{path}: not XML ({e})") from None


def _text(el: ET.Element | None) -> str | None:
    return None if el is None or el.text is None else el.text.strip()


def _numbers(text: str | None, where: str, n: int | None = None) -> list[float]:
    try:
        v = [float(x) for x in (text or "").replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"{where}: expected numbers, got {text!r}") from None
    if n is not None and len(v) != n:
        raise ValueError(f"{where}: expected {n} numbers, got {text!r}")
    if not all(math.isfinite(x) for x in v):
        raise ValueError(f"{where}: non-finite number in {text!r}")
    return v


def _rot(axis: str, deg: float) -> np.ndarray:
    return _axis_angle(np.eye(3)["xyz".index(axis)], math.radians(deg))


def _transform(el: ET.Element | None, where: str) -> np.ndarray:
    """GraspIt!'s ``<transform>``: its children composed in file order (mm -> m)."""
    m = np.eye(4)
    if el is None:
        return m
    for c in el:
        w = f"{where}: <{c.tag}>"
        if c.tag == "translation":
            m = m @ _translate(np.asarray(_numbers(c.text, w, 3)) * MM)
        elif c.tag == "rotation":
            parts = (c.text or "").split()
            if len(parts) != 2 or parts[1] not in ("x", "y", "z"):
                raise ValueError(f"{w}: expected 'angle_deg axis' (axis x, y or z), got {c.text!r}")
            m = m @ _rot(parts[1], _numbers(parts[0], w, 1)[0])
        elif c.tag == "rotationMatrix":
            r = np.eye(4)
            r[:3, :3] = np.asarray(_numbers(c.text, w, 9)).reshape(3, 3)  # GraspIt!'s mat3 is row-major
            m = m @ r
        elif c.tag == "fullTransform":
            from pfc_rs.graspit_io import parse_full_transform

            q, t = parse_full_transform(c.text or "", w)
            r = np.eye(4)
            r[:3, :3] = _quat_matrix(q)
            r[:3, 3] = np.asarray(t) * MM
            m = m @ r
        else:
            raise ValueError(f"{w}: unknown transform element")
    return m


def _quat_matrix(q) -> np.ndarray:
    from pfc_rs.pipeline import pose_matrix

    return pose_matrix([0, 0, 0], q)[:3, :3]


def _pose_of(m: np.ndarray) -> dict:
    from pfc_rs.pipeline import quaternion_wxyz

    return hands.pose([float(x) for x in m[:3, 3]], quaternion_wxyz(m[:3, :3]))


# ---------------------------------------------------------------------------
# bodies: links and objects


@dataclass
class Body:
    """A GraspIt! body file: geometry in metres (scaling applied), material, CoG (metres,
    ``None`` if the file gives none), mass (grams, GraspIt!'s unit; informative)."""

    vertices: np.ndarray
    faces: np.ndarray
    material: str | None
    cog_m: np.ndarray | None
    mass_g: float | None
    geometry_file: Path


def load_body(path: str | Path) -> Body:
    """A link or object XML (``<material>``, ``<mass>``, ``<cog>``, ``<geometryFile type=...>``,
    ``<geometryScaling>`` or ``geometryScalingX/Y/Z``, ``<geometryOffset><transform>``)."""
    path = Path(path)
    root = _xml(path)
    geo = root.find("geometryFile")
    if _text(geo) is None:
        raise ValueError(f"{path}: <geometryFile> is missing")
    gfile = path.parent / _text(geo)
    v, f = read_geometry(gfile, geo.get("type"))
    s = [1.0, 1.0, 1.0]
    if _text(root.find("geometryScaling")) is not None:
        s = _numbers(_text(root.find("geometryScaling")), f"{path}: <geometryScaling>", 1) * 3
    else:
        for i, k in enumerate("XYZ"):
            t = _text(root.find(f"geometryScaling{k}"))
            if t is not None:
                s[i] = _numbers(t, f"{path}: <geometryScaling{k}>", 1)[0]
    if min(s) <= 0:
        raise ValueError(f"{path}: geometry scaling must be > 0, got {s}")
    m = _scale(s)
    off = root.find("geometryOffset")
    if off is not None:
        # GraspIt! applies the offset after the scaling, in its own units (mm)
        o = _transform(off.find("transform"), f"{path}: <geometryOffset>")
        o[:3, 3] /= MM
        m = o @ m
    v = (np.c_[v, np.ones(len(v))] @ m.T)[:, :3] * MM
    mat = _text(root.find("material"))
    if mat is not None and mat.lower() not in hands.FRICTION_TABLE:
        raise ValueError(f"{path}: <material> {mat!r} is not one of GraspIt!'s ({', '.join(hands.MATERIALS)})")
    cog = _text(root.find("cog"))
    mass = _text(root.find("mass"))
    return Body(
        v,
        f,
        None if mat is None else mat.lower(),
        None if cog is None else np.asarray(_numbers(cog, f"{path}: <cog>", 3)) * MM,
        None if mass is None else _numbers(mass, f"{path}: <mass>", 1)[0],
        gfile,
    )


def load_object_xml(path: str | Path) -> Body:
    """A GraspIt! object XML (see :func:`load_body`); use :func:`pfc_rs.objects.load_object`
    for an object ready to simulate (CoG from the file, torque radius from that CoG)."""
    return load_body(path)


# ---------------------------------------------------------------------------
# robots


_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_THETA = re.compile(rf"^\s*d(\d+)\s*(?:\*\s*([-+]?{_NUMBER}))?\s*(?:([+-])\s*({_NUMBER}))?\s*$")


def _theta(text: str | None, where: str, tag: str = "theta") -> tuple[int, float, float]:
    """``dN[*ratio][+offset]`` -> (dof, ratio, offset): degrees in ``<theta>``, mm in ``<d>``."""
    m = _THETA.match(text or "")
    if not m:
        raise ValueError(f"{where}: <{tag}> must be dN[*ratio][+offset] (e.g. d0+90, d1*0.333333333+40), got {text!r}")
    dof, ratio, sign, off = m.groups()
    try:
        r = 1.0 if ratio is None else float(ratio)
        o = 0.0 if off is None else float(off) * (-1.0 if sign == "-" else 1.0)
    except ValueError:
        raise ValueError(f"{where}: <{tag}> {text!r}: bad number") from None
    return int(dof), r, o


def _link(path: Path, name: str) -> dict:
    b = load_body(path)
    return hands.link(name, [hands.mesh_part(b.vertices)], b.material)


def _eigengrasps(path: Path, n_dofs: int) -> dict:
    root = _xml(path)
    dims = root.get("dimensions")
    if dims is not None and int(dims) != n_dofs:
        raise ValueError(f"{path}: dimensions={dims} but the robot has {n_dofs} DOFs")

    def vals(el: ET.Element | None, where: str) -> list[float]:
        out = [0.0] * n_dofs
        dv = None if el is None else el.find("DimVals")
        for k, v in ({} if dv is None else dv.attrib).items():
            m = re.fullmatch(r"d(\d+)", k)
            if not m or int(m.group(1)) >= n_dofs:
                raise ValueError(f"{where}: <DimVals> attribute {k!r} is not a DOF d0..d{n_dofs - 1}")
            out[int(m.group(1))] = _numbers(v, f"{where}: {k}", 1)[0]
        return out

    directions, limits = [], []
    for i, eg in enumerate(root.findall("EG")):
        directions.append(vals(eg, f"{path}: EG {i}"))
        lim = eg.find("Limits")
        limits.append(
            EIGEN_AMPLITUDE_LIMITS
            if lim is None
            else (
                _numbers(lim.get("min"), f"{path}: EG {i} Limits min", 1)[0],
                _numbers(lim.get("max"), f"{path}: EG {i} Limits max", 1)[0],
            )
        )
    if not directions:
        raise ValueError(f"{path}: no <EG> eigengrasp")
    origin = vals(root.find("ORIGIN"), f"{path}: ORIGIN")
    return {"origin": origin, "directions": directions, "amplitude_limits": [list(x) for x in limits]}


def _virtual_contacts(path: Path, link_index) -> list[dict]:
    root = _xml(path)
    out = []
    for i, vc in enumerate(root.findall("virtual_contact")):
        w = f"{path}: virtual_contact {i}"
        finger = int(_numbers(_text(vc.find("finger_number")), f"{w} finger_number", 1)[0])
        lk = int(_numbers(_text(vc.find("link_number")), f"{w} link_number", 1)[0])
        loc = _numbers(_text(vc.find("location")), f"{w} location", 3)
        n = _numbers(_text(vc.find("normal")), f"{w} normal", 3)
        mu = _numbers(_text(vc.find("sCof")), f"{w} sCof", 1)[0] if vc.find("sCof") is not None else 0.0
        out.append({"link": link_index(finger, lk, w), "point_m": [x * MM for x in loc], "normal": n, "mu": mu})
    return out


def load_robot(path: str | Path, *, mu: float = _core.MU) -> dict:
    """A GraspIt! robot XML as a hand description (see the module doc; ``mu`` is the
    single friction coefficient of ``friction="hand"`` runs). Raises ValueError naming the
    file and element; geometry errors name the node."""
    path = Path(path)
    root = _xml(path)
    if root.tag != "robot":
        raise ValueError(f"{path}: the root element is <{root.tag}>, not <robot>")
    ivdir = path.parent / "iv"
    name = root.get("DBName") or root.get("type") or path.stem
    palm_file = _text(root.find("palm"))
    if palm_file is None:
        raise ValueError(f"{path}: <palm> is missing")
    palm = _link(ivdir / palm_file, "palm")
    dof_els = root.findall("dof")
    if not dof_els:
        raise ValueError(f"{path}: no <dof>")
    n_dofs = len(dof_els)
    dof_type = [(d.get("type") or "r").strip() for d in dof_els]
    closes = []
    for i, d in enumerate(dof_els):
        if dof_type[i] not in ("r", "b"):
            raise ValueError(f"{path}: <dof> {i} type {dof_type[i]!r} is not supported (r: rigid, b: breakaway)")
        vel = _numbers(_text(d.find("defaultVelocity")) or "0", f"{path}: <dof> {i} <defaultVelocity>", 1)[0]
        if vel < 0:
            raise ValueError(
                f"{path}: <dof> {i}: closing toward the DOF minimum (defaultVelocity < 0) is not supported"
            )
        closes.append(vel > 0)
    lo, hi = [-math.inf] * n_dofs, [math.inf] * n_dofs
    kinds: list[set] = [set() for _ in range(n_dofs)]
    chains, link_counts = [], []
    for c, ch in enumerate(root.findall("chain")):
        w = f"{path}: chain {c}"
        base = _transform(ch.find("transform"), w)
        joints, seen = [], set()
        for k, j in enumerate(ch.findall("joint")):
            jw = f"{w} joint {k}"
            jtype = (j.get("type") or "").strip()
            if jtype not in ("Revolute", "Prismatic"):
                raise ValueError(f"{jw}: type {j.get('type')!r}: only Revolute and Prismatic (DH) joints are supported")
            # A prismatic joint's DOF expression is in <d> (mm), its theta a number (degrees).
            var = "d" if jtype == "Prismatic" else "theta"
            dof, ratio, off = _theta(_text(j.find(var)), jw, var)
            if dof >= n_dofs:
                raise ValueError(f"{jw}: <theta> names DOF d{dof}; the robot has {n_dofs}")
            if ratio == 0:
                raise ValueError(f"{jw}: coupling ratio 0")
            get = lambda tag: _numbers(_text(j.find(tag)), f"{jw} <{tag}>", 1)[0]  # noqa: E731, B023 - used in this iteration
            if jtype == "Prismatic":
                jmin, jmax = get("minValue") * MM, get("maxValue") * MM
            else:
                jmin, jmax = math.radians(get("minValue")), math.radians(get("maxValue"))
            a, b = sorted((jmin / ratio, jmax / ratio))
            lo[dof], hi[dof] = max(lo[dof], a), min(hi[dof], b)
            kinds[dof].add(jtype)
            if jtype == "Prismatic":
                joints.append(
                    hands.prismatic(
                        dof,
                        a_m=get("a") * MM,
                        d_m=off * MM,
                        alpha_rad=math.radians(get("alpha")),
                        theta_offset_rad=math.radians(get("theta")),
                        ratio=ratio,
                        limits_m=(jmin, jmax),
                        breakaway=dof_type[dof] == "b" and dof in seen,
                    )
                )
            else:
                joints.append(
                    hands.revolute(
                        dof,
                        a_m=get("a") * MM,
                        d_m=get("d") * MM,
                        alpha_rad=math.radians(get("alpha")),
                        theta_offset_rad=math.radians(off),
                        ratio=ratio,
                        limits_rad=(jmin, jmax),
                        breakaway=dof_type[dof] == "b" and dof in seen,
                    )
                )
            seen.add(dof)
        link_els = ch.findall("link")
        if len(link_els) != len(joints):
            raise ValueError(
                f"{w}: {len(joints)} joints but {len(link_els)} links (GraspIt!'s multi-joint links are not supported)"
            )
        links = []
        for k, le in enumerate(link_els):
            jt = (le.get("dynamicJointType") or "").strip()
            if jt not in ("Revolute", "Prismatic"):
                raise ValueError(f"{w} link {k}: dynamicJointType {jt!r}: only Revolute and Prismatic are supported")
            links.append(_link(ivdir / (_text(le) or ""), f"chain{c}_link{k}"))
        link_counts.append(len(links))
        chains.append(hands.chain(f"chain{c}", joints, links, _pose_of(base)))
    for i in range(n_dofs):
        if not (math.isfinite(lo[i]) and math.isfinite(hi[i])):
            raise ValueError(f"{path}: <dof> {i} drives no joint")
        if lo[i] > hi[i]:
            raise ValueError(f"{path}: <dof> {i}: its joints' limits do not overlap")
    for i in range(n_dofs):
        if len(kinds[i]) > 1:
            raise ValueError(
                f"{path}: <dof> {i} drives both revolute and prismatic joints (its unit is one of radians or metres)"
            )
    dofs = [hands.dof(f"d{i}", lo[i], hi[i], closes[i], metres=kinds[i] == {"Prismatic"}) for i in range(n_dofs)]
    approach = [0.0, 0.0, 1.0]
    ad = root.find("approachDirection")
    if ad is not None:
        approach = _numbers(_text(ad.find("direction")), f"{path}: <approachDirection><direction>", 3)

    def link_index(finger: int, k: int, where: str) -> int:
        if finger < 0:
            return 0
        if finger >= len(link_counts) or not 0 <= k < link_counts[finger]:
            raise ValueError(f"{where}: finger {finger} link {k} is not a link of the robot")
        return 1 + sum(link_counts[:finger]) + k

    vcs = []
    vc_file = _text(root.find("virtualContacts"))
    if vc_file:
        vcs = _virtual_contacts(path.parent / vc_file, link_index)
    eg = None
    eg_file = _text(root.find("eigenGrasps"))
    if eg_file:
        eg = _eigengrasps(path.parent / eg_file, n_dofs)
    return hands.description(
        name,
        palm,
        chains,
        dofs,
        approach=approach,
        mu=mu,
        virtual_contacts=vcs,
        eigengrasps=eg,
        source=f"GraspIt! robot {path}",
    )
