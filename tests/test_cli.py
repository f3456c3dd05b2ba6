"""The command line, end to end, and its handling of bad input."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import trimesh

import inspectsdk as isk
from inspectsdk.cli import main

# the shipped tool end to end, with its default robot and plugins
pytestmark = pytest.mark.needs(
    "inspectsdk_ur3e", "inspectsdk_pinocchio", "inspectsdk_placo", "inspectsdk_pybullet"
)


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "inspectsdk", *args], capture_output=True, text=True, timeout=600
    )


def test_plan_a_small_part_end_to_end(tmp_path):
    """The default job: coverage passes over the part, planned and placed for the UR3e, in
    setups where no one placement reaches them all, each with its program."""
    mesh = trimesh.creation.box(extents=(120.0, 60.0, 30.0))  # mm
    mesh.apply_translation([0, 0, 15.0])
    path = tmp_path / "block.stl"
    mesh.export(path)
    out = tmp_path / "out"
    r = run("plan", str(path), "--policy", "feedback", "--n-points", "128", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert re.search(r"coverage passes: 5 passes from 5 views", r.stdout)  # the top, 4 sides
    assert "5 passes in 5 directions" in r.stdout
    done = re.search(r"passes complete\s+(\d+) of (\d+)", r.stdout)
    assert done and done[1] == done[2] == "5"  # a block: every pass planned to its end
    assert re.search(r"blind recovery\s+0 steps", r.stdout)  # and nothing to recover from
    names = {p.name for p in out.iterdir()}
    assert {"metrics.json", "scan.ply", "report.html", "errors.png", "coverage.png"} <= names
    m = json.loads((out / "metrics.json").read_text())
    assert m["planner"] == "feedback (roll and way per pass), fitted to the ur3e"
    assert m["robot"] == "ur3e"
    assert m["surface_coverage"] > 0.95 and m["distance_mae_mm"] < 3.0
    for fit in m["robot_fit"]:  # each pass's fit: as fast as the aim allows, nothing kept out
        assert fit["motion_s"] <= fit["planned_motion_s"] + 1e-9 and fit["kept_out"] == []
    # the top and the side walls need more than one placement of the UR3e (at most 4)
    setups = m["setups"]
    assert 1 < len(setups) <= 4 and "--setups 4: its passes in up to 4 setups" in r.stdout
    assert sorted(p for s in setups for p in s["passes"]) == list(range(5))
    for k in range(1, len(setups) + 1):
        csv = np.loadtxt(out / f"setup{k}_trajectory.csv", delimiter=",", skiprows=1)
        assert csv.shape[1] == 8
        assert "servoj(" in (out / f"setup{k}_program.script").read_text()


def no_outputs(tmp_path):
    return not (tmp_path / "out").exists() and not list(tmp_path.glob(".inspectsdk-*"))


def test_missing_file(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "nope.stl"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "nope.stl" in err and "no such file" in err and "Traceback" not in err
    assert no_outputs(tmp_path)


def test_unsupported_format(tmp_path, capsys):
    path = tmp_path / "part.dwg"
    path.write_text("AC1032")
    assert main(["plan", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "'dwg' is not supported" in capsys.readouterr().err
    assert no_outputs(tmp_path)


def test_unknown_robot(tmp_path, capsys):
    code = main(
        [
            "plan",
            "pen_holder",
            "--policy",
            "straight",
            "--n-points",
            "64",
            "--robot",
            "ur3x",
            "--no-report",
            "--out",
            str(tmp_path / "out"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "'ur3x'" in err and "Did you mean: ur3e" in err
    assert no_outputs(tmp_path)


@pytest.mark.parametrize(
    ("pose", "message"),
    [
        ("2.0,0,0", "2 pass ends lie beyond its reach"),  # refused before planning
        ("0.8,0,0", "not reachable by the ur3e"),  # within the bound, but IK fails
    ],
)
def test_unreachable_plan(tmp_path, capsys, pose, message):
    code = main(
        [
            "plan",
            "pen_holder",
            "--policy",
            "straight",
            "--n-points",
            "64",
            "--part-pose",
            pose,
            "--passes",
            "default",
            "--no-report",
            "--out",
            str(tmp_path / "out"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert message in err
    assert no_outputs(tmp_path)


@pytest.mark.parametrize(
    "cmd", [["--help"], ["plan", "--help"], ["train", "--help"], ["parts", "--help"]]
)
def test_help(cmd):
    r = run(*cmd)
    assert r.returncode == 0 and "usage: inspectsdk" in r.stdout


def test_parts_list_and_export(tmp_path):
    r = run("parts", "list")
    assert r.returncode == 0 and "pen_holder" in r.stdout and "1440 × 1060 × 190 mm" in r.stdout
    r = run("parts", "export", "drone_body", str(tmp_path / "drone.stl"))
    assert r.returncode == 0
    from inspectsdk import load_part

    back = load_part(tmp_path / "drone.stl", units="mm")
    np.testing.assert_allclose(back.extents, [0.35, 0.095, 0.065], atol=1e-6)
    assert back.is_watertight


def test_robots_lists_what_is_installed(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert "ur3e" in out and "panda" in out and "pinocchio" in out and "placo" in out
    assert "embree" in out and "pybullet" in out


def test_evaluate_prints_and_writes_the_figures(tmp_path, capsys):
    path = tmp_path / "figures.json"
    code = main(
        [
            "evaluate",
            "pen_holder",
            "--policy",
            "feedback",
            "--policy",
            "straight",
            "--policy",
            "preview",
            "--n-points",
            "64",
            "--json",
            str(path),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "feedback" in out and "straight" in out
    data = json.loads(path.read_text())
    assert data["straight"]["distance_mae_mm"] > data["feedback"]["distance_mae_mm"] > 0
    assert "preview" in out and 0 < data["preview"]["distance_mae_mm"] < 5.0
    assert data["preview"]["orientation_mae_deg"] < data["straight"]["orientation_mae_deg"]


def test_evaluate_pitch_smoothing(tmp_path, capsys):
    """--pitch-smoothing reaches plan_passes; a bad one is refused before any work."""
    part = isk.parts.get("pen_holder")
    figures = {}
    for sigma in ("0", "2"):
        path = tmp_path / f"s{sigma}.json"
        args = ["evaluate", "pen_holder", "--policy", "feedback", "--n-points", "64"]
        assert main([*args, "--pitch-smoothing", sigma, "--json", str(path)]) == 0
        figures[sigma] = json.loads(path.read_text())["feedback"]
        plan = isk.plan_passes(
            part, isk.default_passes(part), policy="feedback", pitch_smoothing=float(sigma)
        )
        m = isk.evaluate(part, plan, isk.SensorSpec(n_points=64), seed=0)
        assert figures[sigma]["orientation_mae_deg"] == pytest.approx(m.orientation_mae_deg)
    assert figures["0"]["orientation_mae_deg"] != figures["2"]["orientation_mae_deg"]
    capsys.readouterr()
    for bad in ("-1", "nan", "x"):
        with pytest.raises(SystemExit) as exc:
            main(["evaluate", "pen_holder", "--pitch-smoothing", bad])
        assert exc.value.code == 2
        assert "--pitch-smoothing" in capsys.readouterr().err


def test_evaluate_unknown_policy(capsys):
    assert main(["evaluate", "pen_holder", "--policy", "bogus", "--n-points", "64"]) == 2
    assert "unknown policy" in capsys.readouterr().err


def test_plan_direction(tmp_path, capsys):
    args = ["plan", "pen_holder", "--policy", "straight", "--robot", "none", "--no-report"]
    args += ["--n-points", "64", "--out", str(tmp_path / "out"), "--passes", "centre"]
    assert main([*args, "--direction", "y"]) == 0
    assert "1 passes along (0, 1, 0)" in capsys.readouterr().out
    assert main([*args, "--direction", "-1,0,0"]) == 0  # a minus sign, no option
    assert "1 passes along (-1, 0, 0)" in capsys.readouterr().out
    assert main([*args, "--direction", "0,0,0"]) == 2
    assert "--direction wants x, y or dx,dy,dz" in capsys.readouterr().err
    assert main([*args, "--direction", "0,0,1"]) == 2  # along the approach
    assert "parallel to approach" in capsys.readouterr().err
    assert main([*args[:-2], "--direction", "x"]) == 2  # the coverage layout has its own
    assert "--direction sets --passes boustrophedon or centre" in capsys.readouterr().err
    assert main([*args, "--fill", "2"]) == 2  # fill passes fill a coverage plan
    assert "--fill fills a --passes coverage plan, not centre" in capsys.readouterr().err


def test_plan_coverage_passes(tmp_path, capsys):
    """--passes coverage lays passes from several views; the summary and metrics.json say
    how much of what the sensor can see was covered, and what was missed and why."""
    mesh = trimesh.creation.box(extents=(150.0, 150.0, 150.0))  # mm
    mesh.apply_translation([0, 0, 75.0])
    path = tmp_path / "cube.stl"
    mesh.export(path)
    out = tmp_path / "out"
    args = ["plan", str(path), "--passes", "coverage", "--robot", "none", "--no-compare"]
    assert main([*args, "--n-points", "256", "--out", str(out), "--fill", "1"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"cube: \d+ fill passes over what the scan left uncovered", text)
    assert re.search(r"coverage passes: \d+ passes from [3-9] views", text)
    assert "(default (roll and way per pass))" in text  # each pass with the roll or not, each way
    assert "surface coverage" in text and "of the visible region" in text
    m = json.loads((out / "metrics.json").read_text())
    assert m["surface_coverage"] > 0.9
    assert set(m["uncovered_m2"]) == set(isk.coverage.REASONS)
    assert (out / "coverage.png").stat().st_size > 10_000
    assert "surface coverage" in (out / "report.html").read_text()


def test_plan_and_evaluate_on_the_pybullet_backend(tmp_path, capsys):
    """--backend picks the ray caster that plans and scores; an unknown one is refused first."""
    mesh = trimesh.creation.box(extents=(120.0, 60.0, 30.0))  # mm
    mesh.apply_translation([0, 0, 15.0])
    path = tmp_path / "block.stl"
    mesh.export(path)
    args = ["--robot", "none", "--no-report", "--n-points", "64", "--policy", "feedback"]
    for backend in ("embree", "pybullet"):
        out = tmp_path / backend
        assert main(["plan", str(path), *args, "--backend", backend, "--out", str(out)]) == 0
    m = {b: json.loads((tmp_path / b / "metrics.json").read_text()) for b in ("embree", "pybullet")}
    assert m["pybullet"]["backend"] == "pybullet" and m["embree"]["backend"] == "embree"
    # two casters of one flat block: the same plan within a micrometre, the same scan
    assert m["pybullet"]["n_profiles"] == m["embree"]["n_profiles"]
    assert abs(m["pybullet"]["distance_mae_mm"] - m["embree"]["distance_mae_mm"]) < 1e-3
    capsys.readouterr()
    assert main(["plan", str(path), *args, "--backend", "optix", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "optix" in err and "embree" in err and "pybullet" in err
    assert not (tmp_path / "x").exists()
    code = main(
        ["evaluate", str(path), "--policy", "feedback", "--n-points", "64", "--backend", "pybullet"]
    )
    assert code == 0 and "pybullet" in capsys.readouterr().out


def test_train_refuses_an_unknown_backend_before_training(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    assert main(["train", "--backend", "nope", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "nope" in err and "embree" in err
    assert not (tmp_path / "run").exists()


def test_train_seeds_are_checked_before_training(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    run = str(tmp_path / "run")
    with pytest.raises(SystemExit) as exc:  # argparse: not a list of distinct seeds
        main(["train", "--seeds", "0,0", "--out", run])
    assert exc.value.code == 2 and "distinct" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # one seed or several, not both
        main(["train", "--seed", "1", "--seeds", "0,1", "--out", run])
    capsys.readouterr()
    assert main(["train", "--seeds", "0,1", "--selection", "none", "--out", run]) == 2
    assert "selection" in capsys.readouterr().err
    assert main(["train", "--no-ray", "--out", run]) == 2  # --no-ray goes with --seeds
    assert "--seeds" in capsys.readouterr().err
    assert not (tmp_path / "run" / "seed0").exists()


def test_the_table_in_the_part_frame():
    """``--table-z`` and an upright ``--part-pose`` put the table's plane in the part frame
    for the planner and the layout; a tilted pose leaves it at the part's lowest point. A
    table top above the part's lowest point is refused."""
    from scipy.spatial.transform import Rotation

    from inspectsdk.cli.plan import floor_z
    from inspectsdk.errors import InspectError
    from inspectsdk.testing import box_part

    part = box_part((0.1, 0.1, 0.04), (0.0, 0.0, -0.01))  # its lowest point at z = -0.03
    T = np.eye(4)
    T[:3, 3] = (0.4, -0.1, 0.05)
    T[:3, :3] = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    assert floor_z(0.02, T, part) == pytest.approx(-0.03)
    with pytest.raises(InspectError, match="table top lies 10 mm above the part's lowest"):
        floor_z(0.03, T, part)
    assert floor_z(0.0, None, part) is None
    T[:3, :3] = Rotation.from_euler("x", 20, degrees=True).as_matrix()
    assert floor_z(0.0, T, part) is None
