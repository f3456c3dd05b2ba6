"""inspectsdk: plan robot inspection scans with laser line sensors (profilometers).

``import inspectsdk`` loads numpy, scipy and trimesh only; simulators, policies, robot plugins
and toppra load on first use, and the learning wing (:mod:`inspectsdk.rl`, the ``train``
extra) only when imported.
"""

from typing import Any

from . import parts
from ._version import __version__
from .errors import InspectError
from .metrics import Metrics, evaluate
from .part import Part, load_part
from .passes import Pass, boustrophedon, centre_pass, default_passes, raster_direction
from .plan import Plan, SensorTrajectory
from .planner import plan_passes
from .scan import EnvConfig
from .sensor import SensorSpec
from .simulate import Profiles, simulate_profiles

#: Public names whose modules load on first use: name -> module.
_LAZY = {
    "load_robot": "robot",
    "check_reach": "robot",
    "time_parameterize": "timing",
    "export": "export",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'inspectsdk' has no attribute {name!r}")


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
    "check_reach",
    "default_passes",
    "evaluate",
    "export",
    "load_part",
    "load_robot",
    "parts",
    "plan_passes",
    "raster_direction",
    "simulate_profiles",
    "time_parameterize",
]
