"""The laser line sensor simulator (docs/method.md §4)."""

from .profiles import Profiles, check_poses, simulate_profiles
from .raycaster import RayCaster, get_raycaster

__all__ = ["Profiles", "RayCaster", "check_poses", "get_raycaster", "simulate_profiles"]
