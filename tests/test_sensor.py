import math

import numpy as np
import pytest

from inspectsdk import SensorSpec
from inspectsdk.errors import SensorSpecError


def test_defaults_follow_method():
    s = SensorSpec()
    assert s.n_points == 2048
    assert s.depth_min_m == pytest.approx(0.070)
    assert s.depth_max_m == pytest.approx(0.130)
    assert math.degrees(2 * s.fan_half_angle_rad) == pytest.approx(53.13, abs=0.01)
    # the camera sits behind the laser plane and looks at the standoff point at 30°
    cam = s.camera_position_sensor
    standoff = np.array([0, 0, s.working_distance_m])
    v = standoff - cam
    assert math.degrees(math.atan2(abs(v[1]), v[2])) == pytest.approx(30.0)
    d = s.ray_directions_sensor
    assert d.shape == (2048, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    # the line is line_width wide at W_d
    x_at_wd = d[:, 0] / d[:, 2] * s.working_distance_m
    assert x_at_wd[-1] - x_at_wd[0] == pytest.approx(0.100)


def test_frozen():
    with pytest.raises(AttributeError):
        SensorSpec().n_points = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "field", "words"),
    [
        ({"measuring_range_m": 0.0}, "measuring_range_m", "> 0"),
        ({"measuring_range_m": -0.01}, "measuring_range_m", "> 0"),
        ({"measuring_range_m": 0.3}, "measuring_range_m", "behind the emitter"),
        ({"n_points": 1}, "n_points", ">= 2"),
        ({"n_points": 20.5}, "n_points", "int"),
        ({"triangulation_angle_rad": 30.0}, "triangulation_angle_rad", "degrees"),
        ({"max_incidence_rad": 75.0}, "max_incidence_rad", "degrees"),
        ({"working_distance_m": float("nan")}, "working_distance_m", "finite"),
        ({"camera_side": 0}, "camera_side", "-1 or +1"),
        ({"depth_noise_sigma_m": -1e-6}, "depth_noise_sigma_m", ">= 0"),
    ],
)
def test_invalid_spec_names_field(kwargs, field, words):
    with pytest.raises(SensorSpecError) as info:
        SensorSpec(**kwargs)
    assert info.value.field == field
    assert field in str(info.value) and words in str(info.value)


def test_numpy_numbers_are_accepted_and_other_types_refused():
    s = SensorSpec(n_points=np.int64(512), working_distance_m=np.float32(0.1))
    assert s.n_points == 512 and type(s.n_points) is int
    assert type(s.working_distance_m) is float
    for field, value, need in [
        ("n_points", 512.0, "an int"),
        ("n_points", True, "an int"),
        ("working_distance_m", "0.1", "a number"),
        ("line_width_m", None, "a number"),
    ]:
        with pytest.raises(SensorSpecError, match=f"SensorSpec.{field} = .* is invalid: {need}"):
            SensorSpec(**{field: value})
