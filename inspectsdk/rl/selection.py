"""Checkpoint selection on held-out procedural surfaces, and the figures a run records."""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import control, parts
from .._parallel import workers_for
from ..control import Controller
from ..metrics import evaluate, pitch_jitter_deg
from ..part import Part
from ..passes import centre_pass, default_passes
from ..planner import plan_passes
from ..policy import load_policy
from ..scan import BatchScan, EnvConfig
from ..sensor import SensorSpec
from .config import TrainConfig, base_controller
from .sb3 import SB3Policy

log = logging.getLogger(__name__)


def measure(
    policy_path: str | Path,
    sensor: SensorSpec,
    cfg: EnvConfig,
    parts_: tuple[str, ...] = ("training_piece", "pen_holder", "drone_body", "car_door"),
) -> dict[str, dict[str, float]]:
    """Plan and evaluate each built-in part with a policy file; the metrics by part."""
    out = {}
    for name in parts_:
        part = parts.get(name)
        t0 = time.perf_counter()
        plan = plan_passes(  # the policy's own pitch: what training measures
            part,
            default_passes(part, sensor),
            sensor,
            policy=str(policy_path),
            config=cfg,
            pitch_smoothing=0.0,
            roll=cfg.roll,
        )
        m = evaluate(part, plan, sensor, seed=0)
        out[name] = {
            **m.summary(),
            "complete_passes": sum(t.status == "complete" for t in plan),
            "passes": len(plan),
            "seconds": time.perf_counter() - t0,
        }
        log.info("%s: %s", name, out[name])
    return out


#: How many held-out surfaces :func:`validation_surfaces` draws by default.
VALIDATION_SURFACES = 8


def validation_surfaces(
    n: int = VALIDATION_SURFACES,
    seed: int = 20_251_212,
    lengths_m: tuple[float, ...] = (0.4, 1.2),
    across: bool = False,
) -> list[Part]:
    """Held-out procedural surfaces for model selection: drawn from their own seed, never
    the evaluation parts (door, pen holder, drone) nor the training piece. Their lengths
    cycle through ``lengths_m``: the training surfaces' 0.4 m, and passes three times as
    long, as long as the training piece's and the door's. ``across``: their shapes across
    the pass cycle through :data:`~inspectsdk.parts.ACROSS_SHAPES` (for a run with the
    roll)."""
    rng = np.random.default_rng(seed)
    shapes = parts.ACROSS_SHAPES
    return [
        parts.random_surface(
            rng, lengths_m[k % len(lengths_m)], shapes[k % len(shapes)] if across else None
        )
        for k in range(n)
    ]


def validation_reward(
    policy: Any,
    surfaces: list,
    sensor: SensorSpec,
    cfg: EnvConfig,
    seed: int = 0,
    backend: str = "embree",
    passes: list | None = None,
) -> dict[str, float]:
    """Deterministic episodes of ``policy`` (obs → action) on each surface's centre pass:
    the mean reward per step over all of them (failures at their penalty) and the share of
    episodes that fail. Noise as in training. ``passes``: as for :func:`validation_metrics`."""
    passes = [centre_pass(part) for part in surfaces] if passes is None else passes
    return pool_rewards(
        [
            surface_rewards(policy, part, passes[k], sensor, cfg, seed + k, backend)
            for k, part in enumerate(surfaces)
        ]
    )


def surface_rewards(
    policy: Any, part: Part, scan_pass, sensor: SensorSpec, cfg: EnvConfig, seed: int, backend
) -> tuple[list[float], bool]:
    """One surface's share of :func:`validation_reward`: the rewards of its episode, and
    whether it failed."""
    scan = BatchScan(part, [scan_pass], sensor, cfg, backend=backend, seed=seed)
    obs = scan.reset()
    rewards = []
    while True:
        obs, r, term, trunc, info = scan.step(np.asarray(policy(obs), np.float64))
        rewards.append(float(r[0]))
        if term[0] or trunc[0]:
            return rewards, not bool(info["success"][0])


def pool_rewards(per_surface: list[tuple[list[float], bool]]) -> dict[str, float]:
    """:func:`validation_reward`'s figures from its surfaces' :func:`surface_rewards`."""
    total, steps = 0.0, 0
    for rewards, _ in per_surface:
        for r in rewards:  # summed step by step, in order
            total += r
        steps += len(rewards)
    failed = sum(f for _, f in per_surface)
    return {"reward_per_step": total / steps, "failed": failed / len(per_surface)}


def validation_metrics(
    policy: Any,
    surfaces: list,
    sensor: SensorSpec,
    cfg: EnvConfig,
    n_points: int | None = None,
    pitch_smoothing: float = 0.0,
    backend: str = "embree",
    passes: list | None = None,
) -> dict[str, float]:
    """The scan metrics of ``policy`` on :func:`validation_surfaces`: each surface's centre
    pass planned (noise-free observations, as ``plan_passes`` plans, with its blind
    fallback; the policy's own pitch unless ``pitch_smoothing``) and scored by
    :func:`~inspectsdk.metrics.evaluate` (noise, seed k; all N rays, or ``n_points`` per
    profile), errors pooled over all surfaces' points; the share of
    passes planned to their end; the pitch jitter of the plans
    (:func:`~inspectsdk.metrics.pitch_jitter_deg`, pooled over all profiles); and the
    surfaces' mean coverage and share of profile spacings within ±50 % of Δs_opt.
    ``passes``: the surfaces' centre passes, one a surface (laid once for many policies;
    laid here by default)."""
    if policy != "straight":  # load a file once, not once per surface
        policy = load_policy(policy, sensor, cfg)
    passes = [centre_pass(part) for part in surfaces] if passes is None else passes
    return pool_metrics(
        [
            surface_metrics(
                policy, part, passes[k], k, sensor, cfg, n_points, pitch_smoothing, backend
            )
            for k, part in enumerate(surfaces)
        ],
        cfg.roll,
    )


def surface_metrics(
    policy: Any,
    part: Part,
    scan_pass,
    k: int,
    sensor: SensorSpec,
    cfg: EnvConfig,
    n_points: int | None = None,
    pitch_smoothing: float = 0.0,
    backend: str = "embree",
) -> dict[str, Any]:
    """Surface ``k``'s share of :func:`validation_metrics` (``policy`` loaded): its plan's
    trajectory and its scan's error sums."""
    scan_sensor = sensor if n_points is None else replace(sensor, n_points=n_points)
    plan = plan_passes(
        part,
        [scan_pass],
        sensor,
        policy=policy,
        config=cfg,
        pitch_smoothing=pitch_smoothing,
        roll=cfg.roll,
        backend=backend,
    )
    m = evaluate(part, plan, scan_sensor, seed=k, backend=backend)
    return {
        "trajectory": plan[0],
        "distance": float(np.abs(m.distance_errors_m.astype(np.float64)).sum()),
        "orientation": float(np.abs(m.orientation_errors_rad.astype(np.float64)).sum()),
        "incidence": float(np.abs(m.incidence_rad.astype(np.float64)).sum()),
        "points": m.n_points,
        "coverage": m.coverage,
        "within": m.spacing_within_50pct,
    }


def pool_metrics(per_surface: list[dict[str, Any]], roll: bool) -> dict[str, float]:
    """:func:`validation_metrics`' figures from its surfaces' :func:`surface_metrics`, in
    order."""
    d_sum = a_sum = i_sum = 0.0
    n = 0
    for m in per_surface:
        d_sum += m["distance"]
        a_sum += m["orientation"]
        i_sum += m["incidence"]
        n += m["points"]
    trajectories = [m["trajectory"] for m in per_surface]
    incidence = {"incidence_mae_deg": float(np.degrees(i_sum / n))} if roll else {}
    return {
        "distance_mae_mm": d_sum / n * 1e3,
        "orientation_mae_deg": float(np.degrees(a_sum / n)),
        **incidence,
        "complete": sum(t.status == "complete" for t in trajectories) / len(per_surface),
        "pitch_jitter_deg": pitch_jitter_deg(trajectories),
        "coverage": float(np.mean([m["coverage"] for m in per_surface])),
        "spacing_within_50pct": float(np.mean([m["within"] for m in per_surface])),
    }


SELECTION_RAYS = 256  # rays per profile of the scans that score checkpoints


#: A checkpoint whose plans' pitch jitter on the held-out surfaces is more than this
#: times the feedback controller's ranks after every one that is not (select_checkpoint).
JITTER_TOLERANCE = 1.25


def selection_rank(score: dict[str, Any]) -> tuple[float, bool, float]:
    """The order of :func:`select_checkpoint` by metrics, smallest first: most passes
    complete, then smooth, then the smallest worst ratio against the controller."""
    return (-score["complete"], not score["smooth"], score["worst_ratio"])


def selection_reference(cfg: TrainConfig, sensor: SensorSpec) -> Controller:
    """The controller a run's candidates are scored against: for a residual run the one its
    agent corrects (:func:`~inspectsdk.rl.base_controller`, what the agent does with a zero
    output), else the feedback controller on the run's state."""
    return base_controller(cfg, sensor) if cfg.residual else control.feedback(sensor, cfg.env)


#: The held-out surfaces and their centre passes a selection worker has laid, by
#: (across,): laid once per process for all the candidates it scores.
_LAID: dict[bool, tuple[list[Part], list]] = {}


def _laid(across: bool) -> tuple[list[Part], list]:
    if across not in _LAID:
        surfaces = validation_surfaces(across=across)
        _LAID[across] = surfaces, [centre_pass(part) for part in surfaces]
    return _LAID[across]


def _worker_start() -> None:
    """A selection worker: torch and BLAS on one thread each (the workers share the cores)."""
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(limits=1)


#: The candidates a selection worker has loaded, by path: each scores several surfaces.
_LOADED: dict[Path, SB3Policy] = {}


def _score(job: tuple) -> Any:
    """One policy's share of one held-out surface (:func:`surface_metrics` or
    :func:`surface_rewards`): a job of :func:`select_checkpoint`, run in this process or
    a worker."""
    by, policy, k, sensor, cfg, backend = job
    surfaces, passes = _laid(cfg.roll)
    if isinstance(policy, Path):
        if policy not in _LOADED:
            _LOADED.clear()  # the candidates come in order: one held at a time
            _LOADED[policy] = SB3Policy(policy)
        policy = _LOADED[policy]
    if by == "reward":
        return surface_rewards(policy, surfaces[k], passes[k], sensor, cfg, k, backend)
    return surface_metrics(
        policy, surfaces[k], passes[k], k, sensor, cfg, SELECTION_RAYS, 0.0, backend
    )


def _score_all(
    by: str, policies: list, sensor: SensorSpec, cfg: EnvConfig, backend: str, workers: int
) -> list[dict[str, float]]:
    """Each policy's figures on the held-out surfaces (:func:`validation_metrics` at
    :data:`SELECTION_RAYS`, or :func:`validation_reward`), one job a policy and surface,
    over ``workers`` processes (forkserver: the caller's ray-casting threads and torch are
    not inherited); the same figures as in one process."""
    n = VALIDATION_SURFACES
    jobs = [(by, p, k, sensor, cfg, backend) for p in policies for k in range(n)]
    if workers <= 1:
        try:
            out = [_score(job) for job in jobs]
        finally:
            _LOADED.clear()  # a run's files may be written again before the next selection
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        context = multiprocessing.get_context("forkserver")
        with ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_start) as ex:
            out = list(ex.map(_score, jobs))
    per = [out[i * n : (i + 1) * n] for i in range(len(policies))]
    if by == "reward":
        return [pool_rewards(p) for p in per]
    return [pool_metrics(p, cfg.roll) for p in per]


def select_checkpoint(
    run_dir: str | Path,
    sensor: SensorSpec,
    cfg: EnvConfig,
    by: str = "metrics",
    reference: Any = None,
    backend: str = "embree",
    workers: int | None = None,
) -> dict[str, Any]:
    """Score the run's checkpoints and final model on :func:`validation_surfaces` and pick
    one; the controller ``reference`` (a policy; by default the feedback controller on
    ``cfg``, :func:`selection_reference` gives a run's) is scored beside them, never selected.

    ``by="metrics"``: :func:`validation_metrics` (256 rays per profile: the pooled
    MAEs agree with all 2048 to 0.001 mm and 0.001° at a quarter of the time); the candidate
    that completes the most passes, then one whose pitch jitter
    (:func:`~inspectsdk.metrics.pitch_jitter_deg`) is at most :data:`JITTER_TOLERANCE` times
    the controller's (``"smooth"``: the scan metrics do not see a pitch that chatters, the
    robot's timing does), then the one with the smallest
    ``max(distance MAE / feedback's, orientation MAE / feedback's)``: a policy no worse than
    the controller on either (the paper's reward prices 1° of α like 30 mm of standoff);
    under the roll the incidence MAE stands for the orientation's, and the surfaces have
    shapes across the pass.
    ``by="reward"``: the best mean reward per step (:func:`validation_reward`, the
    paper's objective). Every scan goes through the ray caster ``backend``.

    The candidates and the reference are scored over ``workers`` processes (None:
    ``$INSPECTSDK_WORKERS``, else every core), one policy and surface a job: the same
    scores as in one process."""
    if by not in ("metrics", "reward"):
        raise ValueError(f"select_checkpoint(by={by!r}): use 'metrics' or 'reward'")
    run = Path(run_dir)
    angle = "incidence_mae_deg" if cfg.roll else "orientation_mae_deg"
    candidates = sorted(
        (run / "checkpoints").glob("ppo_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1])
    )
    candidates.append(run / "model.zip")
    feedback_policy = control.feedback(sensor, cfg) if reference is None else reference
    policies = [feedback_policy, *candidates]
    feedback, *figures = _score_all(
        by,
        policies,
        sensor,
        cfg,
        backend,
        workers_for(workers, len(policies) * VALIDATION_SURFACES),
    )
    names = [str(c.relative_to(run)) for c in candidates]
    if by == "reward":
        scores = dict(zip(names, figures, strict=True))
        best = max(scores, key=lambda c: scores[c]["reward_per_step"])
        return {"by": by, "scores": scores, "selected": best, "feedback": feedback}
    scores = {}
    for name, m in zip(names, figures, strict=True):
        m["worst_ratio"] = max(
            m["distance_mae_mm"] / feedback["distance_mae_mm"],
            m[angle] / feedback[angle],
        )
        m["smooth"] = m["pitch_jitter_deg"] <= JITTER_TOLERANCE * feedback["pitch_jitter_deg"]
        scores[name] = m
    best = min(scores, key=lambda c: selection_rank(scores[c]))
    return {"by": by, "scores": scores, "selected": best, "feedback": feedback}
