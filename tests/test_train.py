"""Training smoke runs: PPO improves on a flat surface; ONNX export matches torch."""

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.env import EnvConfig, ProfilometerEnv
from inspectsdk.policy import OnnxPolicy, SB3Policy
from inspectsdk.testing import box_part


def test_short_ppo_run_improves_and_exports(tmp_path):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy

    from inspectsdk.train import export_onnx

    torch.manual_seed(0)
    part = box_part(size=(0.12, 0.3, 0.05))
    env = ProfilometerEnv(config=EnvConfig(noise=False, max_steps_factor=1.5), part=part)
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=512,
        batch_size=64,
        seed=0,
        device="cpu",
        policy_kwargs={"activation_fn": torch.nn.Tanh},
    )
    before, _ = evaluate_policy(model, env, n_eval_episodes=3, deterministic=True)
    model.learn(12_000)
    after, _ = evaluate_policy(model, env, n_eval_episodes=3, deterministic=True)
    assert after > before + 10, (before, after)

    path = tmp_path / "p.onnx"
    export_onnx(model, path)
    model.save(tmp_path / "p.zip")
    obs = np.random.default_rng(0).uniform(-1, 1, (256, 7)).astype(np.float32)
    torch_actions = SB3Policy(tmp_path / "p.zip")(obs)
    onnx_actions = OnnxPolicy(path)(obs)
    np.testing.assert_allclose(onnx_actions, torch_actions, atol=1e-5)
    # and both kinds plan through plan_passes
    for policy in (str(path), str(tmp_path / "p.zip")):
        plan = isk.plan_passes(part, [isk.centre_pass(part)], policy=policy)
        assert len(plan[0]) > 1


def test_shipped_default_policy_and_its_record():
    import json

    meta = json.loads(isk.policy.DEFAULT_POLICY.with_suffix(".json").read_text())
    # produced by the project's training command with the shipped config
    from dataclasses import asdict

    from inspectsdk.train import TrainConfig

    assert meta["train_config"] == json.loads(json.dumps(asdict(TrainConfig())))
    assert meta["sensor"] == asdict(isk.SensorSpec())
    assert set(meta["metrics"]) == {"training_piece", "pen_holder", "drone_body", "car_door"}
    part = isk.parts.pen_holder()
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="default")
    assert plan[0].status == "complete"
    m = isk.evaluate(part, plan, seed=0)
    # the same figure the training run measured and recorded
    assert m.distance_mae_mm == pytest.approx(
        meta["metrics"]["pen_holder"]["distance_mae_mm"], rel=1e-6
    )
