"""The laser line sensor (profilometer) specification.

Defaults are the AT-C5-2040-CS-14-100 of docs/method.md §2. Sensor frame: origin at the laser
emitter, +z along the optical axis towards the part, +x along the laser line, +y = z × x, the
scan direction.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

from .errors import SensorSpecError


@dataclass(frozen=True)
class SensorSpec:
    """A laser line sensor: geometry, validity rules, noise and rate. SI units throughout.

    Attributes:
        n_points: Points (rays) per profile.
        working_distance_m: Optimal standoff W_d [m] from the emitter along +z.
        measuring_range_m: Depth of field W_r [m]; valid depths are W_d ± W_r/2.
        line_width_m: Laser-line length (field of view) at W_d [m].
        triangulation_angle_rad: Angle between laser plane and camera axis [rad].
        camera_side: Sign of the camera's y_s offset: the camera centre sits at
            (0, camera_side·W_d·tan(triangulation angle), 0) in the sensor frame.
        max_incidence_rad: A point is valid only if its incidence to the laser and to the
            camera is below this [rad].
        depth_noise_sigma_m: Gaussian depth noise, standard deviation [m].
        speckle_amplitude_m: Peak of the Perlin (fBm) speckle depth noise [m].
        speckle_correlation_m: Spatial correlation length of the speckle [m].
        speckle_octaves: fBm octaves.
        speckle_persistence: fBm amplitude ratio between octaves.
        max_profile_rate_hz: Highest profile (trigger) rate [Hz].
        profile_spacing_m: Desired profile spacing on the surface Δs_opt [m].
        housing_length_m, housing_width_m, housing_depth_m: The housing, as a box in the
            sensor frame [m]: its length along the laser line (x_s), its width across it (y_s,
            holding the laser window and the camera), and its depth behind the window (−z_s);
            the window face lies at z_s = 0. A conservative outline of the AT-C5 class
            (docs/method.md §2), for collision checking.
        housing_offset_m: The y_s of the box's centre [m] (towards the camera).
    """

    n_points: int = 2048
    working_distance_m: float = 0.100
    measuring_range_m: float = 0.060
    line_width_m: float = 0.100
    triangulation_angle_rad: float = math.radians(30.0)
    camera_side: int = -1
    max_incidence_rad: float = math.radians(75.0)
    depth_noise_sigma_m: float = 10e-6
    speckle_amplitude_m: float = 10e-6
    speckle_correlation_m: float = 0.3e-3
    speckle_octaves: int = 4
    speckle_persistence: float = 0.5
    max_profile_rate_hz: float = 500.0
    profile_spacing_m: float = 0.5e-3
    housing_length_m: float = 0.10
    housing_width_m: float = 0.14
    housing_depth_m: float = 0.05
    housing_offset_m: float = -0.02

    def __post_init__(self) -> None:
        # numbers of any numeric type (numpy's included) become Python ints and floats
        for f in fields(self):
            value = getattr(self, f.name)
            integral = f.type in ("int", int)
            kind = numbers.Integral if integral else numbers.Real
            if isinstance(value, bool) or not isinstance(value, kind):
                raise SensorSpecError(f.name, value, "an int" if integral else "a number")
            object.__setattr__(self, f.name, int(value) if integral else float(value))  # type: ignore[call-overload]

        def need(field: str, ok: bool, requirement: str) -> None:
            value = getattr(self, field)
            if isinstance(value, float) and not math.isfinite(value):
                raise SensorSpecError(field, value, "must be finite")
            if not ok:
                raise SensorSpecError(field, value, requirement)

        need("n_points", self.n_points >= 2, "an int >= 2")
        need("working_distance_m", self.working_distance_m > 0, "must be > 0")
        need("measuring_range_m", self.measuring_range_m > 0, "must be > 0")
        need(
            "measuring_range_m",
            self.measuring_range_m < 2 * self.working_distance_m,
            f"must be < 2·working_distance_m = {2 * self.working_distance_m} "
            "(the near end of the range would lie behind the emitter)",
        )
        need("line_width_m", self.line_width_m > 0, "must be > 0")
        need(
            "triangulation_angle_rad",
            0 < self.triangulation_angle_rad < math.pi / 2,
            "must lie in (0, π/2) rad — did you pass degrees?",
        )
        need("camera_side", self.camera_side in (-1, 1), "must be -1 or +1")
        need(
            "max_incidence_rad",
            0 < self.max_incidence_rad < math.pi / 2,
            "must lie in (0, π/2) rad — did you pass degrees?",
        )
        need("depth_noise_sigma_m", self.depth_noise_sigma_m >= 0, "must be >= 0")
        need("speckle_amplitude_m", self.speckle_amplitude_m >= 0, "must be >= 0")
        need("speckle_correlation_m", self.speckle_correlation_m > 0, "must be > 0")
        need(
            "speckle_octaves",
            self.speckle_octaves >= 1,
            "an int >= 1",
        )
        need("speckle_persistence", 0 < self.speckle_persistence <= 1, "must lie in (0, 1]")
        need("max_profile_rate_hz", self.max_profile_rate_hz > 0, "must be > 0")
        need("profile_spacing_m", self.profile_spacing_m > 0, "must be > 0")
        for name in ("housing_length_m", "housing_width_m", "housing_depth_m"):
            need(name, getattr(self, name) > 0, "must be > 0")
        need("housing_offset_m", True, "")

    @property
    def depth_min_m(self) -> float:
        """Near end of the depth of field [m]."""
        return self.working_distance_m - self.measuring_range_m / 2

    @property
    def depth_max_m(self) -> float:
        """Far end of the depth of field [m]."""
        return self.working_distance_m + self.measuring_range_m / 2

    @property
    def fan_half_angle_rad(self) -> float:
        """Half the laser fan angle [rad]."""
        return math.atan2(self.line_width_m / 2, self.working_distance_m)

    @property
    def housing_box(self) -> tuple[tuple[float, float, float], np.ndarray]:
        """The housing as ((x, y, z) size [m], (4, 4) pose of the box's centre in the sensor
        frame)."""
        T = np.eye(4)
        T[1, 3], T[2, 3] = self.housing_offset_m, -self.housing_depth_m / 2
        return (self.housing_length_m, self.housing_width_m, self.housing_depth_m), T

    @cached_property
    def housing_corners(self) -> np.ndarray:
        """(8, 3) the corners of :attr:`housing_box` in the sensor frame [m] (read-only)."""
        size, T = self.housing_box
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        corners = 0.5 * signs * np.asarray(size) + T[:3, 3]
        corners.setflags(write=False)
        return corners

    @cached_property
    def camera_position_sensor(self) -> np.ndarray:
        """(3,) float: camera centre in the sensor frame [m]."""
        y = self.camera_side * self.working_distance_m * math.tan(self.triangulation_angle_rad)
        return np.array([0.0, y, 0.0])

    @cached_property
    def ray_directions_sensor(self) -> np.ndarray:
        """(n_points, 3) float: unit ray directions in the sensor frame.

        The rays fan in the x–z plane, evenly spaced along the line at W_d.
        """
        x = np.linspace(-self.line_width_m / 2, self.line_width_m / 2, self.n_points)
        d = np.stack([x, np.zeros_like(x), np.full_like(x, self.working_distance_m)], axis=1)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        d.setflags(write=False)
        return d
