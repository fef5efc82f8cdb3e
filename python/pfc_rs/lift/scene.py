"""The MuJoCo scene of the lift test: table, object (convex decomposition) and the hand built
from :meth:`pfc_rs.pipeline.Hand.describe`, with the indices the controller needs.

Frames. The world is the object's frame turned so that its ``up`` is +z and shifted so the
table (the plane the object rests on, through its lowest collision vertex) is z = 0:
``world = W @ object``. Hand link frames are the core's DH frames; MuJoCo body ``j`` of a
chain sits at joint ``j`` (frame after the previous link's DH transform and joint ``j``'s
theta offset), its hinge is its z axis, and its qpos is the core's joint value (radians,
the DH offset excluded), so ``Hand.fk(joints=q)`` and MuJoCo's body poses agree.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import os
from pathlib import Path

import numpy as np

from pfc_rs.lift.options import LiftOptions

#: Geom kinds besides hand link indices (>= 0).
OBJECT, TABLE = -1, -2


def cache_dir(path=None) -> Path:
    """Where CoACD decompositions are cached: ``path``, else ``$PFC_RS_CACHE``, else
    ``$XDG_CACHE_HOME/pfc_rs`` (``~/.cache/pfc_rs``)."""
    if path is not None:
        return Path(path)
    if os.environ.get("PFC_RS_CACHE"):
        return Path(os.environ["PFC_RS_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pfc_rs"


def mesh_digest(vertices, faces) -> str:
    """SHA-256 of a mesh's content (float64 vertices, int64 faces, C order)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def decompose(mesh, options: LiftOptions | None = None, cache: str | os.PathLike | None = None) -> list[np.ndarray]:
    """Convex parts of a watertight mesh (metres): a list of (k, 3) vertex arrays, each the
    vertices of one convex hull. A convex mesh is its own single part; any other goes through
    CoACD (``coacd_threshold``, at most ``coacd_max_hulls`` hulls, seed 0), cached in
    ``cache_dir(cache)/coacd/<sha256>.npz`` keyed by the mesh content, the settings and the
    CoACD version, so each mesh is decomposed once per machine."""
    o = options or LiftOptions()
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    if mesh.is_convex:
        return [v.copy()]
    try:
        version = importlib.metadata.version("coacd")
    except importlib.metadata.PackageNotFoundError:
        raise ImportError('the lift test needs CoACD for non-convex objects: pip install "pfc_rs[lift]"') from None
    key = hashlib.sha256(
        json.dumps(
            {
                "mesh": mesh_digest(v, f),
                "threshold": o.coacd_threshold,
                "max_hulls": o.coacd_max_hulls,
                "coacd": version,
            }
        ).encode()
    ).hexdigest()
    path = cache_dir(cache) / "coacd" / f"{key}.npz"
    if path.exists():
        try:
            with np.load(path) as z:
                return [z[f"part{i}"] for i in range(int(z["n"]))]
        except (OSError, KeyError, ValueError):
            pass  # a damaged cache entry: decompose again
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(v, f), threshold=o.coacd_threshold, max_convex_hull=o.coacd_max_hulls, seed=0)
    out = [np.asarray(p[0], dtype=np.float64) for p in parts if len(p[0]) >= 4]
    if not out:
        raise ValueError("CoACD returned no convex part for the mesh")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
    np.savez(tmp, n=len(out), **{f"part{i}": p for i, p in enumerate(out)})
    os.replace(tmp, path)
    return out


# ---------------------------------------------------------------------------
# small geometry


def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def _dh_after(j: dict) -> np.ndarray:
    """Tz(d) Tx(a) Rx(alpha): the part of a DH transform after the joint's rotation."""
    c, s = np.cos(j["alpha"]), np.sin(j["alpha"])
    m = np.eye(4)
    m[1:3, 1:3] = [[c, -s], [s, c]]
    m[0, 3], m[2, 3] = j["a"], j["d"]
    return m


def _apply(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return v @ m[:3, :3].T + m[:3, 3]


def _quat(m: np.ndarray) -> list[float]:
    from pfc_rs.pipeline import quaternion_wxyz

    return quaternion_wxyz(m[:3, :3])


def _f(a) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(a, dtype=np.float64).reshape(-1))


def up_to_z(up) -> np.ndarray:
    """The smallest rotation (3x3) taking ``up`` onto +z."""
    u = np.asarray(up, dtype=np.float64).reshape(3)
    u = u / np.linalg.norm(u)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(u, z), float(u @ z)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1 + c)


def _mass_properties(parts: list[np.ndarray], mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass and inertia tensor (about it) of the union of convex parts (overlaps
    counted twice: fine for hand links), uniform density scaled to ``mass``."""
    import trimesh

    hulls = [trimesh.convex.convex_hull(p) for p in parts]
    vol = np.array([h.volume for h in hulls])
    ms = mass * vol / vol.sum()
    com = sum(m * h.center_mass for m, h in zip(ms, hulls)) / mass
    inertia = np.zeros((3, 3))
    for m, h, vi in zip(ms, hulls, vol):
        d = h.center_mass - com
        inertia += h.moment_inertia * (m / vi) + m * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia


def _inertial(com, inertia, mass) -> str:
    i = inertia
    return (
        f'<inertial pos="{_f(com)}" mass="{mass!r}" '
        f'fullinertia="{_f([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])}"/>'
    )


# ---------------------------------------------------------------------------
# the scene


@dataclasses.dataclass
class Scene:
    """A compiled scene and what the controller needs to drive it (see module doc)."""

    model: object
    data: object
    options: LiftOptions
    hand_desc: dict
    world_from_object: np.ndarray  # W, 4x4
    object_parts: list  # convex parts, object frame
    object_mass_kg: float
    object_com: np.ndarray  # object frame
    geom_kind: np.ndarray  # per geom: hand link index, OBJECT or TABLE
    palm_body: int
    object_body: int
    mocap: int
    palm_qpos: int  # qpos address of the hand's free joint
    object_qpos: int
    joint_qpos: np.ndarray  # per global hand joint
    joint_dof: np.ndarray  # per global hand joint: its velocity address
    actuator: np.ndarray  # per global hand joint: its servo
    chains: list  # per chain: dict(joints=[global], links=[global], ratio, dof, limits, breakaway, closes)
    link_body: np.ndarray  # per global link: MuJoCo body id
    xml: str = dataclasses.field(repr=False, default="")

    @property
    def n_joints(self) -> int:
        return len(self.joint_qpos)


def hand_xml(desc: dict, o: LiftOptions) -> tuple[str, str, list, list]:
    """The hand's <asset> meshes and <body> tree, the joints' (name, torque, limits) and
    link body names, from a ``Hand.describe()`` dict."""
    assets, joints = [], []
    m_palm, m_knuckle, m_prox, m_dist = o.link_mass_kg

    def link_body(name, index, parts_link, to_body, mass):
        vs = [_apply(to_body, np.asarray(v, dtype=np.float64)) for v, _ in parts_link]
        geoms = []
        for k, v in enumerate(vs):
            assets.append(f'<mesh name="hand_l{index}_p{k}" vertex="{_f(v)}"/>')
            geoms.append(f'<geom class="hand" name="hand_l{index}_p{k}" mesh="hand_l{index}_p{k}"/>')
        inertial = (
            _inertial(*_mass_properties(vs, mass), mass)
            if vs
            else f'<inertial pos="0 0 0" mass="{mass!r}" diaginertia="1e-5 1e-5 1e-5"/>'
        )
        return inertial + "".join(geoms)

    palm = desc["palm"]
    body = [
        '<body name="palm" gravcomp="1"><freejoint name="hand_root"/>',
        link_body("palm", 0, palm["parts"], np.eye(4), m_palm),
    ]
    closers = {i for i, d in enumerate(desc["dofs"]) if d["closes"]}
    for ch in desc["chains"]:
        prev_after = np.asarray(ch["base"], dtype=np.float64)
        opened = 0
        for j, ln in zip(ch["joints"], ch["links"]):
            rel = prev_after @ _rz(j["theta_offset"])
            if j["dof"] not in closers:
                torque, mass = o.spread_torque_nm, m_knuckle
            elif j["breakaway"]:
                torque, mass = o.distal_stall_torque_nm, m_dist
            else:
                torque, mass = o.proximal_stall_torque_nm, m_prox
            joints.append((f"hand_j{j['index']}", torque, (j["min"], j["max"])))
            body.append(
                f'<body name="hand_b{ln["index"]}" pos="{_f(rel[:3, 3])}" quat="{_f(_quat(rel))}" gravcomp="1">'
                f'<joint name="hand_j{j["index"]}" type="hinge" axis="0 0 1" range="{_f([j["min"], j["max"]])}" '
                f'armature="{o.joint_armature!r}" damping="{o.joint_damping!r}"/>'
            )
            body.append(link_body(ln["name"], ln["index"], ln["parts"], _dh_after(j), mass))
            prev_after = _dh_after(j)
            opened += 1
        body.append("</body>" * opened)
    body.append("</body>")
    return "".join(assets), "".join(body), joints, desc


def scene_xml(desc: dict, object_parts: list, mass: float, com, inertia, o: LiftOptions) -> str:
    """The whole MJCF document (object frame = world here; poses are set per trial)."""
    hand_assets, hand_body, joints, _ = hand_xml(desc, o)
    obj_assets = "".join(f'<mesh name="object_p{k}" vertex="{_f(p)}"/>' for k, p in enumerate(object_parts))
    obj_geoms = "".join(
        f'<geom class="object" name="object_p{k}" mesh="object_p{k}"/>' for k in range(len(object_parts))
    )
    acts = "".join(
        f'<position name="act_{n[len("hand_") :]}" joint="{n}" kp="{t / o.servo_lag_rad!r}" ctrlrange="{_f(lim)}" '
        f'forcerange="{_f([-t, t])}"/>'
        for n, t, lim in joints
    )
    sr, wr = _f(o.contact_solref), _f(o.weld_solref)
    return f"""<mujoco model="pfc_rs lift">
<compiler angle="radian" autolimits="true"/>
<option timestep="{o.timestep_s!r}" cone="elliptic" impratio="{o.impratio!r}" solver="Newton" iterations="{o.solver_iterations}"
 tolerance="{o.solver_tolerance!r}" integrator="implicitfast" gravity="0 0 -9.81"><flag energy="enable"/></option>
<visual><global offwidth="960" offheight="720"/><quality shadowsize="2048"/></visual>
<default>
 <default class="hand"><geom type="mesh" contype="2" conaffinity="1" condim="3" friction="{o.mu!r} 0.005 0.0001"
  solref="{sr}" rgba="0.35 0.37 0.42 1"/></default>
 <default class="object"><geom type="mesh" contype="1" conaffinity="3" condim="3" friction="{o.mu!r} 0.005 0.0001"
  solref="{sr}" rgba="0.85 0.55 0.2 1"/></default>
</default>
<asset>{hand_assets}{obj_assets}
 <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.7 0.68" width="256" height="256"/>
 <material name="table" texture="grid" texrepeat="8 8"/></asset>
<worldbody>
 <light pos="0.3 -0.5 1.2" dir="-0.25 0.4 -1" diffuse="0.8 0.8 0.8"/>
 <light pos="-0.5 0.4 1.0" dir="0.4 -0.3 -1" diffuse="0.35 0.35 0.35"/>
 <camera name="side" pos="0.55 -0.55 0.35" xyaxes="0.707 0.707 0 -0.2 0.2 0.96"/>
 <geom name="table" type="plane" size="1 1 0.05" contype="1" conaffinity="3" condim="3" priority="1"
  friction="{o.table_mu!r} 0.005 0.0001" solref="{sr}" material="table"/>
 <body name="object"><freejoint name="object_root"/>{_inertial(com, inertia, mass)}{obj_geoms}</body>
 <body name="hand_target" mocap="true"/>
 {hand_body}
</worldbody>
<equality><weld name="hand_weld" body1="palm" body2="hand_target" relpose="0 0 0 1 0 0 0" solref="{wr}"/></equality>
<actuator>{acts}</actuator>
</mujoco>"""


def build_scene(
    hand, obj, options: LiftOptions | None = None, *, cache=None, hull_only: bool = False, parts: list | None = None
) -> Scene:
    """The scene for ``hand`` (a :class:`pfc_rs.pipeline.Hand`) and ``obj`` (a
    :class:`pfc_rs.pipeline.GraspObject`: its repaired, watertight mesh in metres, resting on
    the table with its ``up`` axis), the same pair the kinematic pipeline simulates.

    Mass: ``options.mass_kg``, else ``density_kg_m3`` x the mesh volume; centre of mass and
    inertia from the mesh. ``hull_only``: the object's convex hull as its one collision part
    (no CoACD; the table height is the same): enough for checks of the hand against the
    table. ``parts``: the object's convex parts as :func:`decompose` gives them (computed
    elsewhere, e.g. on a Ray driver, so every node simulates the same geometry). Raises
    ValueError for a mesh that is not a closed volume."""
    import mujoco

    o = options or LiftOptions()
    mesh, up = obj.loaded.mesh, obj.up
    if not mesh.is_volume:
        raise ValueError(
            "the lift test needs a watertight mesh with positive volume (its mass and inertia come from it)"
        )
    if parts is not None:
        parts = [np.asarray(p, dtype=np.float64) for p in parts]
    elif hull_only:
        parts = [np.asarray(mesh.convex_hull.vertices, dtype=np.float64)]
    else:
        parts = decompose(mesh, o, cache)
    r = up_to_z(up)
    low = min(float((p @ r.T)[:, 2].min()) for p in parts)
    w = np.eye(4)
    w[:3, :3] = r
    w[2, 3] = -low
    mp = mesh.mass_properties  # density 1
    mass = float(o.mass_kg) if o.mass_kg is not None else o.density_kg_m3 * float(mp["volume"])
    inertia = np.asarray(mp["inertia"]) * mass / float(mp["mass"])
    desc = hand.describe()
    xml = scene_xml(desc, parts, mass, mp["center_mass"], inertia, o)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)

    def jid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def bid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    n_links = 1 + sum(len(c["links"]) for c in desc["chains"])
    link_body = np.array([bid("palm")] + [bid(f"hand_b{i}") for i in range(1, n_links)])
    body_link = {int(b): i for i, b in enumerate(link_body)}
    kind = np.full(model.ngeom, TABLE, dtype=np.int64)
    obj_body = bid("object")
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b == obj_body:
            kind[g] = OBJECT
        elif b in body_link:
            kind[g] = body_link[b]
    n_joints = sum(len(c["joints"]) for c in desc["chains"])
    jq = np.array([model.jnt_qposadr[jid(f"hand_j{i}")] for i in range(n_joints)])
    jd = np.array([model.jnt_dofadr[jid(f"hand_j{i}")] for i in range(n_joints)])
    act = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"act_j{i}") for i in range(n_joints)])
    closers = {i for i, d in enumerate(desc["dofs"]) if d["closes"]}
    chains = []
    for ch in desc["chains"]:
        js = ch["joints"]
        chains.append(
            {
                "name": ch["name"],
                "joints": [j["index"] for j in js],
                "links": [ln["index"] for ln in ch["links"]],
                "dof": [j["dof"] for j in js],
                "ratio": [j["ratio"] for j in js],
                "limits": [(j["min"], j["max"]) for j in js],
                "breakaway": [bool(j["breakaway"]) for j in js],
                "closes": [j["dof"] in closers for j in js],
            }
        )
    return Scene(
        model=model,
        data=data,
        options=o,
        hand_desc=desc,
        world_from_object=w,
        object_parts=parts,
        object_mass_kg=mass,
        object_com=np.asarray(mp["center_mass"], dtype=np.float64),
        geom_kind=kind,
        palm_body=bid("palm"),
        object_body=obj_body,
        mocap=int(model.body_mocapid[bid("hand_target")]),
        palm_qpos=int(model.jnt_qposadr[jid("hand_root")]),
        object_qpos=int(model.jnt_qposadr[jid("object_root")]),
        joint_qpos=jq,
        joint_dof=jd,
        actuator=act,
        chains=chains,
        link_body=link_body,
        xml=xml,
    )
