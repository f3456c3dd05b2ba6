"""Shared by the examples: output folders and the fast setting used by the test suite."""

from __future__ import annotations

import os
from pathlib import Path

import inspectsdk as isk

#: INSPECTSDK_FAST=1 (the test suite) runs every example with 256 rays per profile.
FAST = os.environ.get("INSPECTSDK_FAST") == "1"


def sensor() -> isk.SensorSpec:
    return isk.SensorSpec(n_points=256) if FAST else isk.SensorSpec()


def out_dir(name: str) -> Path:
    root = Path(os.environ.get("INSPECTSDK_OUT", "out/examples"))
    path = root / name
    path.mkdir(parents=True, exist_ok=True)
    return path
