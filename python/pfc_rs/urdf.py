"""URDF hands, as hand descriptions (:mod:`pfc_rs.hands`): multi-finger hands with revolute
fingers and parallel-jaw grippers with prismatic fingers.

A URDF tree whose root is the palm and whose fingers are serial chains of revolute,
continuous or prismatic joints from it. Each chain's joint axes are re-expressed with DH parameters
(GraspIt!'s convention, the core's): consecutive axes define the DH frames (x along their
common normal), and each URDF link's geometry is moved into its DH frame, so the forward
kinematics is the URDF's for every joint value. ``<mimic>`` joints couple to the joint they
mimic (``ratio = multiplier``, the offset into the DH angle); every other moving joint is a
DOF, closing toward its upper limit unless named in ``held`` (held DOFs keep their pre-grasp
value while the hand closes, like the Barrett spread); a chain whose joints mimic another
chain's comes after it, whatever the file's order. A prismatic DOF (metres) closes in the
direction that moves its fingers' geometry toward the approach axis (the line through the
palm origin along ``approach``): a Franka-hand-like finger whose joint opens with a growing
value closes toward its lower limit, and its DOF is then the *negated* joint value (range
``[-upper, -lower]``, closing toward its max as every DOF does); ``close_toward`` overrides
this per joint name (``"upper"`` or ``"lower"``). Fixed joints merge their child into
the parent. Collision geometry (``<collision>``, else ``<visual>``): ``box``, ``cylinder``
(along z, as URDF), ``sphere``, and ``mesh`` files trimesh reads (STL, OBJ; ``package://``
paths are looked up beside the URDF), a mesh's collider being its convex hull.

Not supported (a ValueError names the joint): floating/planar joints, trees that branch
below the palm, a ``<mimic>`` of a joint of the other kind (revolute vs prismatic).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from pfc_rs import _core, hands


def _floats(text: str | None, n: int, where: str, default=None) -> np.ndarray:
    if text is None:
        if default is None:
            raise ValueError(f"{where}: missing")
        return np.asarray(default, dtype=np.float64)
    try:
        v = np.asarray([float(x) for x in text.split()], dtype=np.float64)
    except ValueError:
        raise ValueError(f"{where}: expected {n} numbers, got {text!r}") from None
    if v.size != n or not np.isfinite(v).all():
        raise ValueError(f"{where}: expected {n} finite numbers, got {text!r}")
    return v


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


#: Internal ``<origin>`` attribute holding an exact 4x4 (row-major), written by the MJCF
#: reader (:mod:`pfc_rs.mjcf`) so its frames need no round trip through roll-pitch-yaw.
MATRIX_ATTR = "_pfc_matrix"
#: Capsule geometry (an extension some URDFs use; the MJCF reader's capsules): ``radius``,
#: ``length`` of the segment along z.
CAPSULE_TAG = "capsule"


def _origin(el: ET.Element | None, where: str) -> np.ndarray:
    m = np.eye(4)
    o = None if el is None else el.find("origin")
    if o is not None and o.get(MATRIX_ATTR) is not None:
        return _floats(o.get(MATRIX_ATTR), 16, f"{where} origin").reshape(4, 4)
    if o is not None:
        m[:3, :3] = _rpy(*_floats(o.get("rpy"), 3, f"{where} origin rpy", (0, 0, 0)))
        m[:3, 3] = _floats(o.get("xyz"), 3, f"{where} origin xyz", (0, 0, 0))
    return m


def _pose(m: np.ndarray) -> dict:
    from pfc_rs.pipeline import quaternion_wxyz

    return hands.pose([float(x) for x in m[:3, 3]], quaternion_wxyz(m[:3, :3]))


def _mesh_file(name: str, base: Path, where: str) -> Path:
    if name.startswith("package://"):
        rest = name[len("package://") :]
        parts = Path(rest).parts
        for cand in (base / Path(*parts[1:]), base / rest, base.parent / rest):
            if cand.is_file():
                return cand
        raise FileNotFoundError(f"{where}: mesh {name}: not found beside {base} (package paths are looked up there)")
    if name.startswith("file://"):
        name = name[len("file://") :]
    p = Path(name) if Path(name).is_absolute() else base / name
    if not p.is_file():
        raise FileNotFoundError(f"{where}: mesh {p}: no such file")
    return p


def _parts(link: ET.Element, base: Path, pre: np.ndarray) -> list[dict]:
    """The link's collision parts, posed by ``pre`` @ their origin (link frame -> target)."""
    name = link.get("name")
    els = link.findall("collision") or link.findall("visual")
    out = []
    for k, el in enumerate(els):
        where = f"link {name!r} {el.tag} {k}"
        m = pre @ _origin(el, where)
        g = el.find("geometry")
        shape = None if g is None or len(g) == 0 else g[0]
        if shape is None:
            raise ValueError(f"{where}: no geometry")
        if shape.tag == "box":
            s = _floats(shape.get("size"), 3, f"{where} box size")
            out.append(hands.box(s / 2, _pose(m)))
        elif shape.tag == "cylinder":
            out.append(
                hands.cylinder(
                    float(_floats(shape.get("length"), 1, f"{where} length")[0]) / 2,
                    float(_floats(shape.get("radius"), 1, f"{where} radius")[0]),
                    _pose(m),
                )
            )
        elif shape.tag == "sphere":
            r = float(_floats(shape.get("radius"), 1, f"{where} radius")[0])
            out.append(hands.capsule([0, 0, 0], [0, 0, 0], r, _pose(m)))
        elif shape.tag == CAPSULE_TAG:
            r = float(_floats(shape.get("radius"), 1, f"{where} radius")[0])
            h = float(_floats(shape.get("length"), 1, f"{where} length")[0]) / 2
            out.append(hands.capsule([0, 0, -h], [0, 0, h], r, _pose(m)))
        elif shape.tag == "mesh":
            import trimesh

            path = _mesh_file(shape.get("filename") or "", base, where)
            try:
                mesh = trimesh.load(str(path), force="mesh", process=False)
            except Exception as e:  # noqa: BLE001 - trimesh raises many types
                raise ValueError(f"{where}: mesh {path}: not readable ({type(e).__name__}: {e})") from None
            s = _floats(shape.get("scale"), 3, f"{where} mesh scale", (1, 1, 1))
            v = np.asarray(mesh.vertices, dtype=np.float64) * s
            v = (np.c_[v, np.ones(len(v))] @ m.T)[:, :3]
            out.append(hands.mesh_part(v))
        else:
            raise ValueError(f"{where}: geometry <{shape.tag}> is not supported (box, cylinder, sphere, capsule, mesh)")
    return out


def _dh_step(F: np.ndarray, p: np.ndarray, u: np.ndarray) -> tuple[dict, np.ndarray]:
    """DH parameters (at joint value 0) taking frame ``F`` (its z = the current joint axis)
    to a frame whose z is the line (p, u); returns them and that frame."""
    o, x0, z0 = F[:3, 3], F[:3, 0], F[:3, 2]
    c = np.cross(z0, u)
    if np.linalg.norm(c) > 1e-9:
        x = c / np.linalg.norm(c)
        # closest points o + t z0 and p + s u of the two lines
        w = o - p
        b, d_, e = z0 @ u, z0 @ w, u @ w
        den = 1 - b * b
        t = (b * e - d_) / den
        s = (e - b * d_) / den
        c1, c2 = o + t * z0, p + s * u
        a = float((c2 - c1) @ x)
        d = float(t)
    else:  # parallel axes
        r = (p - o) - ((p - o) @ z0) * z0
        x = r / np.linalg.norm(r) if np.linalg.norm(r) > 1e-12 else x0
        c2 = o + r
        a, d = float(np.linalg.norm(r)) if np.linalg.norm(r) > 1e-12 else 0.0, 0.0
    theta = math.atan2(float(np.cross(x0, x) @ z0), float(x0 @ x))
    alpha = math.atan2(float(np.cross(z0, u) @ x), float(z0 @ u))
    G = np.eye(4)
    G[:3, 0], G[:3, 2] = x, u / np.linalg.norm(u)
    G[:3, 1] = np.cross(G[:3, 2], x)
    G[:3, 3] = c2
    return {"d_m": d, "a_m": a, "alpha_rad": alpha, "theta_offset_rad": theta}, G


def _mimic_order(starts: list, by_parent: dict) -> list:
    """The chains (by their first joint) reordered so that a chain mimicking a joint of
    another chain comes after it (a Robotiq-style linkage lists mimics before their master);
    otherwise the file's order. A cycle keeps the file's order (the mimic is then refused)."""

    def walk(j):
        names, masters = [], []
        while j is not None:
            names.append(j.get("name"))
            m = j.find("mimic")
            if m is not None:
                masters.append(m.get("joint"))
            nxt, stack = None, [j.find("child").get("link")]
            while stack:  # through fixed joints to the next moving one
                for c in by_parent.get(stack.pop(), []):
                    if c.get("type") == "fixed":
                        stack.append(c.find("child").get("link"))
                    elif nxt is None:
                        nxt = c
            j = nxt
        return set(names), [m for m in masters if m not in names]

    info = [walk(j) for j, _ in starts]
    order, seen = [], set()
    pending = list(range(len(starts)))
    while pending:
        ready = [i for i in pending if all(m in seen for m in info[i][1])]
        i = ready[0] if ready else pending[0]
        order.append(i)
        seen |= info[i][0]
        pending.remove(i)
    return [starts[i] for i in order]


def load_urdf(
    path: str | Path,
    *,
    held: tuple[str, ...] = (),
    approach=(0.0, 0.0, 1.0),
    mu: float = _core.MU,
    material: str | None = None,
    close_toward: dict[str, str] | None = None,
) -> dict:
    """A URDF hand (see the module doc) as a hand description. ``held``: names of joints
    whose DOF does not close; ``approach``: in the root (palm) link's frame; ``material``:
    every link's (URDF has none); ``close_toward``: joint name -> ``"upper"``/``"lower"``,
    the limit a prismatic DOF closes toward (default: toward the approach axis)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise ValueError(f"{path}: not a readable URDF ({e})") from None
    return load_urdf_tree(root, path, held=held, approach=approach, mu=mu, material=material, close_toward=close_toward)


def load_urdf_tree(
    root: ET.Element,
    path: str | Path,
    *,
    held: tuple[str, ...] = (),
    approach=(0.0, 0.0, 1.0),
    mu: float = _core.MU,
    material: str | None = None,
    close_toward: dict[str, str] | None = None,
) -> dict:
    """:func:`load_urdf` of an already parsed ``<robot>`` element (``path``: for messages and
    relative mesh files)."""
    path = Path(path)
    if root.tag != "robot":
        raise ValueError(f"{path}: the root element is <{root.tag}>, not <robot>")
    base = path.parent
    links = {lk.get("name"): lk for lk in root.findall("link")}
    joints = root.findall("joint")
    children = {j.find("child").get("link") for j in joints}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ValueError(f"{path}: expected one root link (the palm), found {roots}")
    by_parent: dict[str, list[ET.Element]] = {}
    for j in joints:
        by_parent.setdefault(j.find("parent").get("link"), []).append(j)

    # fixed joints merge their child into the parent: collect each movable body's links
    def body(link: str, pre: np.ndarray, where: list) -> list[ET.Element]:
        """Parts of ``link`` and its fixed descendants into ``where``; returns the movable
        joints leaving this body, with the transform from the body frame to their parent."""
        where.extend(_parts(links[link], base, pre))
        out = []
        for j in by_parent.get(link, []):
            t = j.get("type")
            T = pre @ _origin(j, f"{path}: joint {j.get('name')!r}")
            if t == "fixed":
                out += body(j.find("child").get("link"), T, where)
            elif t in ("revolute", "continuous", "prismatic"):
                out.append((j, T))
            else:
                raise ValueError(
                    f"{path}: joint {j.get('name')!r}: type {t!r} is not supported (revolute, continuous, "
                    "prismatic, fixed)"
                )
        return out

    close_toward = dict(close_toward or {})
    for jn, side in close_toward.items():
        if side not in ("upper", "lower"):
            raise ValueError(f"close_toward[{jn!r}] = {side!r}: expected 'upper' or 'lower'")
    palm_parts: list[dict] = []
    starts = _mimic_order(body(roots[0], np.eye(4), palm_parts), by_parent)
    kind_of: dict[int, str] = {}  # DOF -> "revolute" / "prismatic"
    slide_dirs: dict[int, list[float]] = {}  # prismatic DOF -> d(distance to the approach axis)/d(dof) of its fingers
    a_axis = np.asarray(approach, dtype=np.float64)
    a_axis = a_axis / np.linalg.norm(a_axis) if np.linalg.norm(a_axis) > 0 else np.array([0.0, 0.0, 1.0])
    dof_of: dict[str, int] = {}
    dofs: list[dict] = []
    lims: list[list[float]] = []
    chains = []
    for c, (j0, T0) in enumerate(starts):
        seq = []  # (joint element, joint frame in palm at q = 0, link parts in the URDF link frame)
        j, T = j0, T0
        while True:
            name = j.get("name")
            where = f"{path}: joint {name!r}"
            child = j.find("child").get("link")
            parts: list[dict] = []
            nxt = body(child, np.eye(4), parts)
            seq.append((j, T, parts))
            if len(nxt) > 1:
                raise ValueError(f"{where}: the tree branches at link {child!r} (fingers must be serial chains)")
            if not nxt:
                break
            j, Tn = nxt[0]
            T = T @ Tn  # child frame (q = 0) is the joint frame
        F = None
        djoints, dlinks = [], []
        for _k, (j, T, parts) in enumerate(seq):
            name = j.get("name")
            where = f"{path}: joint {name!r}"
            ax = _floats(
                (j.find("axis").get("xyz") if j.find("axis") is not None else None), 3, f"{where} axis", (1, 0, 0)
            )
            if np.linalg.norm(ax) < 1e-12:
                raise ValueError(f"{where}: zero axis")
            u = T[:3, :3] @ (ax / np.linalg.norm(ax))
            if F is None:  # the chain base: z along the first axis
                x0 = np.cross(u, [0, 0, 1] if abs(u[2]) < 0.9 else [1, 0, 0])
                F = np.eye(4)
                F[:3, 2], F[:3, 0] = u, x0 / np.linalg.norm(x0)
                F[:3, 1] = np.cross(u, F[:3, 0])
                F[:3, 3] = T[:3, 3]
                base_frame = F.copy()
            else:
                dh, F = _dh_step(F, T[:3, 3], u)
                djoints[-1]["dh"] = dh
            lim = j.find("limit")
            kind = "prismatic" if j.get("type") == "prismatic" else "revolute"
            if j.get("type") == "continuous":
                lo, hi = -math.pi, math.pi
            else:
                if lim is None:
                    raise ValueError(f"{where}: a {j.get('type')} joint needs <limit lower upper>")
                try:
                    lo, hi = float(lim.get("lower", 0)), float(lim.get("upper", 0))
                except ValueError:
                    raise ValueError(f"{where}: <limit> lower/upper must be numbers") from None
                if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                    raise ValueError(f"{where}: <limit lower={lo} upper={hi}> must be finite and ordered")
            mim = j.find("mimic")
            if mim is not None:
                m = mim.get("joint")
                if m not in dof_of:
                    raise ValueError(f"{where}: mimics {m!r}, which is not an earlier moving joint")
                try:
                    d, ratio, off = dof_of[m], float(mim.get("multiplier", 1.0)), float(mim.get("offset", 0.0))
                except ValueError:
                    raise ValueError(f"{where}: <mimic> multiplier/offset must be numbers") from None
                if kind_of[d] != kind:
                    raise ValueError(f"{where}: a {kind} joint mimics {m!r}, a {kind_of[d]} one (not supported)")
            else:
                d, ratio, off = len(dofs), 1.0, 0.0
                dofs.append(hands.dof(name, lo, hi, closes=name not in held, metres=kind == "prismatic"))
                lims.append([lo, hi])
                kind_of[d] = kind
            dof_of[name] = d
            if kind == "prismatic":
                # closing sense: how the finger's geometry moves relative to the approach axis
                cs = [
                    np.asarray(p["pose"]["position_m"])
                    if p["shape"] != "convex_hull"
                    else np.mean(np.asarray(p["points_m"]), axis=0)
                    for p in parts
                ]
                c = (T @ np.r_[np.mean(cs, axis=0) if cs else np.zeros(3), 1.0])[:3]
                r = c - (c @ a_axis) * a_axis
                slide_dirs.setdefault(d, []).append(float(ratio * (r @ u)))
            djoints.append(
                {
                    "type": kind,
                    "dh": {"d_m": 0.0, "a_m": 0.0, "alpha_rad": 0.0, "theta_offset_rad": 0.0},
                    "dof": d,
                    "ratio": ratio,
                    "limits_m" if kind == "prismatic" else "limits_rad": [lo - off, hi - off],
                    "breakaway": False,
                    "_offset": off,
                }
            )
            # the link's frame: the next joint decides the DH frame; provisional until then
            dlinks.append((j.find("child").get("link"), T, parts))
        # the last joint: its DH frame keeps the axis (a = d = alpha = 0)
        frames = []
        G = base_frame
        for _k, jd in enumerate(djoints):
            dh = jd["dh"]
            ct, st = math.cos(dh["theta_offset_rad"]), math.sin(dh["theta_offset_rad"])
            ca, sa = math.cos(dh["alpha_rad"]), math.sin(dh["alpha_rad"])
            G = G @ np.array(
                [
                    [ct, -st * ca, st * sa, dh["a_m"] * ct],
                    [st, ct * ca, -ct * sa, dh["a_m"] * st],
                    [0, sa, ca, dh["d_m"]],
                    [0, 0, 0, 1],
                ]
            )
            frames.append(G)
            off = jd.pop("_offset")
            # the mimic offset: an angle (revolute) or a slide along the axis (prismatic)
            dh["d_m" if jd["type"] == "prismatic" else "theta_offset_rad"] += off
        out_links = []
        for (lname, T, parts), G in zip(dlinks, frames):
            C = np.linalg.inv(G) @ T  # URDF link frame in the DH frame (q = 0)
            moved = []
            for p in parts:
                q = dict(p)
                from pfc_rs.pipeline import pose_matrix

                P = C @ pose_matrix(p["pose"]["position_m"], p["pose"]["quaternion_wxyz"])
                if p["shape"] == "convex_hull":
                    pts = np.asarray(p["points_m"])
                    q["points_m"] = ((np.c_[pts, np.ones(len(pts))] @ P.T)[:, :3]).tolist()
                    q["pose"] = hands.pose()
                else:
                    q["pose"] = _pose(P)
                moved.append(q)
            out_links.append(hands.link(lname, moved, material))
        chains.append(hands.chain(seq[0][0].get("name"), djoints, out_links, _pose(base_frame)))
    # DOF ranges: the intersection of their joints' limits over the coupling
    for ch in chains:
        for jd in ch["joints"]:
            if jd["ratio"] != 0:
                a, b = sorted(np.asarray(jd.get("limits_rad", jd.get("limits_m"))) / jd["ratio"])
                lims[jd["dof"]] = [max(lims[jd["dof"]][0], a), min(lims[jd["dof"]][1], b)]
    # prismatic DOFs closing toward their lower limit: the DOF becomes the negated value
    for name, d in dof_of.items():
        if kind_of.get(d) != "prismatic" or dofs[d]["name"] != name:
            continue
        side = close_toward.get(name)
        if side is None:
            side = "lower" if sum(slide_dirs.get(d, [0.0])) > 0 else "upper"
        if side == "lower":
            for ch in chains:
                for jd in ch["joints"]:
                    if jd["dof"] == d:
                        jd["ratio"] = -jd["ratio"]
            lims[d] = [-lims[d][1] + 0.0, -lims[d][0] + 0.0]  # (+ 0.0: no negative zero)
    for jn in close_toward:
        if jn not in dof_of or kind_of[dof_of[jn]] != "prismatic" or dofs[dof_of[jn]]["name"] != jn:
            raise ValueError(f"{path}: close_toward names {jn!r}, which is not a prismatic joint driving its own DOF")
    for d, (lo, hi) in zip(dofs, lims):
        if lo > hi:
            raise ValueError(f"{path}: DOF {d['name']!r}: its joints' limits do not overlap over the coupling")
        if "min_m" in d:
            d["min_m"], d["max_m"] = float(lo), float(hi)
        else:
            d["min_rad"], d["max_rad"] = float(lo), float(hi)
    palm = hands.link(roots[0], palm_parts, material)
    return hands.description(
        root.get("name") or path.stem, palm, chains, dofs, approach=approach, mu=mu, source=f"URDF {path}"
    )
