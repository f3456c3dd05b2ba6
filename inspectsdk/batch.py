"""Batches: ``inspectsdk plan`` over many parts, as Ray tasks or one after another.

:func:`run_batch` runs one ``plan`` per part, each into its own folder ``OUT/<name>/`` with
the outputs ``plan`` writes, its console in ``OUT/logs/<name>.log``; one part's failure is
reported in the summary and does not stop the others. The summary (``OUT/batch.csv``,
``OUT/batch.html``) has one row per part. With Ray installed (the ``scale`` extra) the parts
run as Ray tasks, one CPU each, on a local Ray started for the batch or on the cluster at
``address`` (or ``RAY_ADDRESS``): each task plans its part in its Ray worker's process (a
worker that crashes takes only the part it was planning; Ray starts another for the rest).
Without Ray, or with ``use_ray=False``, one after another from this process, a ``plan``
process each. On a cluster the parts' files and ``OUT`` must be on a file system every node
sees.
"""

from __future__ import annotations

import contextlib
import csv
import html
import io
import json
import os
import runpy
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import InspectError
from .outputs import atomic_write

#: The summary's columns taken from each part's metrics.json.
COLUMNS = (
    "passes",
    "n_profiles",
    "distance_mae_mm",
    "merged_distance_mae_mm",
    "incidence_mae_deg",
    "surface_coverage",
    "motion_s",
)
#: A batch's status per ``plan`` exit code.
STATUS = {0: "done", 3: "incomplete", 2: "failed", 1: "failed (internal error)"}


@dataclass(frozen=True)
class PartResult:
    """One part of a batch: its name and folder, ``plan``'s exit code, the wall seconds, the
    figures of its metrics.json (empty where none was written) and its last error line."""

    name: str
    part: str
    out: Path
    exit_code: int
    seconds: float
    metrics: dict[str, Any] = field(default_factory=dict)
    error: str = ""

    @property
    def status(self) -> str:
        return STATUS.get(self.exit_code, f"exit {self.exit_code}")


def job_names(parts: Sequence[str]) -> list[str]:
    """A folder name per part: its file stem or built-in name, ``_2``, ``_3`` … on repeats."""
    names: list[str] = []
    for spec in parts:
        base = Path(spec).stem if Path(spec).suffix else spec
        name, k = base, 2
        while name in names:
            name, k = f"{base}_{k}", k + 1
        names.append(name)
    return names


def plan_one(spec: str, name: str, out: str, plan_args: Sequence[str]) -> PartResult:
    """``inspectsdk plan SPEC --out OUT/NAME *plan_args``, in a process of its own (a crash
    takes only its part), its console kept in ``OUT/logs/NAME.log``."""
    folder, log = _part_paths(out, name)
    t0 = time.perf_counter()
    run = subprocess.run(
        [sys.executable, "-m", "inspectsdk", "plan", spec, "--out", str(folder), *plan_args],
        capture_output=True,
        text=True,
    )
    return _result(
        spec, name, folder, log, run.returncode, time.perf_counter() - t0, run.stdout + run.stderr
    )


def plan_here(spec: str, name: str, out: str, plan_args: Sequence[str]) -> PartResult:
    """The same as :func:`plan_one`, in this process (a Ray task's worker: no interpreter to
    start per part): the command run as ``python -m inspectsdk plan ...`` runs it (its
    ``__main__``, through :mod:`runpy`: this module does not import the CLI, which imports
    it), the console captured into ``OUT/logs/NAME.log``."""
    folder, log = _part_paths(out, name)
    stdout, stderr = io.StringIO(), io.StringIO()
    argv = sys.argv
    sys.argv = ["inspectsdk", "plan", spec, "--out", str(folder), *plan_args]
    t0 = time.perf_counter()
    code: int = 0
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            runpy.run_module("inspectsdk", run_name="__main__")
    except SystemExit as exc:  # its exit code, or argparse's refusal of an argument
        code = exc.code if isinstance(exc.code, int) else 2 if exc.code else 0
    finally:
        sys.argv = argv
    seconds = time.perf_counter() - t0
    return _result(spec, name, folder, log, code, seconds, stdout.getvalue() + stderr.getvalue())


def _part_paths(out: str, name: str) -> tuple[Path, Path]:
    """A part's folder ``OUT/NAME`` and its log ``OUT/logs/NAME.log`` (its folder made)."""
    log = Path(out) / "logs" / f"{name}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    return Path(out) / name, log


def _result(
    spec: str, name: str, folder: Path, log: Path, code: int, seconds: float, text: str
) -> PartResult:
    atomic_write(log, lambda f: f.write(text))
    metrics: dict[str, Any] = {}
    if (folder / "metrics.json").is_file():
        metrics = json.loads((folder / "metrics.json").read_text())
    errors = [line for line in text.splitlines() if line.startswith("inspectsdk:")]
    return PartResult(name, spec, folder, code, seconds, metrics, errors[-1] if errors else "")


def run_batch(
    parts: Sequence[str],
    out: str | os.PathLike[str],
    plan_args: Sequence[str] = (),
    *,
    use_ray: bool | None = None,
    address: str | None = None,
    workers: int | None = None,
) -> list[PartResult]:
    """Plan every part (a built-in name or a mesh file) with ``plan_args``, in ``out``.

    Args:
        use_ray: Run as Ray tasks; None (the default): where Ray is installed.
        address: The Ray cluster to join (``ray.init(address=...)``); None: ``RAY_ADDRESS``
            if set, else a local Ray with ``workers`` CPUs (all by default).

    Raises:
        InspectError: no parts, a ``--out`` among ``plan_args``, Ray asked for (or an
            ``address``) and not installed, or an ``address`` with ``use_ray=False``.
    """
    if not parts:
        raise InspectError("batch: give at least one part")
    if any(a == "--out" or a.startswith("--out=") for a in plan_args):
        raise InspectError("batch: each part's --out is OUT/<name>; give OUT, not --out")
    out = Path(out)
    names = job_names(parts)
    from . import _ray

    try:
        use_ray = _ray.wanted(use_ray, address)
    except ValueError as exc:
        raise InspectError(f"batch: {exc}") from exc
    out.mkdir(parents=True, exist_ok=True)
    if use_ray:
        results = _on_ray(parts, names, out, plan_args, address, workers)
    else:
        results = [plan_one(p, n, str(out), plan_args) for p, n in zip(parts, names, strict=True)]
    write_summary(out, results)
    return results


#: What each Ray task runs.
_TASK = plan_here


def _on_ray(
    parts: Sequence[str],
    names: Sequence[str],
    out: Path,
    plan_args: Sequence[str],
    address: str | None,
    workers: int | None,
) -> list[PartResult]:
    from . import _ray

    try:
        with _ray.session(address, workers, "batch") as ray:
            task = ray.remote(num_cpus=1, max_retries=0)(_TASK)
            refs = [
                task.remote(_resolved(p), n, str(out.resolve()), list(plan_args))
                for p, n in zip(parts, names, strict=True)
            ]
            results = []
            for p, n, ref in zip(parts, names, refs, strict=True):
                try:
                    results.append(ray.get(ref))
                except Exception as exc:  # a worker that died: reported, the batch goes on
                    first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
                    results.append(PartResult(n, p, out / n, 1, 0.0, {}, f"ray: {first}"))
            return results
    except ImportError as exc:
        raise InspectError(str(exc)) from exc


def _resolved(spec: str) -> str:
    """A part file's absolute path (a worker's working folder is not this one's); a built-in
    part's name as it is."""
    return str(Path(spec).resolve()) if Path(spec).exists() else spec


def write_summary(out: Path, results: Sequence[PartResult]) -> None:
    """``batch.csv`` and ``batch.html``: one row per part."""
    head = ["part", "status", "exit", "seconds", *COLUMNS, "error"]

    def row(r: PartResult) -> list[str]:
        figures = [_cell(r.metrics.get(c)) for c in COLUMNS]
        return [r.name, r.status, str(r.exit_code), f"{r.seconds:.1f}", *figures, r.error]

    def write_csv(f: Any) -> None:
        w = csv.writer(f)
        w.writerow(head)
        for r in results:
            w.writerow(row(r))

    atomic_write(out / "batch.csv", write_csv)
    cells = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row(r)) + "</tr>" for r in results
    )
    done = sum(r.exit_code == 0 for r in results)
    page = (
        "<!doctype html><html><head><meta charset='utf-8'><title>inspectsdk batch</title>"
        "<style>body{font-family:sans-serif}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:4px 8px}</style></head><body>"
        f"<h1>Batch: {done} of {len(results)} parts done</h1><table><tr>"
        + "".join(f"<th>{html.escape(h)}</th>" for h in head)
        + f"</tr>{cells}</table><p>Each part's outputs: its folder; its console: logs/.</p>"
        "</body></html>"
    )
    atomic_write(out / "batch.html", lambda f: f.write(page))


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
