"""The grasping pipeline of Weisz & Allen (2012, Sec. II-A), simulated by the Rust core.

Phases: 1a initial pose far back along the approach with the fingers opened (Fig. 2),
1b approach to the pre-grasp pose stopping at contact, 2a interpolate the fingers to the
pre-grasp posture (each stops at contact), 2b keep approaching for non-fingertip grasps,
3 close with breakaway. Then contacts, wrenches and epsilon.

Frames and units: the palm pose of a grasp is given in the OBJECT frame, metres; DOFs in
radians (Barrett: spread, finger 1, finger 2, finger 3). A perturbation moves the object
by (dx_m, dy_m) in its support plane and turns it by dtheta_rad about ``up`` through the
planned contacts' centroid (the paper's error model).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pfc_rs import _core
from pfc_rs.graspdb import BARRETT, Grasp, hand_mismatch
from pfc_rs.objects import LoadedObject, prepare


def vector(x, name: str, n: int) -> list[float]:
    """``x`` as ``n`` floats; a ValueError naming ``name`` for any other shape."""
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    return [float(v) for v in a]


def rows3(x, name: str) -> np.ndarray:
    """``x`` as a contiguous (k, 3) float array (one row may be given as (3,))."""
    a = np.asarray(x, dtype=np.float64)
    if a.shape in ((3,), (0,)):
        a = a.reshape(-1, 3)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (k, 3), got {a.shape}")
    return np.ascontiguousarray(a)


def quaternion_wxyz(m: np.ndarray) -> list[float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method); a ValueError
    unless ``m`` is a rotation (orthonormal within ``_core.ROTATION_TOLERANCE``, det > 0)."""
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (3, 3) or not np.isfinite(m).all():
        raise ValueError(f"a rotation must be a finite 3x3 matrix, got shape {m.shape}")
    if np.abs(m.T @ m - np.eye(3)).max() > _core.ROTATION_TOLERANCE or np.linalg.det(m) <= 0:
        raise ValueError(f"the 3x3 block is not a rotation (within {_core.ROTATION_TOLERANCE:g})")
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.asarray(q) / np.linalg.norm(q)
    return [float(x) for x in q]


def pose_matrix(position, quaternion_wxyz) -> np.ndarray:
    """4x4 pose from a position (metres) and a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in np.asarray(quaternion_wxyz, dtype=np.float64).reshape(4))
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    m = np.eye(4)
    m[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    m[:3, 3] = np.asarray(position, dtype=np.float64).reshape(3)
    return m


class Hand:
    """A hand model (the Rust core's declarative description): :meth:`barrett`, or any
    description (:mod:`pfc_rs.hands`) with :meth:`from_description` / :meth:`load`."""

    def __init__(self, core, source: str | None = None):
        self._core = core
        self._source = source
        self._sha: str | None = None

    @classmethod
    def barrett(cls) -> Hand:
        """The built-in Barrett BH8-280 (4 DOFs, mu = 2.0)."""
        return cls(_core.Hand.barrett(), "pfc_rs built-in Barrett BH8-280 (rust/src/hand/barrett.rs)")

    @classmethod
    def from_description(cls, description: dict) -> Hand:
        """A hand from a description (the ``pfc_rs.hand`` format, see :mod:`pfc_rs.hands`);
        ValueError naming the field on any problem."""
        from pfc_rs import hands

        d = hands._normalise(description, "hand")
        return cls(_core.Hand.from_dict(d), d.get("source"))

    @classmethod
    def load(cls, path) -> Hand:
        """A hand from a file: ``pfc_rs.hand`` JSON, a GraspIt! robot XML, a URDF or an MJCF
        (see :func:`pfc_rs.hands.load_description`)."""
        from pfc_rs import hands

        return hands.load_hand(path)

    def save(self, path):
        """Write this hand as a ``pfc_rs.hand`` JSON file (reloads to the identical model)."""
        from pfc_rs import hands

        return hands.save_hand(self, path)

    def to_dict(self) -> dict:
        """The model's description (no file header)."""
        return self._core.to_dict()

    def description(self) -> dict:
        """The file content: header, model, ``source``."""
        from pfc_rs import hands

        d = {"format": hands.FORMAT, "version": hands.VERSION, **self._core.to_dict()}
        if self._source:
            d["source"] = self._source
        return d

    @property
    def sha256(self) -> str:
        """SHA-256 of the model (see :func:`pfc_rs.hands.hand_sha256`)."""
        if self._sha is None:
            from pfc_rs import hands

            self._sha = hands.hand_sha256(self)
        return self._sha

    @property
    def record_name(self) -> str:
        """The ``hand`` field grasp records store (``barrett_bh8_280`` for the built-in)."""
        from pfc_rs import hands

        return hands.BARRETT_RECORD_NAME if self.sha256 == hands._barrett_sha256() else self.name

    @property
    def link_materials(self) -> list:
        return self._core.link_materials

    @property
    def num_dofs(self) -> int:
        return len(self._core.dof_names)

    @property
    def name(self) -> str:
        return self._core.name

    @property
    def dof_names(self) -> list[str]:
        return self._core.dof_names

    @property
    def dof_limits(self) -> np.ndarray:
        """(n_dofs, 2) [min, max] in radians."""
        return self._core.dof_limits

    @property
    def link_names(self) -> list[str]:
        return self._core.link_names

    def fk(self, dofs=None, joints=None) -> np.ndarray:
        """(n_links, 4, 4) palm-frame link poses at DOF values (or explicit joint values)."""
        return self._core.fk(_opt1(dofs), _opt1(joints))

    def hand_mesh(self, dofs=None, palm_pose=None, joints=None):
        """The collision geometry at a configuration as a ``trimesh.Trimesh`` (metres)."""
        import trimesh

        pose = None if palm_pose is None else np.ascontiguousarray(palm_pose, dtype=np.float64)
        v, f = self._core.hand_mesh(_opt1(dofs), pose, _opt1(joints))
        return trimesh.Trimesh(v, f, process=False)

    def link_meshes(self, joints, palm_pose=None) -> list:
        """One ``trimesh.Trimesh`` per link (palm first) at explicit joint values."""
        import trimesh

        pose = None if palm_pose is None else np.ascontiguousarray(palm_pose, dtype=np.float64)
        return [trimesh.Trimesh(v, f, process=False) for v, f in self._core.link_meshes(_opt1(joints), pose)]

    def describe(self) -> dict:
        """The hand description as plain data (chains, DH joints with limits, coupling ratios
        and breakaway flags, DOFs, each link's convex parts as meshes in its link frame), so
        another simulator builds the same hand (see :mod:`pfc_rs.lift`); the keys are those
        of ``_core.Hand.describe``."""
        return self._core.describe()

    def initial_posture(self, pregrasp_dofs) -> np.ndarray:
        """Phase 1a's opened posture for given pre-grasp DOFs (paper Fig. 2)."""
        return self._core.initial_posture(np.ascontiguousarray(pregrasp_dofs, dtype=np.float64))

    def __repr__(self) -> str:
        return repr(self._core)


def _opt1(x):
    return None if x is None else np.ascontiguousarray(x, dtype=np.float64).reshape(-1)


class GraspObject:
    """An object ready for simulation: the repaired mesh, its BVH (built once in Rust and
    shared read-only by every thread) and its support-surface ``up`` axis."""

    def __init__(self, loaded: LoadedObject, material: str | None = None):
        self.loaded = loaded
        self.up = np.asarray(loaded.up, dtype=np.float64)
        #: GraspIt! material (from an object XML, or given): ``friction="materials"`` uses it.
        self.material = material or loaded.repairs.get("material")
        # The core computes GraspIt!'s CoG and radius itself unless they were given, so every
        # path (simulate, grid, planner) sees bit-identical torque scales.
        r = loaded.repairs
        cog = (
            np.ascontiguousarray(loaded.center_of_gravity, dtype=np.float64)
            if r.get("center_of_gravity_given")
            else None
        )
        radius = float(loaded.max_radius_m) if (r.get("max_radius_given") or r.get("center_of_gravity_given")) else None
        self._core = _core.Object(
            loaded.vertices, np.ascontiguousarray(loaded.faces, dtype=np.int64), cog=cog, max_radius_m=radius
        )

    @classmethod
    def from_mesh(cls, mesh, name: str = "object", **kw) -> GraspObject:
        """From a trimesh mesh (see :func:`pfc_rs.objects.prepare` for ``units``, ``up``, ...)."""
        return cls(prepare(mesh, name, **kw))

    @property
    def name(self) -> str:
        return self.loaded.name

    @property
    def mesh(self):
        return self.loaded.mesh

    @property
    def center_of_gravity(self) -> np.ndarray:
        return self._core.cog

    @property
    def max_radius_m(self) -> float:
        return self._core.max_radius_m

    def repair_report(self) -> dict:
        return self._core.repair_report


@dataclass
class SimResult:
    """One simulation's outcome (see the Rust `SimResult`). ``status`` is ``ok`` or the
    failure (``initial_pose_in_collision``, ``no_contact``, ``invalid_input``, ...);
    ``contacts`` holds ``points``/``normals`` (object frame, normals into the object),
    ``links`` and ``gaps_m``."""

    status: str
    epsilon: float
    force_closure: bool
    palm_pose: np.ndarray
    dofs: np.ndarray
    joints: np.ndarray
    fingers: list
    contacts: dict
    raw: dict = field(repr=False, default_factory=dict)

    @property
    def n_contacts(self) -> int:
        return len(self.contacts["points"])


def core_options(options: dict | None, obj) -> dict | None:
    """Simulation options for the core: ``friction="materials"`` becomes
    ``"materials:<the object's material>"`` (a ValueError when the object has none)."""
    if not options or options.get("friction") != "materials":
        return options
    mat = getattr(obj, "material", None)
    if mat is None:
        raise ValueError(
            "options: friction=\"materials\" needs the object's material (a GraspIt! object XML's "
            '<material>, or GraspObject(..., material=...)); or use friction="materials:<name>"'
        )
    return dict(options, friction=f"materials:{mat}")


def _grasp_core(hand: Hand, grasp: Grasp) -> dict:
    """The core's dict of ``grasp``, a :class:`pfc_rs.graspdb.Grasp` planned with ``hand``."""
    if not isinstance(grasp, Grasp):
        raise TypeError(
            f"grasp must be a pfc_rs.graspdb.Grasp (Grasp.from_pose(pose, dofs, hand=...), a planner's "
            f"or a database's record), got {type(grasp).__name__}"
        )
    why = hand_mismatch(grasp, hand)
    if why is not None:
        raise ValueError(why)
    return grasp.to_core()


def simulate(
    hand: Hand,
    obj: GraspObject,
    grasp: Grasp,
    perturbation=(0.0, 0.0, 0.0),
    *,
    center=None,
    options: dict | None = None,
) -> SimResult:
    """Run the grasping pipeline once.

    Parameters
    ----------
    perturbation : (dx_m, dy_m, dtheta_rad)
        Object pose error in the support plane (normal ``obj.up``), rotation about ``up``
        through ``center`` (default: planned contacts' centroid, else the CoG).
    options : dict, optional
        ``threshold_m`` (0.1 mm, at least 8 um and at most 1e100 m; GraspIt! qt5:
        ``hands.GRASPIT_CONTACT_THRESHOLD_M`` = 0.2 mm),
        ``mu`` (2.0), ``friction`` (``"hand"``: ``mu`` for every contact; ``"materials"``:
        GraspIt!'s table for each link's material and the object's), ``cone_edges`` (8),
        ``phase2b`` (``auto``/``always``/``never``), ``support_plane`` (False),
        ``compute_quality``, ``check_penetration``, ``timing``.
    """
    p = tuple(float(x) for x in perturbation)
    if len(p) != 3 or not np.isfinite(p).all():
        raise ValueError(f"perturbation must be 3 finite numbers (dx_m, dy_m, dtheta_rad), got {perturbation!r}")
    c = None if center is None else vector(center, "center", 3)
    r = _core.simulate(
        hand._core,
        obj._core,
        _grasp_core(hand, grasp),
        p,
        up=[float(u) for u in obj.up],
        center=c,
        options=core_options(options, obj),
    )
    return SimResult(
        r["status"],
        r["epsilon"],
        r["force_closure"],
        r["palm_pose"],
        r["dofs"],
        r["joints"],
        r["fingers"],
        r["contacts"],
        r,
    )


def simulate_many(
    hand: Hand, obj: GraspObject, grasp: Grasp, perturbations, *, center=None, options: dict | None = None
) -> dict:
    """Many perturbations ((n, 3): dx_m, dy_m, dtheta_rad) in parallel (rayon, GIL released).
    Returns arrays ``epsilon``, ``force_closure``, ``n_contacts`` and a list ``status``."""
    ps = rows3(perturbations, "perturbations")
    c = None if center is None else vector(center, "center", 3)
    return _core.simulate_many(
        hand._core,
        obj._core,
        _grasp_core(hand, grasp),
        ps,
        up=[float(u) for u in obj.up],
        center=c,
        options=core_options(options, obj),
    )


def look_at_pose(target, direction, roll_rad: float = 0.0, standoff_m: float = 0.0) -> np.ndarray:
    """The 4x4 palm pose looking at ``target`` (object frame, metres): ``direction`` points
    from the target toward the palm; the palm normal (+z, the approach) points back along
    ``-direction``. The palm sits ``standoff_m`` from the target, rolled by ``roll_rad``
    about the approach."""
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    d = d / np.linalg.norm(d)
    z = -d  # palm normal points from the palm toward the object
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    x, y = c * x + s * y, -s * x + c * y
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, y, z
    pose[:3, 3] = np.asarray(target, dtype=np.float64).reshape(3) + standoff_m * d
    return pose


def look_at_grasp(
    target,
    direction,
    roll_rad: float = 0.0,
    standoff_m: float = 0.0,
    dofs=(0.0, 0.0, 0.0, 0.0),
    grasp_id: str = "grasp",
    hand=BARRETT,
    **fields,
) -> Grasp:
    """A pre-grasp at :func:`look_at_pose`, as a grasp record of ``hand`` (a record name or a
    :class:`Hand`; other record fields by name)."""
    return Grasp.from_pose(
        look_at_pose(target, direction, roll_rad, standoff_m), dofs, grasp_id=grasp_id, hand=hand, **fields
    )
