import importlib.util
import os

import pytest

import inspectsdk as isk
from inspectsdk.testing import box_part

BACKENDS = ["embree", "pybullet"]
#: The packages the CLI's defaults use (robot ur3e, pinocchio IK) and the PyBullet simulator.
ROBOT_PACKAGES = ("inspectsdk_ur3e", "inspectsdk_pinocchio")


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "needs(*packages): skip where one of these plugin packages is not installed"
    )


def pytest_runtest_setup(item):
    """A test marked ``needs("inspectsdk_ur3e", ...)`` is skipped, with the reason, where a
    plugin package it needs is not installed (the core suite runs without plugins).
    scripts/test installs them all and sets INSPECTSDK_TEST_ALL=1, under which a missing
    plugin fails the test instead."""
    for mark in item.iter_markers("needs"):
        _need(*mark.args)


def _need(*packages: str) -> None:
    missing = [m for m in packages if importlib.util.find_spec(m) is None]
    if missing:
        why = f"needs the plugin packages {', '.join(missing)} (scripts/test installs them)"
        if os.environ.get("INSPECTSDK_TEST_ALL") == "1":
            pytest.fail(why)
        pytest.skip(why)


@pytest.fixture(scope="session")
def box():
    return box_part()


@pytest.fixture(scope="session")
def sensor():
    return isk.SensorSpec()


@pytest.fixture(scope="session")
def trough():
    """A floor 80 mm wide between two walls 95 mm taller (closed boxes that touch): the
    housing, 100 mm across the line, has no room over the floor at the working distance,
    and has 10 mm higher."""
    from inspectsdk.testing import boxes_part

    floor = ((0.3, 0.1, 0.01), (0.0, 0.0, 0.005))
    walls = [((0.3, 0.01, 0.105), (0.0, y, 0.0525)) for y in (-0.045, 0.045)]
    with pytest.warns(UserWarning, match="bodies"):
        return boxes_part("trough", floor, *walls)


@pytest.fixture(params=BACKENDS)
def backend(request):
    if request.param == "pybullet":
        _need("inspectsdk_pybullet")
    return request.param
