import pytest

import inspectsdk as isk
from inspectsdk.testing import box_part

BACKENDS = ["embree", "pybullet"]


@pytest.fixture(scope="session")
def box():
    return box_part()


@pytest.fixture(scope="session")
def sensor():
    return isk.SensorSpec()


@pytest.fixture(params=BACKENDS)
def backend(request):
    return request.param
