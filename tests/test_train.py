"""Training smoke runs (marked slow): PPO improves on a flat surface; the ONNX export matches
torch; the selection and the shipped policy's record."""

import json

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk.control import Controller
from inspectsdk.policy import OnnxPolicy
from inspectsdk.rl import ProfilometerEnv
from inspectsdk.rl.sb3 import SB3Policy
from inspectsdk.scan import EnvConfig
from inspectsdk.testing import box_part


@pytest.mark.slow  # a PPO run
def test_short_ppo_run_improves_and_exports(tmp_path):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy

    from inspectsdk.rl.export import export_onnx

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

    from dataclasses import asdict

    from inspectsdk.policy import DEFAULT_POLICY
    from inspectsdk.rl import TrainConfig

    meta = json.loads(DEFAULT_POLICY.with_suffix(".json").read_text())
    # produced by the project's training command with the shipped config (the ray caster,
    # a setting added since, is the default's: Embree, the only one training had then)
    fields, recorded = set(asdict(TrainConfig())), set(meta["train_config"])
    assert recorded <= fields and fields - recorded <= {"backend"}
    assert TrainConfig.from_dict(meta["train_config"]) == TrainConfig()
    # the sensor it was trained with is the default one (the housing, a collision outline
    # added since, is the default's too)
    assert isk.SensorSpec(**meta["sensor"]) == isk.SensorSpec()
    assert set(meta["sensor"]) <= set(asdict(isk.SensorSpec()))
    assert set(meta["metrics"]) == {"training_piece", "pen_holder", "drone_body", "car_door"}
    part = isk.parts.pen_holder()
    # the record is of the paper's two-DOF task ("paper"; "default" plans it with the roll)
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy="paper", pitch_smoothing=0.0)
    assert plan[0].status == "complete"
    m = isk.evaluate(part, plan, seed=0)
    # the same figure the training run measured and recorded
    assert m.distance_mae_mm == pytest.approx(
        meta["metrics"]["pen_holder"]["distance_mae_mm"], rel=1e-6
    )


def test_residual_agent_starts_as_the_feedback_controller():
    """A zero residual scans exactly like the feedback controller."""
    part = box_part(size=(0.12, 0.2, 0.05))
    cfg = EnvConfig(noise=False, max_steps_factor=1.5)
    runs = []
    for residual in (True, False):
        env = ProfilometerEnv(config=cfg, part=part, residual=residual)
        obs, _ = env.reset(seed=1)
        fb, rewards = Controller(config=cfg), []
        for _ in range(60):
            a = np.zeros(3) if residual else fb(obs[None])[0]
            obs, r, term, trunc, info = env.step(a)
            rewards.append(r)
            if term or trunc:
                break
        runs.append((np.array(rewards), info["action"]))
    np.testing.assert_allclose(runs[0][0], runs[1][0], atol=1e-9)
    np.testing.assert_allclose(runs[0][1], runs[1][1], atol=1e-9)
    W, b = fb.W, fb.b
    obs = np.random.default_rng(0).uniform(-1, 1, (50, 7))
    np.testing.assert_allclose(Controller(config=cfg)(obs), np.clip(obs @ W.T + b, -1, 1))


@pytest.mark.slow  # a PPO run
def test_residual_training_exports_the_executed_action(tmp_path, monkeypatch):
    """`train` with residual=True: the ONNX graph adds the feedback law exactly as the
    training env does, and the SB3 .zip (read with its policy.json) agrees with it."""
    monkeypatch.setenv("INSPECTSDK_WORKERS", "2")  # the selection's candidates over 2 workers
    from inspectsdk.rl import TrainConfig, base_controller, train
    from inspectsdk.rl.selection import JITTER_TOLERANCE, selection_rank
    from inspectsdk.scan import obs_dim

    cfg = TrainConfig(
        total_timesteps=256, n_envs=1, n_steps=128, batch_size=64, n_epochs=1, checkpoint_every=256
    )
    onnx_path = train(cfg, tmp_path / "run", progress=False, evaluate_parts=False)
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    exported = tmp_path / "run" / meta["exported"]  # the checkpoint the selection picked
    k = obs_dim(cfg.env)
    obs = np.random.default_rng(0).uniform(-1, 1, (256, k)).astype(np.float32)
    onnx_a = OnnxPolicy(onnx_path)(obs)
    zip_a = SB3Policy(exported)(obs)
    np.testing.assert_allclose(onnx_a, zip_a, atol=1e-5)
    # SB3Policy's mean action is SB3's own deterministic predict, to the bit
    zipped = SB3Policy(exported)
    masked = obs * zipped.obs_mask
    np.testing.assert_array_equal(
        zipped.mean_action(masked), zipped.model.predict(masked, deterministic=True)[0]
    )
    np.testing.assert_array_equal(
        zipped.mean_action(masked[0]), zipped.model.predict(masked[0], deterministic=True)[0]
    )
    # the shipped config hides the position (u, v, h): both files ignore those entries
    assert not cfg.env.observe_position
    moved = obs.copy()
    moved[:, :3] = np.random.default_rng(1).uniform(-1, 1, (256, 3))
    np.testing.assert_array_equal(OnnxPolicy(onnx_path)(moved), onnx_a)
    np.testing.assert_allclose(SB3Policy(exported)(moved), zip_a, atol=1e-7)
    fb = base_controller(cfg, isk.SensorSpec())(obs.astype(np.float64))
    assert not np.allclose(onnx_a, fb, atol=1e-6)  # the agent's correction is in the graph
    assert np.abs(onnx_a - fb).max() < 0.2  # and still small after 256 steps
    sel = meta["selection"]  # scored on the held-out surfaces, the feedback law beside it
    assert sel["by"] == "metrics" and meta["exported"] == sel["selected"]
    ckpts = sorted((tmp_path / "run" / "checkpoints").glob("ppo_*_steps.zip"))
    assert ckpts and set(sel["scores"]) == {f"checkpoints/{c.name}" for c in ckpts} | {"model.zip"}
    fb = sel["feedback"]
    assert fb["complete"] == 1.0 and fb["distance_mae_mm"] > 0 and fb["orientation_mae_deg"] > 0
    for score in sel["scores"].values():
        assert 0.0 <= score["complete"] <= 1.0
        assert score["worst_ratio"] == pytest.approx(
            max(
                score["distance_mae_mm"] / fb["distance_mae_mm"],
                score["orientation_mae_deg"] / fb["orientation_mae_deg"],
            )
        )
        assert score["smooth"] == (
            score["pitch_jitter_deg"] <= JITTER_TOLERANCE * fb["pitch_jitter_deg"]
        )
    # the rule: most passes complete, then a smooth pitch, then the smallest worst ratio
    # against the controller
    ranked = sorted(
        sel["scores"].items(),
        key=lambda kv: (-kv[1]["complete"], not kv[1]["smooth"], kv[1]["worst_ratio"]),
    )
    assert sel["selected"] == ranked[0][0]
    # train() scored the candidates over two workers, one candidate a job: in one process
    # the same scores, to the bit
    from inspectsdk.rl.selection import select_checkpoint, selection_reference

    alone = select_checkpoint(
        tmp_path / "run", isk.SensorSpec(), cfg.env,
        reference=selection_reference(cfg, isk.SensorSpec()), workers=1,
    )  # fmt: skip
    assert alone == sel
    # a jittery candidate ranks after a smooth one, whatever its scan metrics
    smooth = {"complete": 1.0, "smooth": True, "worst_ratio": 1.2}
    assert selection_rank(smooth) < selection_rank({**smooth, "smooth": False, "worst_ratio": 0.9})


def _smoke_config(**overrides):
    """A one-update run (128 steps, one env, no selection) of TrainConfig with overrides."""
    from inspectsdk.rl import TrainConfig

    tiny = dict(total_timesteps=128, n_envs=1, n_steps=128, batch_size=64, n_epochs=1)
    return TrainConfig(**{**tiny, "selection": "none", **overrides})


@pytest.mark.slow  # a PPO run
def test_select_checkpoint_by_reward_and_bad_selection(tmp_path):
    import shutil

    from inspectsdk.rl import TrainConfig, train
    from inspectsdk.rl.selection import select_checkpoint

    with pytest.raises(ValueError, match="selection='best'"):
        TrainConfig(selection="best")
    with pytest.raises(ValueError, match="base='weighted'"):
        TrainConfig(base="weighted")
    with pytest.raises(ValueError, match="needs env=EnvConfig"):
        TrainConfig(base="preview", env=EnvConfig())
    cfg = _smoke_config()
    train(cfg, tmp_path / "run", progress=False, evaluate_parts=False)
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert "selection" not in meta and meta["exported"] == "model.zip"
    shutil.rmtree(tmp_path / "run" / "checkpoints", ignore_errors=True)
    sel = select_checkpoint(tmp_path / "run", isk.SensorSpec(), cfg.env, by="reward")
    assert set(sel["scores"]) == {"model.zip"} and sel["selected"] == "model.zip"
    for score in (*sel["scores"].values(), sel["feedback"]):
        assert -100.0 <= score["reward_per_step"] <= 0.0 and 0.0 <= score["failed"] <= 1.0
    with pytest.raises(ValueError, match="by='best'"):
        select_checkpoint(tmp_path / "run", isk.SensorSpec(), cfg.env, by="best")


def test_validation_reward_scores_a_policy_on_held_out_surfaces():
    from inspectsdk.rl.selection import validation_reward, validation_surfaces

    surfaces = validation_surfaces(n=1, lengths_m=(0.15,))
    again = validation_surfaces(n=1, lengths_m=(0.15,))
    np.testing.assert_array_equal(surfaces[0].vertices, again[0].vertices)  # reproducible
    cfg = EnvConfig(noise=False)
    fb = validation_reward(Controller(config=cfg), surfaces, isk.SensorSpec(), cfg)
    assert -1.0 <= fb["reward_per_step"] <= 0.0 and fb["failed"] == 0.0

    def back(obs):  # walks backwards until the step cap: an episode that does not succeed
        return np.tile([-1.0, 0.0, 0.0], (len(obs), 1))

    bad = validation_reward(back, surfaces, isk.SensorSpec(), cfg)
    assert bad["failed"] == 1.0 and bad["reward_per_step"] < fb["reward_per_step"]


def test_validation_metrics_pool_the_scans_of_the_held_out_surfaces():
    from inspectsdk.metrics import evaluate
    from inspectsdk.rl.selection import validation_metrics, validation_surfaces

    surfaces = validation_surfaces(n=2, lengths_m=(0.15,))
    cfg = EnvConfig()
    m = validation_metrics("feedback", surfaces, isk.SensorSpec(), cfg)
    assert m["complete"] == 1.0
    # pooled over both surfaces' points: between the two surfaces' own MAEs
    own = []
    for k, part in enumerate(surfaces):
        plan = isk.plan_passes(  # validation_metrics scores the policy's own pitch
            part, [isk.centre_pass(part)], policy="feedback", config=cfg, pitch_smoothing=0.0
        )
        own.append(evaluate(part, plan, seed=k).distance_mae_mm)
    assert min(own) - 1e-9 <= m["distance_mae_mm"] <= max(own) + 1e-9
    assert own[0] != own[1]
    straight = validation_metrics("straight", surfaces, isk.SensorSpec(), cfg)
    assert straight["distance_mae_mm"] > m["distance_mae_mm"]


@pytest.mark.slow  # a PPO run
def test_a_run_on_the_feedback_controller_with_the_preview(tmp_path):
    """A residual run on the plain controller (``base="feedback"``) under the state with the
    preview (9 entries): that controller pitches by the lever there; the ONNX file and the
    SB3 .zip give the same actions and both add it. A record of another release's training
    config is refused with an error naming its file."""
    from inspectsdk.policy import PolicyError
    from inspectsdk.rl import train

    cfg = _smoke_config(base="feedback", env=EnvConfig(observe_position=False, preview_m=0.005))
    onnx_path = train(cfg, tmp_path / "run", progress=False, evaluate_parts=False)
    meta_path = tmp_path / "run" / "policy.json"
    meta = json.loads(meta_path.read_text())
    assert meta["observation"][-2:] == ["alpha_ahead", "distance_ahead"]
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 9)).astype(np.float32)
    new = SB3Policy(tmp_path / "run" / "model.zip")
    np.testing.assert_allclose(OnnxPolicy(onnx_path)(obs), new(obs), atol=1e-5)
    base = new.residual_on
    assert base is not None and base.uses_lever and base.hold == 0.0
    np.testing.assert_array_equal(base.W, Controller(isk.SensorSpec(), cfg.env).W)
    mask = np.array([0, 0, 0, 1, 1, 1, 1, 1, 1], np.float32)
    assert np.abs(new(obs) - base(obs * mask)).max() < 0.2  # a small correction of that base
    meta["train_config"]["residual_base"] = [0.5, 0.5, 0.5, 0.0]  # a field of before
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(PolicyError, match=r"policy\.json.*training config of another release"):
        SB3Policy(tmp_path / "run" / "model.zip")


@pytest.mark.slow  # a PPO run
def test_a_run_on_the_lever_controller_exports_its_base(tmp_path):
    """TrainConfig(base="preview") (the shipped settings): the agent corrects the controller
    with the lever pitch (control.lever_pitch) and the held advance (control.hold_advance).
    The ONNX graph computes that base (with the actor's output zeroed it gives the
    controller's actions to 1e-5), the ONNX file and the SB3 .zip agree, and the config
    round-trips through its JSON. Both zero the agent's Δz and Δθ at the set point
    (TrainConfig.zero_at_rest)."""
    from stable_baselines3 import PPO

    from inspectsdk.rl import TrainConfig, train
    from inspectsdk.rl.export import export_onnx
    from inspectsdk.scan import set_point_observation

    env = EnvConfig(observe_position=False, preview_m=0.005)
    cfg = _smoke_config(base="preview", env=env)
    onnx_path = train(cfg, tmp_path / "run", progress=False, evaluate_parts=False)
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert TrainConfig.from_dict(meta["train_config"]) == cfg
    obs = np.random.default_rng(0).uniform(-1, 1, (256, 9)).astype(np.float32)
    obs[:, 7] = obs[:, 5] + np.random.default_rng(1).normal(0, 0.02, 256)  # gentle curves
    zip_policy = SB3Policy(tmp_path / "run" / "model.zip")
    assert zip_policy.residual_on is not None and zip_policy.residual_on.uses_lever
    np.testing.assert_allclose(OnnxPolicy(onnx_path)(obs), zip_policy(obs), atol=1e-5)
    law = Controller(isk.SensorSpec(), env, 1.0, 0.5, 0.5, lever=0.7, hold=0.3)
    assert zip_policy.residual_on.hold == 0.3
    model = PPO.load(str(tmp_path / "run" / "model.zip"), device="cpu")
    for p in model.policy.action_net.parameters():
        p.data.zero_()
    export_onnx(model, tmp_path / "base.onnx", law)
    mask = np.array([0, 0, 0, 1, 1, 1, 1, 1, 1], np.float32)
    seen = obs * mask
    np.testing.assert_allclose(OnnxPolicy(tmp_path / "base.onnx", env)(obs), law(seen), atol=1e-5)
    linear = np.clip(seen.astype(np.float64) @ law.W.T + law.b, -1, 1)
    assert np.abs(law(seen)[:, 2] - linear[:, 2]).max() > 0.05  # the pitch is not linear
    assert np.abs(law(seen)[:, 0] - linear[:, 0]).max() > 0.05  # nor the advance
    np.testing.assert_array_equal(law(seen)[:, 1], linear[:, 1])
    # zero_at_rest (the default): at the set point the agent leaves the controller alone,
    # in the ONNX file and in the .zip read with its policy.json
    rest = set_point_observation(env)[None].astype(np.float32)
    shift = zip_policy.rest_shift
    assert shift[0] == 0 and np.all(shift[1:] != 0)
    assert meta["rest_shift"] == pytest.approx(list(shift), abs=1e-12)
    for p in (OnnxPolicy(onnx_path), zip_policy):
        np.testing.assert_allclose(p(rest)[:, 1:], law(rest * mask)[:, 1:], atol=1e-6)
    # a run without the shift at rest
    meta["train_config"]["zero_at_rest"] = False
    (tmp_path / "run" / "policy.json").write_text(json.dumps(meta))
    unshifted = SB3Policy(tmp_path / "run" / "model.zip")
    np.testing.assert_array_equal(unshifted.rest_shift, np.zeros(3))
    np.testing.assert_allclose(unshifted(rest)[0] - zip_policy(rest)[0], -shift, atol=1e-6)


@pytest.mark.slow  # a PPO run
def test_a_run_with_the_roll_exports_four_actions(tmp_path):
    """TrainConfig with EnvConfig(roll=True): the agent corrects the preview controller's four
    actions; the ONNX graph (with the actor zeroed) gives the controller's roll law, the ONNX
    file and the SB3 .zip agree, the correction of Δφ is zeroed at rest too, and the policy
    plans a tilted surface with its own roll."""
    from stable_baselines3 import PPO

    from inspectsdk.rl import train
    from inspectsdk.rl.export import export_onnx
    from inspectsdk.scan import obs_dim, set_point_observation

    env = EnvConfig(observe_position=False, preview_m=0.005, depth_statistic="median", roll=True)
    cfg = _smoke_config(env=env)
    onnx_path = train(cfg, tmp_path / "run", progress=False, evaluate_parts=False)
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert meta["observation"][-2:] == ["roll", "tilt"]
    k = obs_dim(env)
    obs = np.random.default_rng(0).uniform(-1, 1, (128, k)).astype(np.float32)
    obs[:, 7] = obs[:, 5]
    zip_policy = SB3Policy(tmp_path / "run" / "model.zip")
    onnx_policy = OnnxPolicy(onnx_path)
    assert onnx_policy.env_config.roll
    np.testing.assert_allclose(onnx_policy(obs), zip_policy(obs), atol=1e-5)
    assert onnx_policy(obs).shape == (128, 4)
    rest = set_point_observation(env)[None].astype(np.float32)
    base = zip_policy.residual_on
    np.testing.assert_allclose(zip_policy(rest)[:, 1:], base(rest)[:, 1:], atol=1e-6)
    model = PPO.load(str(tmp_path / "run" / "model.zip"), device="cpu")
    for p in model.policy.action_net.parameters():
        p.data.zero_()
    export_onnx(model, tmp_path / "base.onnx", base)
    law = OnnxPolicy(tmp_path / "base.onnx", env)(obs)
    np.testing.assert_allclose(law, base(obs.astype(np.float64)), atol=1e-5)
    part = isk.parts.random_surface(np.random.default_rng(0), 0.2, across="tilt")
    plan = isk.plan_passes(part, [isk.centre_pass(part)], policy=str(onnx_path))
    assert plan.planner == str(onnx_path) and np.abs(plan[0].roll_rad).max() > np.radians(15)


@pytest.mark.slow  # two PPO runs on a local Ray
def test_seeds_on_a_local_ray_pick_by_the_selection_rule(tmp_path):
    pytest.importorskip("ray")
    from inspectsdk.rl import TrainConfig, train_seeds

    cfg = TrainConfig(
        total_timesteps=256,
        n_envs=1,
        n_steps=128,
        batch_size=64,
        n_epochs=1,
        checkpoint_every=256,
        selection="reward",
    )
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "seed2").write_text("in the way")  # seed 2's run cannot make its folder
    onnx = train_seeds(cfg, [0, 1, 2], out, evaluate_parts=False, use_ray=True, workers=2)
    runs = json.loads((out / "runs.json").read_text())
    assert [r["seed"] for r in runs["runs"]] == [0, 1, 2]
    failed = runs["runs"][2]
    assert "error" in failed and "seed2" in failed["error"]  # reported; the others done
    done = runs["runs"][:2]
    for r in done:  # each run is a whole run: its own files and its selection's pick
        meta = json.loads((tmp_path / "sweep" / f"seed{r['seed']}" / "policy.json").read_text())
        assert meta["seed"] == r["seed"] and meta["selection"]["selected"] == r["selected"]
        assert r["score"] == meta["selection"]["scores"][r["selected"]]
    best = max(done, key=lambda r: r["score"]["reward_per_step"])
    assert runs["picked"] == f"seed{best['seed']}"
    picked = out / runs["picked"]
    assert onnx.read_bytes() == (picked / "policy.onnx").read_bytes()
    meta = json.loads((out / "policy.json").read_text())
    assert meta["picked_from"] == {"runs": "runs.json", "run": runs["picked"]}
    assert (out / meta["exported"]).is_file()  # the picked checkpoint, from OUT
    from inspectsdk.scan import obs_dim

    assert np.isfinite(OnnxPolicy(onnx)(np.zeros((1, obs_dim(cfg.env)), np.float32))).all()
    with pytest.raises(ValueError, match="selection"):
        train_seeds(TrainConfig(selection="none"), [0, 1], tmp_path / "none")
    with pytest.raises(ValueError, match="distinct"):
        train_seeds(cfg, [1, 1], tmp_path / "twice")
    with pytest.raises(ValueError, match="no-ray"):
        train_seeds(cfg, [0, 1], tmp_path / "here", use_ray=False, address="auto")
    assert not (tmp_path / "here").exists()


@pytest.mark.slow  # two PPO runs
def test_a_run_on_the_batched_envs_is_the_run_on_subprocess_envs(tmp_path):
    """train(vec_env="batch") (the default for n_envs > 1) and "subprocess" train the same
    network, to the bit, and log the same episodes."""
    import zipfile

    from inspectsdk.rl import train

    cfg = _smoke_config(n_envs=2, total_timesteps=1024, surface_length_m=0.12)
    nets, logs = [], []
    for vec_env in ("batch", "subprocess"):
        path = train(cfg, tmp_path / vec_env, progress=False, evaluate_parts=False, vec_env=vec_env)
        with zipfile.ZipFile(path.parent / "model.zip") as z:
            nets.append(z.read("policy.pth"))
        meta = json.loads(path.with_suffix(".json").read_text())["training"]
        logs.append((meta["episodes"], meta.get("final_mean_reward")))
    assert nets[0] == nets[1]
    assert logs[0] == logs[1] and logs[0][0] >= 1
    with pytest.raises(ValueError, match="vec_env='threads'"):
        train(cfg, tmp_path / "bad", vec_env="threads")
