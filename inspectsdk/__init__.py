"""inspectsdk: plan robot inspection scans with laser line sensors (profilometers).

``import inspectsdk`` loads numpy and trimesh only; simulators, policies and robot plugins load
on first use.
"""

from . import parts
from ._version import __version__
from .env import EnvConfig, ProfilometerEnv, register
from .errors import InspectError
from .metrics import Metrics, evaluate
from .part import Part, load_part
from .passes import Pass, boustrophedon, centre_pass, default_passes, raster_direction
from .planner import Plan, SensorTrajectory, plan_passes
from .sensor import SensorSpec
from .simulate import Profiles, simulate_profiles

register()

__all__ = [
    "EnvConfig",
    "InspectError",
    "Metrics",
    "Part",
    "Pass",
    "Plan",
    "Profiles",
    "ProfilometerEnv",
    "SensorSpec",
    "SensorTrajectory",
    "__version__",
    "boustrophedon",
    "centre_pass",
    "default_passes",
    "evaluate",
    "load_part",
    "parts",
    "plan_passes",
    "raster_direction",
    "simulate_profiles",
]
