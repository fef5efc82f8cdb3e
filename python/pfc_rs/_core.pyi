"""Type stubs of the compiled extension (the binding layer over the Rust core)."""

from collections.abc import Sequence
from typing import Any
import numpy as np
from numpy.typing import NDArray

MU: float
CONE_EDGES: int
FC_DELTA: float
CONTACT_THRESHOLD_M: float
GRID_XY_HALF_RANGE_MM: float
GRID_XY_STEP_MM: float
GRID_THETA_HALF_RANGE_DEG: float
GRID_THETA_STEP_DEG: float
MAX_CONE_EDGES: int
MAX_POSES: int
ROTATION_TOLERANCE: float
__version__: str

def contact_wrenches(
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    mu: float,
    cone_edges: int,
    center: NDArray[np.float64],
    radius: float,
) -> NDArray[np.float64]: ...
def grasp_quality(wrenches: NDArray[np.float64]) -> dict: ...
def epsilon(wrenches: NDArray[np.float64]) -> float: ...
def force_closure(wrenches: NDArray[np.float64], delta: float) -> bool: ...
def epsilon_batch(sets: list[NDArray[np.float64]]) -> NDArray[np.float64]: ...
def force_closure_batch(sets: list[NDArray[np.float64]], delta: float) -> NDArray[np.bool_]: ...
def exact_cone_quality(
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    mu: float,
    center: NDArray[np.float64],
    radius: float,
    max_iterations: int,
) -> dict: ...
def conic_distance(wrenches: NDArray[np.float64]) -> dict: ...
def exact_cone_distance(
    points: NDArray[np.float64], normals: NDArray[np.float64], mu: float, center: NDArray[np.float64], radius: float
) -> dict: ...
def exact_cone_force_closure(
    points: NDArray[np.float64], normals: NDArray[np.float64], mu: float, center: NDArray[np.float64], radius: float
) -> dict: ...

class Hand:
    @staticmethod
    def barrett() -> "Hand": ...
    @staticmethod
    def from_dict(description: dict) -> "Hand": ...
    def to_dict(self) -> dict: ...
    link_materials: list[str | None]
    num_joints: int
    joints: list[tuple[int, float, bool, float, float]]
    dof_closes: list[bool]
    name: str
    dof_names: list[str]
    dof_limits: NDArray[np.float64]
    link_names: list[str]
    fingertips: list[int]
    approach: NDArray[np.float64]
    mu: float
    def joint_values(self, dofs: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def fk(
        self, dofs: NDArray[np.float64] | None = None, joints: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]: ...
    def hand_mesh(
        self,
        dofs: NDArray[np.float64] | None = None,
        palm_pose: NDArray[np.float64] | None = None,
        joints: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]: ...
    def link_meshes(
        self, joints: NDArray[np.float64], palm_pose: NDArray[np.float64] | None = None
    ) -> list[tuple[NDArray[np.float64], NDArray[np.int64]]]: ...
    def initial_posture(self, pregrasp_dofs: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def describe(self) -> dict[str, Any]: ...

class Object:
    def __init__(
        self,
        vertices: NDArray[np.float64],
        faces: NDArray[np.int64],
        merge_tolerance_m: float | None = None,
        cog: NDArray[np.float64] | None = None,
        max_radius_m: float | None = None,
    ) -> None: ...
    repair_report: dict
    cog: NDArray[np.float64]
    max_radius_m: float
    is_watertight: bool
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]

def simulate(
    hand: Hand,
    obj: Object,
    grasp: dict,
    perturbation: tuple[float, float, float] = (0.0, 0.0, 0.0),
    up: list[float] | None = None,
    center: list[float] | None = None,
    options: dict | None = None,
) -> dict: ...
def simulate_many(
    hand: Hand,
    obj: Object,
    grasp: dict,
    perturbations: NDArray[np.float64],
    up: list[float] | None = None,
    center: list[float] | None = None,
    options: dict | None = None,
) -> dict: ...
def simulate_grasps(
    hand: Hand, obj: Object, grasps: list[dict], options: dict | None = None, up: list[float] | None = None
) -> list[dict]: ...

# Eigengrasp planner (rust/bindings/src/planner.rs)
PLANNER_MAX_STEPS: int
PLANNER_FIRST_STEP: int
PLANNER_BEST_LIST_SIZE: int
PLANNER_UNIQUE_DISTANCE: float

def plan_eigengrasp(
    hand: Hand,
    obj: Object,
    max_steps: int,
    runs: int = 1,
    seed: int = 0,
    energy: str = "guided_potential_quality",
    options: dict | None = None,
    support_up: list[float] | None = None,
) -> dict: ...
def planner_energy(
    hand: Hand,
    obj: Object,
    palm_pose: NDArray[np.float64],
    dofs: NDArray[np.float64],
    support_up: list[float] | None = None,
) -> dict | None: ...
def virtual_contacts(hand: Hand) -> dict: ...
def support_plane_under(obj: Object, up: list[float]) -> tuple[list[float], float]: ...
def hand_clearance(
    hand: Hand, obj: Object, up: list[float], palm_pose: NDArray[np.float64], joints: NDArray[np.float64]
) -> float: ...

# pose-error grid (rust/bindings/src/grid.rs)
STATUS_NAMES: list[str]
GAUSSIAN_SIGMA_XY_MM: float
GAUSSIAN_SIGMA_THETA_DEG: float
ROBUSTNESS_BATCH: int

class GridScene:
    def __init__(
        self,
        vertices: NDArray[np.float64],
        triangles: NDArray[np.int64],
        hand: str | Hand | None = None,
        cog: Sequence[float] | None = None,
        max_radius_m: float | None = None,
    ) -> None: ...
    @staticmethod
    def from_object(object: Object, hand: str | Hand | None = None) -> GridScene: ...
    @property
    def hand_name(self) -> str: ...
    @property
    def max_radius_m(self) -> float: ...
    @property
    def n_triangles(self) -> int: ...
    @property
    def center_of_gravity(self) -> list[float]: ...
    @property
    def num_dofs(self) -> int: ...

def grid_evaluate(
    scene: GridScene,
    grasp: dict,
    error_model: dict,
    options: dict,
    threads: int | None = None,
    chunk: int = 2048,
    progress: object | None = None,
    pose_range: tuple[int, int] | None = None,
    detail: bool = False,
) -> tuple[dict[str, NDArray], dict]: ...
def grid_summarize(columns: dict[str, NDArray]) -> dict: ...
def grid_center(scene: GridScene, grasp: dict, options: dict) -> dict: ...
def friction_table() -> dict: ...

GRASPIT_CONTACT_THRESHOLD_M: float

def grid_robustness(
    scene: GridScene,
    grasp: dict,
    error_model: dict,
    options: dict,
    threads: int | None = None,
    batch: int | None = None,
    xy_scale_mm: float | None = None,
    theta_scale_deg: float | None = None,
) -> dict: ...
def grid_poses(error_model: dict) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
def grid_len(error_model: dict) -> int: ...
