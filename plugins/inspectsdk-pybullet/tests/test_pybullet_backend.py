import numpy as np
import pybullet
from inspectsdk_pybullet import MAX_RAYS_PER_CALL, PyBulletCaster

import inspectsdk as isk
from inspectsdk import _plugins
from inspectsdk.testing import box_part, check_raycaster, sensor_pose


def test_contract():
    check_raycaster(PyBulletCaster)


def test_registered_by_name():
    assert _plugins.load("inspectsdk.simulators", "pybullet") is PyBulletCaster


def test_pybullet_drops_the_last_ray_of_a_full_batch():
    # why MAX_RAYS_PER_CALL is 16383: if this starts failing, PyBullet fixed it
    c = pybullet.connect(pybullet.DIRECT)
    try:
        shape = pybullet.createCollisionShape(
            pybullet.GEOM_BOX, halfExtents=[1, 1, 1], physicsClientId=c
        )
        pybullet.createMultiBody(0, shape, physicsClientId=c)
        res = pybullet.rayTestBatch([[0, 0, 5]] * 16384, [[0, 0, -5]] * 16384, physicsClientId=c)
        assert len(res) == 16383 == MAX_RAYS_PER_CALL
    finally:
        pybullet.disconnect(c)


def test_batches_beyond_the_call_limit():
    part = box_part()
    T = np.stack([sensor_pose([x, 0.0, 0.1]) for x in np.linspace(-0.1, 0.1, 10)])
    prof = isk.simulate_profiles(part, T, isk.SensorSpec(), backend="pybullet")  # 20480 rays
    assert prof.valid.all()
    np.testing.assert_allclose(prof.depth, 0.1, atol=1e-9)


def test_large_mesh_is_split_into_shapes():
    door = isk.parts.car_door()  # > 300k faces: more than one PyBullet shape
    caster = PyBulletCaster(door)
    o = np.array([[0.0, 0.0, 0.5], [0.6, 0.4, 0.5]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    t_b, _, _ = caster.first_hit(o, d)
    t_e, _, _ = isk.simulate.get_raycaster(door).first_hit(o, d)
    np.testing.assert_allclose(t_b, t_e, atol=1e-6)


def test_the_training_env_and_its_selection_scan_with_pybullet():
    """An episode of the training environment, and the selection's scores, with the
    PyBullet caster: the same steps as with Embree, to float32's precision."""
    from inspectsdk.rl import ProfilometerEnv
    from inspectsdk.rl.selection import validation_metrics, validation_reward

    part = isk.parts.training_piece()
    sensor = isk.SensorSpec(n_points=64)
    runs = {}
    for backend in ("embree", "pybullet"):
        env = ProfilometerEnv(sensor, part=part, backend=backend)
        obs, _ = env.reset(seed=3)
        trace = [obs]
        for _ in range(40):
            obs, *_ = env.step(env.base(obs[None])[0])
            trace.append(obs)
        assert env._scan._caster.name == backend
        runs[backend] = np.array(trace)
    np.testing.assert_allclose(runs["pybullet"], runs["embree"], atol=1e-4)
    policy = isk.control.feedback(sensor)
    cfg = isk.EnvConfig()
    reward = {b: validation_reward(policy, [part], sensor, cfg, backend=b) for b in runs}
    assert abs(reward["pybullet"]["reward_per_step"] - reward["embree"]["reward_per_step"]) < 1e-3
    m = validation_metrics("feedback", [part], sensor, cfg, backend="pybullet")
    assert m["complete"] == 1.0 and m["distance_mae_mm"] < 0.5
