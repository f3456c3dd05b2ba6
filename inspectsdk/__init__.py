"""inspectsdk: plan robot inspection scans with laser line sensors (profilometers).

``import inspectsdk`` loads numpy, scipy and trimesh only; simulators, policies, robot plugins,
toppra and matplotlib load on first use, and the learning wing (:mod:`inspectsdk.rl`, the
``train`` extra) only when imported.
"""

from . import parts
from ._version import __version__
from .collision import check_collisions
from .coverage import select_faces
from .coverage_passes import plan_coverage
from .errors import InspectError
from .export import export
from .merge import merge_passes
from .metrics import Metrics, evaluate
from .part import Part, load_part
from .passes import Pass, boustrophedon, centre_pass, default_passes, raster_direction
from .placement import find_placement, split_setups
from .plan import Plan, SensorTrajectory
from .planner import plan_passes
from .robot import check_reach, load_robot
from .robot_fit import fit_to_robot
from .scan import EnvConfig
from .sensor import SensorSpec
from .simulate import Profiles, simulate_profiles
from .timing import time_parameterize

__all__ = [
    "EnvConfig",
    "InspectError",
    "Metrics",
    "Part",
    "Pass",
    "Plan",
    "Profiles",
    "SensorSpec",
    "SensorTrajectory",
    "__version__",
    "boustrophedon",
    "centre_pass",
    "check_collisions",
    "check_reach",
    "default_passes",
    "evaluate",
    "export",
    "find_placement",
    "fit_to_robot",
    "load_part",
    "load_robot",
    "merge_passes",
    "parts",
    "plan_coverage",
    "plan_passes",
    "raster_direction",
    "select_faces",
    "simulate_profiles",
    "split_setups",
    "time_parameterize",
]
