import pytest

from inspectsdk import _plugins
from inspectsdk.simulate.embree import EmbreeCaster
from inspectsdk.testing import check_raycaster


def test_embree_passes_the_contract():
    check_raycaster(EmbreeCaster)


@pytest.mark.parametrize("name", _plugins.available("inspectsdk.simulators"))
def test_every_registered_simulator_passes_the_contract(name):
    check_raycaster(_plugins.load("inspectsdk.simulators", name))


def test_embree_registers_through_the_entry_point():
    assert _plugins.load("inspectsdk.simulators", "embree") is EmbreeCaster
