"""Training runs of several seeds, and the one the held-out selection rule picks.

    inspectsdk train --seeds 0,1,2 --out runs/sweep

Each seed trains in ``OUT/seed<k>/`` with the same files as one run (:func:`~inspectsdk.rl.train`),
as Ray tasks where Ray is installed (a local Ray, or the cluster at ``address`` /
``RAY_ADDRESS``), else one after another in this process. Every run's selection scores its
checkpoints against the same controller on the same held-out surfaces, so its pick's score
ranks it among the runs by the same rule (:func:`~inspectsdk.rl.selection.selection_rank`, or the
best reward per step). The picked run's ``policy.onnx`` and ``policy.json`` are copied to
``OUT/``, its built-in parts measured there; ``OUT/runs.json`` records every run.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..outputs import atomic_path, atomic_write
from ..sensor import SensorSpec
from .config import TrainConfig


def train_seeds(
    cfg: TrainConfig,
    seeds: Sequence[int],
    out_dir: str | os.PathLike[str],
    sensor: SensorSpec | None = None,
    evaluate_parts: bool = True,
    *,
    use_ray: bool | None = None,
    address: str | None = None,
    workers: int | None = None,
) -> Path:
    """Train ``cfg`` once per seed and pick one run; returns the picked ``policy.onnx``
    copied to ``out_dir``.

    Args:
        use_ray: Run the seeds as Ray tasks; None (the default): where Ray is installed.
        address: The Ray cluster to join; None: ``RAY_ADDRESS`` if set, else a local Ray with
            ``workers`` CPUs (all by default). A run takes as many CPUs as it has envs, at
            most the cluster's.

    Raises:
        ValueError: no seeds, a seed twice or below 0, ``cfg.selection == "none"`` (the
            runs are compared by their selection's scores), or an ``address`` without Ray.
        RuntimeError: every run failed (a run that fails is recorded in ``runs.json`` with
            its error, and the others are picked from).
    """
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"seeds {seeds}: give distinct seeds >= 0")
    if cfg.selection == "none":
        raise ValueError(
            "training several seeds picks one by its selection's scores: use selection "
            "'metrics' or 'reward', not 'none'"
        )
    sensor = sensor or SensorSpec()
    out = Path(out_dir)
    jobs = [(replace(cfg, seed=s), out / f"seed{s}") for s in seeds]
    from .. import _ray

    use_ray = _ray.wanted(use_ray, address)
    out.mkdir(parents=True, exist_ok=True)
    if use_ray:
        records = _on_ray(jobs, sensor, address, workers)
    else:
        records = [_guarded(c, d, sensor) for c, d in jobs]
    done = [r for r in records if "error" not in r]
    _write_json(out / "runs.json", {"by": cfg.selection, "picked": None, "runs": records})
    if not done:
        raise RuntimeError(
            "every run failed: "
            + "; ".join(f"seed {r['seed']}: {r['error']}" for r in records)
            + f" (their folders and {out / 'runs.json'} kept)"
        )
    chosen = Path(done[_pick(cfg.selection, done)]["dir"])
    for name in ("policy.onnx", "policy.json"):
        with atomic_path(out / name) as tmp:
            shutil.copyfile(chosen / name, tmp)
    meta = json.loads((out / "policy.json").read_text())
    meta["exported"] = f"{chosen.name}/{meta['exported']}"
    meta["picked_from"] = {"runs": "runs.json", "run": chosen.name}
    if evaluate_parts:
        from .selection import measure

        meta["metrics"] = measure(out / "policy.onnx", sensor, cfg.env)
    _write_json(out / "policy.json", meta)
    _write_json(out / "runs.json", {"by": cfg.selection, "picked": chosen.name, "runs": records})
    return out / "policy.onnx"


def _train_one(cfg: TrainConfig, run_dir: Path, sensor: SensorSpec) -> dict[str, Any]:
    """One seed's run (no parts measured: only the picked run's are), and its record."""
    from .train import train

    train(cfg, run_dir, sensor, progress=False, evaluate_parts=False)
    meta = json.loads((run_dir / "policy.json").read_text())
    selection = meta["selection"]
    return {
        "seed": cfg.seed,
        "dir": str(run_dir.resolve()),
        "selected": selection["selected"],
        "score": selection["scores"][selection["selected"]],
        "training_seconds": meta["training"]["seconds"],
        "steps_per_second": meta["training"]["steps_per_second"],
    }


def _guarded(cfg: TrainConfig, run_dir: Path, sensor: SensorSpec) -> dict[str, Any]:
    """:func:`_train_one`, a failure recorded (the other seeds go on)."""
    try:
        return _train_one(cfg, run_dir, sensor)
    except Exception as exc:  # one seed's failure is reported; the sweep goes on
        error = f"{type(exc).__name__}: {exc}"
        return {"seed": cfg.seed, "dir": str(run_dir.resolve()), "error": error}


def _pick(by: str, records: Sequence[dict[str, Any]]) -> int:
    """The index of the run the selection rule prefers."""
    from .selection import selection_rank

    if by == "reward":
        return max(range(len(records)), key=lambda i: records[i]["score"]["reward_per_step"])
    return min(range(len(records)), key=lambda i: selection_rank(records[i]["score"]))


def _on_ray(
    jobs: Sequence[tuple[TrainConfig, Path]],
    sensor: SensorSpec,
    address: str | None,
    workers: int | None,
) -> list[dict[str, Any]]:
    from .. import _ray

    with _ray.session(address, workers, "training seeds") as ray:
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        refs = [
            ray.remote(num_cpus=min(c.n_envs, cpus), max_retries=0)(_guarded).remote(
                c, d.resolve(), sensor
            )
            for c, d in jobs
        ]
        records = []
        for (c, d), ref in zip(jobs, refs, strict=True):
            try:
                records.append(ray.get(ref))
            except Exception as exc:  # a worker that died: reported, the sweep goes on
                records.append({"seed": c.seed, "dir": str(d.resolve()), "error": f"ray: {exc}"})
        return records


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write(path, lambda f: f.write(json.dumps(data, indent=2, default=float) + "\n"))
