import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.control import Controller
from inspectsdk.policy import OnnxPolicy, PolicyError, load_policy
from inspectsdk.scan import EnvConfig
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
    pol = load_policy("feedback")
    assert isinstance(pol, Controller) and pol.hold == 0.0 and str(pol) == "feedback"


def test_preview_is_the_feedback_controller_looking_ahead(small_part):
    """policy="preview": the controller with the lever pitch under a 5 mm preview, the
    median depth and the held advance; plan_passes takes its environment from it, as from a
    policy file's JSON."""
    from inspectsdk.control import PREVIEW_CONFIG, PREVIEW_HOLD, PREVIEW_M

    pol = load_policy("preview")
    assert isinstance(pol, Controller) and pol.uses_lever and str(pol) == "preview"
    assert pol.env_config == PREVIEW_CONFIG
    assert PREVIEW_CONFIG.preview_m == PREVIEW_M == 0.005
    assert PREVIEW_CONFIG.depth_statistic == "median"
    assert pol.hold == PREVIEW_HOLD == 0.3
    passes = [isk.centre_pass(small_part)]
    plan = isk.plan_passes(small_part, passes, policy="preview")
    cfg = EnvConfig(preview_m=0.005, depth_statistic="median")
    same = Controller(config=cfg, hold=0.3)
    again = isk.plan_passes(small_part, passes, policy=same, config=cfg)
    assert plan[0].status == "complete"
    np.testing.assert_array_equal(plan[0].T_part_sensor, again[0].T_part_sensor)
    plain = isk.plan_passes(small_part, passes, policy="feedback")
    assert not np.allclose(plan[0].pitch_rad[:200], plain[0].pitch_rad[:200])
    # a longer look ahead from the config; a config without one is an error naming it
    longer = load_policy("preview", config=EnvConfig(preview_m=0.008))
    assert longer.env_config.preview_m == 0.008
    with pytest.raises(PolicyError, match=r"'preview'.*preview_m > 0"):
        isk.plan_passes(small_part, passes, policy="preview", config=EnvConfig())


def _gap_part(gap_m: float = 0.004):
    """Two boxes with a gap across the pass: a few profiles over the gap see nothing."""
    import trimesh

    from inspectsdk.part import from_arrays

    boxes = []
    for sign in (-1, 1):
        b = trimesh.creation.box(extents=(0.1, 0.1, 0.05))
        b.apply_translation((sign * (0.05 + gap_m / 2), 0.0, -0.025))
        boxes.append(b)
    m = trimesh.util.concatenate(boxes)
    return from_arrays(m.vertices, m.faces, name="gap")


def test_blind_fallback_recovers_a_policy_that_is_lost_when_blind():
    part, sensor = _gap_part(), isk.SensorSpec()
    fb = Controller(sensor)

    def lost_when_blind(obs):  # the controller, but backs off from nothing when blind
        a = fb(obs)
        blind = (obs[:, 4] == 1.0) & (obs[:, 5] == 0.0)  # D at the far end, α = 0: no points
        a[blind] = [0.0, -1.0, 0.0]
        return a

    passes = [isk.centre_pass(part)]
    lost = isk.plan_passes(part, passes, sensor, policy=lost_when_blind, blind_fallback=False)
    assert lost[0].status == "blind" and lost[0].fallback_steps == 0
    saved = isk.plan_passes(part, passes, sensor, policy=lost_when_blind)
    assert saved[0].status == "complete"
    # 4 mm at the controller's 1.5·Δs_opt = 0.75 mm per blind step: about 6 steps
    assert 3 <= saved[0].fallback_steps <= 9
    # where the profile sees points, the policy acts: the fallback only fills the gap
    fb_plan = isk.plan_passes(part, passes, sensor, policy="feedback")
    np.testing.assert_array_equal(saved[0].T_part_sensor, fb_plan[0].T_part_sensor)
    assert fb_plan[0].fallback_steps == saved[0].fallback_steps
    fb_off = isk.plan_passes(part, passes, sensor, policy="feedback", blind_fallback=False)
    np.testing.assert_array_equal(fb_off[0].T_part_sensor, fb_plan[0].T_part_sensor)


def _constant_onnx(path, size: int, action=(0.5, 0.0, 0.0), env: EnvConfig | None = None):
    """An ONNX policy of input size ``size`` that always returns ``action``; with ``env``, a
    JSON beside it that records it as the run's environment."""
    import json

    import onnx
    from onnx import TensorProto, helper, numpy_helper

    graph = helper.make_graph(
        [helper.make_node("Gemm", ["obs", "W", "b"], ["action"], transB=1)],
        "g",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", size])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 3])],
        [
            numpy_helper.from_array(np.zeros((3, size), np.float32), "W"),
            numpy_helper.from_array(np.asarray(action, np.float32), "b"),
        ],
    )
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), path)
    if env is not None:
        path.with_suffix(".json").write_text(json.dumps({"train_config": {"env": env.to_dict()}}))
    return path


def test_a_policy_file_runs_in_the_environment_it_was_trained_in(tmp_path):
    """The planner builds the state a policy file's JSON records (here: with the preview),
    and refuses a config whose state has another size."""
    box = box_part()
    passes = [isk.centre_pass(box)]
    preview = EnvConfig(preview_m=0.005)
    path = _constant_onnx(tmp_path / "nine.onnx", 9, env=preview)
    assert OnnxPolicy(path).env_config == preview
    seen = []
    fn = OnnxPolicy(path)

    def spy(obs):
        seen.append(obs.shape[1])
        return fn(obs)

    spy.env_config = preview  # type: ignore[attr-defined]
    plan = isk.plan_passes(box, passes, policy=str(path))
    assert plan[0].status == "complete"
    isk.plan_passes(box, passes, policy=spy)
    assert set(seen) == {9}
    with pytest.raises(PolicyError, match=r"trained with 9 state entries.*config gives 7"):
        isk.plan_passes(box, passes, policy=str(path), config=EnvConfig())


def test_policy_file_sizes_against_the_state(tmp_path):
    bare = _constant_onnx(tmp_path / "bare.onnx", 9)  # no JSON: the config given decides
    with pytest.raises(PolicyError, match=r"size 9.*gives 7"):
        OnnxPolicy(bare)
    assert OnnxPolicy(bare, EnvConfig(preview_m=0.01)).env_config.preview_m == 0.01
    seven = _constant_onnx(tmp_path / "seven.onnx", 7, env=EnvConfig(preview_m=0.01))
    with pytest.raises(PolicyError, match=r"seven\.onnx.*size 7.*gives 9"):
        OnnxPolicy(seven)  # the file and its JSON disagree
    broken = _constant_onnx(tmp_path / "broken.onnx", 7)
    broken.with_suffix(".json").write_text('{"train_config": {"env": {"preview_m": -1}}}')
    with pytest.raises(PolicyError, match=r"broken\.json.*bad environment config"):
        OnnxPolicy(broken)
    broken.with_suffix(".json").write_text("{not json")
    with pytest.raises(PolicyError, match=r"broken\.json.*not valid JSON"):
        OnnxPolicy(broken)
