import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.errors import PluginNotFoundError
from inspectsdk.passes import surface_heights

PAPER_MM = {
    "training_piece": (1050, 150, 50),
    "car_door": (1440, 1060, 190),
    "pen_holder": (150, 75, 75),
    "drone_body": (350, 95, 65),
}


@pytest.fixture(scope="module", params=sorted(PAPER_MM))
def built(request):
    return request.param, isk.parts.get(request.param)


def test_dimensions_watertight_deterministic(built):
    name, part = built
    assert isinstance(part, isk.Part) and part.name == name
    np.testing.assert_allclose(part.extents * 1e3, PAPER_MM[name], atol=0.5)
    assert part.bounds[0, 2] == pytest.approx(0.0, abs=1e-12)
    assert part.is_watertight and part.is_volume
    again = isk.parts.get(name)
    np.testing.assert_array_equal(again.vertices, part.vertices)


def centreline_slopes_deg(part, step=0.5e-3, y=0.0):
    x = np.arange(part.bounds[0, 0] + 1e-3, part.bounds[1, 0] - 1e-3, step)
    pts = np.stack([x, np.full_like(x, y), np.zeros_like(x)], 1)
    h = surface_heights(part, pts, np.array([0, 0, -1.0]))
    return x, h, np.degrees(np.arctan(np.gradient(h, x)))


def test_training_piece_features():
    x, h, slope = centreline_slopes_deg(isk.parts.training_piece())
    for angle in (20, 30, 45):  # ramps and chamfer, both ways for the ramps
        assert np.any(np.abs(np.abs(slope) - angle) < 0.5), angle
    assert np.any(np.abs(slope) < 0.1)  # flats
    curv = np.gradient(np.gradient(h, x), x)
    assert curv.min() < -1 / 0.2 and curv.max() > 1 / 0.2  # convex and concave arcs, R 150 mm


def test_drone_facets():
    x, _, slope = centreline_slopes_deg(isk.parts.drone_body())
    inner = slope[(x > -0.145) & (x < 0.15)]  # away from the rounded ends
    assert np.any(np.abs(inner - 27) < 0.5) and np.any(np.abs(inner + 20) < 0.5)


def test_door_character_line_bump_and_inclined_region():
    door = isk.parts.car_door()
    down = np.array([0, 0, -1.0])

    def h(x, y):
        return surface_heights(door, np.array([[x, y, 0.0]]), down)[0]

    # character line: a step of ~4 mm across y = 150 mm
    assert 3e-3 < h(0, 0.165) - h(0, 0.135) - (h(0, 0.135) - h(0, 0.105)) < 5e-3
    # the bump stands ~1.5 mm above the surface around it, in a region inclined > 20°
    ring = np.mean(
        [
            h(0.25 + 0.02 * np.cos(a), -0.42 + 0.02 * np.sin(a))
            for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ]
    )
    assert 1.0e-3 < h(0.25, -0.42) - ring < 2.0e-3
    slope = np.degrees(np.arctan((h(0.25, -0.40) - h(0.25, -0.44)) / 0.04))
    assert slope > 20


def test_pen_holder_hole():
    pen = isk.parts.pen_holder()
    down = np.array([0, 0, -1.0])
    top = surface_heights(pen, np.array([[0.0, 0.0, 0.0]]), down)[0]
    in_hole = surface_heights(pen, np.array([[0.025, 0.0, 0.0]]), down)[0]
    assert top == pytest.approx(0.075, abs=1e-3)
    assert in_hole < 0.01  # through the wall, down to the inner bottom of the cup


def test_straight_pass_suffers(built):
    name, part = built
    sensor = isk.SensorSpec(n_points=256)
    passes = isk.boustrophedon(part, sensor)[2:3] if name == "car_door" else [isk.centre_pass(part)]
    m = isk.evaluate(part, isk.plan_passes(part, passes, sensor, policy="straight"), noise=False)
    assert m.distance_mae_mm > 3.0
    assert m.orientation_mae_deg > 1.0


def test_unknown_part():
    with pytest.raises(PluginNotFoundError, match="Did you mean: car_door"):
        isk.parts.get("car-door")
