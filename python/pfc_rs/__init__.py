"""pfc_rs: fast, exact pose-error robustness of preplanned robot grasps.

Weisz & Allen (ICRA 2012) rank preplanned grasps by P(fc), the probability of a
force-closure grasp when the object is not quite where the planner thought. This package
computes the pieces of that analysis with a Rust core:

- :mod:`pfc_rs.quality` - GraspIt!-compatible contact wrenches and the exact epsilon
  (Ferrari-Canny) quality, force-closure tests, exact-cone (SOCP) variants;
- :mod:`pfc_rs.datasets` - a built-in, generated set of tool-like and household objects;
- :mod:`pfc_rs.graspdb` - the grasp database record (JSON / Parquet, schema version 1);
- :mod:`pfc_rs.graspit_io` - GraspIt! world files and CGDB records to and from it;
- :mod:`pfc_rs.hands` - hands as data: the ``pfc_rs.hand`` file format, building, saving, loading;
- :mod:`pfc_rs.graspit_models` - GraspIt!'s robot and object XML, Open Inventor / VRML geometry;
- :mod:`pfc_rs.urdf` - URDF hands with revolute fingers;
- :mod:`pfc_rs.grid` - pose-error grids, P(fc) per grasp, robustness radius, Parquet runs;
- :mod:`pfc_rs.ray_executor` - the same grids as tasks on a Ray cluster (``executor="ray"``).

Units: metres in the core; mm and degrees only where a name says so.
"""

from pfc_rs import ray_executor as _ray_executor  # noqa: F401 - registers executor="ray" (Ray itself loads on first use)
from pfc_rs._core import (
    CONE_EDGES,
    CONTACT_THRESHOLD_M,
    FC_DELTA,
    MU,
    __version__,
)
from pfc_rs.graspdb import Grasp
from pfc_rs.grid import ErrorModel, evaluate, evaluate_many, robustness_radius
from pfc_rs.quality import (
    Quality,
    conic_distance,
    contact_quality,
    contact_wrenches,
    epsilon,
    epsilon_batch,
    exact_cone_distance,
    exact_cone_fc,
    fc,
    fc_batch,
    grasp_quality,
    torque_scale,
)

__all__ = [
    "ErrorModel",
    "Grasp",
    "evaluate",
    "evaluate_many",
    "robustness_radius",
    "CONE_EDGES",
    "CONTACT_THRESHOLD_M",
    "FC_DELTA",
    "MU",
    "Quality",
    "__version__",
    "conic_distance",
    "contact_quality",
    "contact_wrenches",
    "epsilon",
    "epsilon_batch",
    "exact_cone_distance",
    "exact_cone_fc",
    "fc",
    "fc_batch",
    "grasp_quality",
    "torque_scale",
]
