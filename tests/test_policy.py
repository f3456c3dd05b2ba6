import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.policy import FeedbackPolicy, OnnxPolicy, PolicyError, load_policy
from inspectsdk.testing import box_part


@pytest.fixture(scope="module")
def small_part():
    return isk.parts.drone_body()


def test_feedback_policy_follows_the_drone(small_part):
    sensor = isk.SensorSpec()
    plan = isk.plan_passes(small_part, [isk.centre_pass(small_part)], sensor, policy="feedback")
    assert plan[0].status == "complete"
    m = isk.evaluate(small_part, plan, sensor, noise=False)
    straight = isk.evaluate(
        small_part,
        isk.plan_passes(small_part, [isk.centre_pass(small_part)], sensor, policy="straight"),
        noise=False,
    )
    assert m.distance_mae_mm < 0.5 * straight.distance_mae_mm
    assert m.orientation_mae_deg < 0.6 * straight.orientation_mae_deg


def test_callable_policy_and_all_passes_batched():
    box = box_part(size=(0.4, 0.3, 0.05))
    passes = isk.boustrophedon(box, overlap=0.0)
    calls = []

    def forward(obs):
        calls.append(len(obs))
        return np.tile([0.5, 0.0, 0.0], (len(obs), 1))

    plan = isk.plan_passes(box, passes, policy=forward)
    assert len(plan) == len(passes) == 3
    assert max(calls) == 3  # one policy call, one simulator call per step for all passes
    assert all(t.status == "complete" for t in plan)
    for t in plan:
        np.testing.assert_allclose(t.pitch_rad, 0.0)
        assert np.ptp(t.T_part_sensor[:, 2, 3]) == pytest.approx(0.0, abs=1e-12)


def test_nan_action_names_pass_and_step():
    box = box_part()
    passes = [isk.centre_pass(box)]
    n = {"k": 0}

    def broken(obs):
        n["k"] += 1
        a = np.tile([0.5, 0.0, 0.0], (len(obs), 1))
        if n["k"] == 6:
            a[0, 1] = np.nan
        return a

    with pytest.raises(PolicyError, match="NaN or inf on pass 0 at step 5"):
        isk.plan_passes(box, passes, policy=broken)


def test_wrong_action_shape():
    box = box_part()
    with pytest.raises(PolicyError, match=r"returned shape \(1, 2\)"):
        isk.plan_passes(box, [isk.centre_pass(box)], policy=lambda o: np.zeros((len(o), 2)))


def test_corrupt_onnx(tmp_path):
    path = tmp_path / "broken.onnx"
    path.write_bytes(b"this is not a protobuf")
    with pytest.raises(PolicyError, match=r"broken\.onnx.*not a valid ONNX model"):
        load_policy(str(path))


def test_onnx_with_wrong_observation_size(tmp_path):
    import onnx
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("Identity", ["obs"], ["action"])],
        "g",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", 5])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 5])],
    )
    path = tmp_path / "five.onnx"
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), path)
    with pytest.raises(PolicyError, match=r"expects observations of size 5.*gives 7"):
        OnnxPolicy(path)


def test_unknown_policy_name():
    with pytest.raises(PolicyError, match="unknown policy"):
        load_policy("bogus")


def test_feedback_is_the_loaded_feedback():
    assert isinstance(load_policy("feedback"), FeedbackPolicy)
