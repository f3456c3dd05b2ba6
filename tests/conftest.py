import numpy as np
import pytest
import trimesh

import inspectsdk as isk
from inspectsdk.part import from_arrays

BACKENDS = ["embree", "pybullet"]


def box_part(size=(0.4, 0.3, 0.05), centre=(0.0, 0.0, -0.025), name="box"):
    """A box whose top face is the plane z = centre_z + size_z/2 (z = 0 by default)."""
    m = trimesh.creation.box(extents=size)
    m.apply_translation(centre)
    return from_arrays(m.vertices, m.faces, name=name)


def sensor_pose(position, pitch_rad=0.0, yaw_rad=0.0):
    """Sensor looking down (-Z), scanning along +X (rotated by yaw about Z), pitched about x_s."""
    R0 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # x_s=+Y, y_s=+X, z_s=-Z
    c, s = np.cos(pitch_rad), np.sin(pitch_rad)
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ R0 @ Rx
    T[:3, 3] = position
    return T


@pytest.fixture(scope="session")
def box():
    return box_part()


@pytest.fixture(scope="session")
def sensor():
    return isk.SensorSpec()


@pytest.fixture(params=BACKENDS)
def backend(request):
    return request.param
