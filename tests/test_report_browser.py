"""The report in a real browser: headless Chromium (Debian's ``chromium``; scripts/test installs
it where it can) loads report.html from disk, draws the 3-D view with no console error, and
its screenshot shows the part."""

import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import inspectsdk as isk
from inspectsdk import parts
from inspectsdk.report import write_report

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--enable-logging=stderr",
    "--v=0",
    "--window-size=1400,1000",
]


@pytest.fixture(scope="module")
def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no Chromium here (scripts/test installs Debian's chromium where apt-get can)")


def load(chromium, page: Path, timeout: float = 120.0) -> tuple[dict[str, str], str, float]:
    """The body's data attributes once the page has loaded, Chromium's log, and the wall
    seconds from start to the DOM dump."""
    t0 = time.perf_counter()
    r = subprocess.run(
        [chromium, *FLAGS, "--virtual-time-budget=30000", "--dump-dom", page.resolve().as_uri()],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    wall = time.perf_counter() - t0
    body = re.search(r"<body([^>]*)>", r.stdout)
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body[1] if body else ""))
    return attrs, r.stderr, wall


def screenshot(chromium, page: Path, out: Path) -> np.ndarray:
    subprocess.run(
        [
            chromium,
            *FLAGS,
            "--virtual-time-budget=30000",
            f"--screenshot={out}",
            page.resolve().as_uri(),
        ],
        capture_output=True,
        timeout=120,
        check=True,
    )
    from PIL import Image

    return np.asarray(Image.open(out).convert("RGB")).astype(int)


def _uncaught(log: str) -> list[str]:
    return [line for line in log.splitlines() if "Uncaught" in line]


@pytest.fixture(scope="module")
def pen_report(tmp_path_factory):
    """The pen holder's report with its UR3e motion (the robot drawn in the 3-D view)."""
    part = parts.pen_holder()
    sensor = isk.SensorSpec(n_points=512)
    plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor)
    m = isk.evaluate(part, plan, sensor)
    robot = isk.load_robot("ur3e")
    T = robot.description.T_base_part
    traj = isk.time_parameterize(robot.solve(plan, T), robot, sensor)
    out = tmp_path_factory.mktemp("pen")
    return write_report(
        out, part, {"default": (plan, m)}, robot=robot, trajectory=traj, T_base_part=T
    )


@pytest.mark.needs("inspectsdk_ur3e")
def test_the_report_draws_in_a_browser(chromium, pen_report, tmp_path):
    attrs, log, _ = load(chromium, pen_report)
    assert "scene-ready" in attrs, f"the 3-D view never drew:\n{log[-2000:]}"
    assert int(attrs["scene-canvas"]) >= 1  # WebGL draws into a canvas
    assert attrs["console-errors"] == "0", attrs.get("first-error")
    assert not _uncaught(log)
    img = screenshot(chromium, pen_report, tmp_path / "pen.png")
    view = img[200:830, 100:1300]  # the 3-D view's area, below the heading
    ink = (np.abs(view - 255).sum(axis=2) > 30).mean()
    assert ink > 0.05, f"the view is blank ({ink:.1%} drawn)"
    # the part itself, coloured by coverage: green where covered
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    green = ((g > 120) & (g > r + 40) & (g > b + 40)).sum()
    assert green > 2000, f"{green} green pixels: the part is not in view"
    # the robot and the cloud wait in the legend; the report says what it shows
    html = pen_report.read_text()
    assert "ur3e at profile 0" in html and "uncovered" in html and "Passes" in html


def test_the_error_counter_can_fail(chromium, pen_report, tmp_path):
    """A script error on the page shows in the count the test above reads."""
    broken = tmp_path / "broken.html"
    text = pen_report.read_text().replace(
        "<h1>", "<script>console.error('planted'); undefinedFunction();</script><h1>", 1
    )
    broken.write_text(text)
    attrs, log, _ = load(chromium, broken)
    assert int(attrs["console-errors"]) == 2 and attrs["first-error"] == "planted"
    assert _uncaught(log)


@pytest.mark.slow
def test_the_door_report_size_and_load_time(chromium, tmp_path, capsys):
    """The car door (its 18-pass raster, 40 000 profiles): page size and load time."""
    part = parts.car_door()
    sensor = isk.SensorSpec(n_points=256)
    plan = isk.plan_passes(part, isk.default_passes(part, sensor), sensor, policy="straight")
    m = isk.evaluate(part, plan, sensor)
    page = write_report(tmp_path, part, {"straight": (plan, m)})
    attrs, log, wall = load(chromium, page, timeout=300)
    assert "scene-ready" in attrs and attrs["console-errors"] == "0", log[-2000:]
    size = page.stat().st_size / 1e6
    with capsys.disabled():
        print(
            f"\ncar_door report.html: {size:.1f} MB; 3-D view drawn {int(attrs['scene-ready'])} ms"
            f" after the page started; Chromium start to DOM {wall:.1f} s"
        )
    assert size < 40.0
