"""Errors cross process pools (the placement search's workers, the batch's tasks): each
pickles to an equal error, its message and fields kept."""

import pickle

import pytest

from inspectsdk.collision import CollisionError
from inspectsdk.errors import (
    EmptyMeshError,
    PassError,
    PluginNotFoundError,
    PoseError,
    SensorSpecError,
)
from inspectsdk.outputs import OutputError
from inspectsdk.placement import PlacementError


@pytest.mark.parametrize(
    "err",
    [
        PlacementError("plan", "has no poses to place"),
        CollisionError("ur5", "no link geometry"),
        EmptyMeshError("part.stl", "holds no faces"),
        OutputError("out/x", "is a file"),
        SensorSpecError("line_width_m", -1.0, "must be > 0"),
        PassError(3, "does not cross the part"),
        PoseError("T_start", "is not rigid"),
        PluginNotFoundError("inspectsdk.robots", "ur6", ["ur3e", "ur5"], hint="pip install x"),
    ],
)
def test_errors_pickle(err):
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err)
    assert str(back) == str(err)
    assert vars(back) == vars(err)
