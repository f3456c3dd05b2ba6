"""The command line never loses a user's files, checks its arguments before heavy work, and
never calls an incomplete plan or an empty scan a success."""

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import trimesh

from inspectsdk.cli import EXIT_ERROR, EXIT_INCOMPLETE, EXIT_INTERRUPTED, EXIT_TERMINATED, main
from inspectsdk.outputs import MARKER

# the shipped tool end to end, with its default robot and plugins
pytestmark = pytest.mark.needs("inspectsdk_ur3e", "inspectsdk_pinocchio")

FAST = ["--passes", "default", "--policy", "feedback", "--n-points", "64", "--no-report"]


def tree(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.fixture
def block(tmp_path):
    """A 120 × 60 × 30 mm block in millimetres."""
    mesh = trimesh.creation.box(extents=(120.0, 60.0, 30.0))
    mesh.apply_translation([0, 0, 15.0])
    path = tmp_path / "block.stl"
    mesh.export(path)
    return path


def plan(*args):
    return main(["plan", *args])


def test_an_out_folder_of_user_files_is_refused_before_any_work(tmp_path, block, capsys):
    out = tmp_path / "mine"
    (out / "sub").mkdir(parents=True)
    (out / "notes.txt").write_text("keep me")
    (out / "sub" / "a.txt").write_text("and me")
    before = tree(out)
    assert plan(str(block), *FAST, "--out", str(out)) == EXIT_ERROR
    captured = capsys.readouterr()
    assert "did not write" in captured.err and "--force" in captured.err
    assert captured.out == ""  # refused before planning
    assert tree(out) == before


def test_out_dot_never_empties_the_current_folder(tmp_path, block, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = tree(tmp_path)
    assert plan(str(block), *FAST, "--out", ".") == EXIT_ERROR
    assert "did not write" in capsys.readouterr().err
    assert tree(tmp_path) == before


def test_force_writes_beside_the_users_files(tmp_path, block, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert plan(str(block), *FAST, "--robot", "none", "--out", str(out), "--force") == 0
    assert (out / "notes.txt").read_text() == "keep me"
    assert {"metrics.json", "scan.ply", MARKER} <= {p.name for p in out.iterdir()}


def test_a_rerun_replaces_only_its_own_outputs(tmp_path, block, capsys):
    out = tmp_path / "out"
    assert plan(str(block), *FAST, "--out", str(out)) == 0
    assert (out / "program.script").is_file()
    (out / "my_notes.txt").write_text("written after the first run")
    assert plan(str(block), *FAST, "--robot", "none", "--out", str(out)) == 0
    assert (out / "my_notes.txt").read_text() == "written after the first run"
    assert not (out / "program.script").exists()  # ours, and stale
    assert not [p for p in out.iterdir() if p.name.startswith(".inspectsdk-staging")]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--part-pose", "0.3,abc,0"], "--part-pose: wants x,y,z"),
        (["--part-pose", "0.3,0,nan"], "--part-pose: wants x,y,z"),
        (["--robot", "ur3x"], "Did you mean: ur3e"),
        (["--kinematics", "pinochio"], "Did you mean: pinocchio"),
        (["--policy", "bogus"], "unknown policy"),
        (["--policy", "missing.onnx"], "no such file"),
        (["--out", "/proc/inspectsdk-out"], "cannot write in /proc"),
        (
            ["--setups", "2", "--robot", "none"],
            "--setups splits the plan among a robot's placements",
        ),
        (["--setups", "2", "--part-pose", "0.3,0,0"], "--part-pose gives the one placement"),
    ],
)
def test_bad_arguments_are_refused_before_planning(tmp_path, block, capsys, args, message):
    out = tmp_path / "out"
    argv = [str(block), *FAST, "--out", str(out)]
    if "--policy" in args:
        argv = [str(block), "--n-points", "64", "--no-report", "--out", str(out)]
    assert plan(*argv, *args) == EXIT_ERROR
    captured = capsys.readouterr()
    assert message in captured.err and "Traceback" not in captured.err
    assert captured.out == ""
    assert not out.exists()


def test_out_naming_a_file(tmp_path, block, capsys):
    assert plan(str(block), *FAST, "--out", str(block)) == EXIT_ERROR
    assert "is a file, not a folder" in capsys.readouterr().err
    assert block.stat().st_size > 0


def test_a_part_beyond_the_robots_reach_is_refused_before_planning(capsys):
    args = ["plan", "car_door", "--passes", "default", "--robot", "ur3e", "--out", "/tmp/never"]
    assert main([*args, "--part-pose=-0.3,-0.13,0"]) == EXIT_ERROR
    captured = capsys.readouterr()
    assert "beyond its reach" in captured.err and "pass" in captured.err
    assert captured.out == ""  # nothing planned
    # as the CLI prints a placement: the value after a space, its minus sign no option
    assert main([*args, "--part-pose", "-0.3,-0.13,0"]) == EXIT_ERROR
    assert "beyond its reach" in capsys.readouterr().err


def standing_box(path, extents_mm):
    """An STL box [mm] standing on z = 0."""
    mesh = trimesh.creation.box(extents=extents_mm)
    mesh.apply_translation([0, 0, extents_mm[2] / 2])
    mesh.export(path)
    return path


def test_where_no_placement_works_allow_incomplete_takes_the_closest(tmp_path, capsys):
    # a block 365 mm tall: the UR3e reaches part of its top, from no placement all of it
    path = standing_box(tmp_path / "tall.stl", (400.0, 60.0, 365.0))
    out = tmp_path / "out"
    assert plan(str(path), *FAST, "--out", str(out)) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "no placement on the table lets the ur3e scan the plan" in err
    assert "--allow-incomplete takes the closest" in err
    assert "--setups 2" not in err  # one pass: nothing to split
    assert not out.exists()
    assert plan(str(path), *FAST, "--allow-incomplete", "--out", str(out)) == EXIT_INCOMPLETE
    said = capsys.readouterr().out
    assert "--allow-incomplete: the closest" in said and "--part-pose" in said
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "incomplete" and m["pass_status"] == ["unreachable"]
    assert "kept out" in m["stopped"][0] and len(m["T_base_part"]) == 4
    assert m["n_points"] > 0


def test_where_no_placement_works_two_setups_each_get_a_program(tmp_path, capsys):
    # a bar 1.1 m long: its passes across it reach past the UR3e from any one placement
    path = standing_box(tmp_path / "bar.stl", (1100.0, 40.0, 40.0))
    out = tmp_path / "out"
    raster = ["--passes", "boustrophedon", "--direction", "0,1,0", "--out", str(out)]
    assert plan(str(path), *FAST, *raster, "--setups", "1") == EXIT_ERROR
    assert "--setups 2 splits the plan in two setups" in capsys.readouterr().err
    reported = [a for a in FAST if a != "--no-report"]
    assert plan(str(path), *reported, *raster, "--setups", "2") == 0
    said = capsys.readouterr().out
    assert "setup 1, passes" in said and "setup 2, passes" in said
    assert re.search(r"^    tried pass(es)? [0-9, -]+: ", said, re.M)  # the search's progress
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "complete" and "T_base_part" not in m
    setups = m["setups"]
    assert sorted(setups[0]["passes"] + setups[1]["passes"]) == list(range(m["passes"]))
    assert not np.allclose(setups[0]["T_base_part"], setups[1]["T_base_part"])
    for k, s in enumerate(setups, 1):
        assert s["collisions"]["ok"] and s["motion_s"] > 0
        program = (out / f"setup{k}_program.script").read_text()
        assert "WARNING" not in program and "movej" in program
        assert program.startswith(f"# setup {k} of 2: the plan's pass")
        rows = (out / f"setup{k}_trajectory.csv").read_text().splitlines()
        assert float(rows[-1].split(",")[0]) == pytest.approx(s["motion_s"], abs=0.01)
    assert m["motion_s"] == pytest.approx(setups[0]["motion_s"] + setups[1]["motion_s"])
    assert not (out / "program.script").exists()
    # the report: each pass's setup, and each setup's robot and joints
    page = (out / "report.html").read_text()
    assert "<th>pass</th><th>setup</th>" in page and "ur3e, setup 2 at profile 0" in page
    assert (out / "setup1_joints.png").exists() and (out / "setup2_reachability.png").exists()


def test_place_where_no_placement_works_finds_one_per_setup(tmp_path, capsys):
    """``inspectsdk place --setups 2`` on the 1.1 m bar: no placement for the whole, one for
    each of two setups, each with its map and its working placements."""
    path = standing_box(tmp_path / "bar.stl", (1100.0, 40.0, 40.0))
    out = tmp_path / "out"
    raster = ["--passes", "boustrophedon", "--direction", "0,1,0", "--out", str(out)]
    fast = ["--policy", "feedback", "--n-points", "64", "--yaws", "2", "--top", "1"]
    assert main(["place", str(path), *fast, *raster, "--part-pose", "0.3,0,0,0,0,0",
                 "--setups", "2"]) == EXIT_ERROR  # fmt: skip
    assert "--part-pose starts the search from one" in capsys.readouterr().err
    assert main(["place", str(path), *fast, *raster, "--setups", "1"]) == EXIT_INCOMPLETE
    assert "no placement works" in capsys.readouterr().out
    assert main(["place", str(path), *fast, *raster, "--setups", "2"]) == 0
    said = capsys.readouterr().out
    assert "2 setups work" in said and said.count("--part-pose ") >= 2
    found = json.loads((out / "placements.json").read_text())
    assert found["working"] == [] and len(found["setups"]) == 2
    n = max(max(s["passes"]) for s in found["setups"]) + 1
    assert sorted(found["setups"][0]["passes"] + found["setups"][1]["passes"]) == list(range(n))
    for k, s in enumerate(found["setups"], 1):
        assert s["working"] and s["working"][0]["reachable"] == 1.0
        assert f"setup {k}, pass" in said and s["working"][0]["part_pose"] in said
        assert (out / f"setup{k}_reachability.png").stat().st_size > 0


def test_a_units_mistake_is_refused_at_once(tmp_path, block, capsys):
    out = tmp_path / "out"
    # millimetres read as metres: a 120 m block that would need thousands of passes
    assert plan(str(block), *FAST, "--units", "m", "--out", str(out)) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "120 m across" in err and "--units mm" in err and "--force-size" in err
    # metres read as millimetres (the default)
    small = tmp_path / "small.stl"
    trimesh.creation.box(extents=(0.12, 0.06, 0.03)).export(small)
    assert plan(str(small), *FAST, "--out", str(out)) == EXIT_ERROR
    assert "--units m" in capsys.readouterr().err
    assert not out.exists()


def test_too_many_profiles_are_refused_with_the_cause(tmp_path, block, capsys):
    code = plan(str(block), *FAST, "--max-profiles", "100", "--out", str(tmp_path / "o"))
    assert code == EXIT_ERROR
    assert "above --max-profiles 100" in capsys.readouterr().err


def test_an_empty_scan_exits_3_and_writes_no_program(tmp_path, capsys):
    small = tmp_path / "small.stl"
    trimesh.creation.box(extents=(0.12, 0.06, 0.03)).export(small)  # metres, read as mm
    out = tmp_path / "out"
    args = [str(small), *FAST, "--units", "mm", "--force-size", "--out", str(out)]
    assert plan(*args) == EXIT_INCOMPLETE
    captured = capsys.readouterr()
    assert "no valid point" in captured.out and "exit 3" in captured.err
    names = {p.name for p in out.iterdir()}
    assert "program.script" not in names and "trajectory.csv" not in names
    text = (out / "metrics.json").read_text()
    m = json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} in metrics.json"))
    assert m["status"] == "incomplete" and m["n_points"] == 0 and m["distance_mae_mm"] is None


def test_a_pass_that_goes_blind_exits_3_and_says_where(tmp_path, capsys):
    a = trimesh.creation.box(extents=(60.0, 60.0, 30.0))
    a.apply_translation([-50.0, 0.0, 15.0])
    b = a.copy()
    b.apply_translation([100.0, 0.0, 0.0])
    path = tmp_path / "two.obj"
    trimesh.util.concatenate([a, b]).export(path)
    out = tmp_path / "out"
    assert plan(str(path), *FAST, "--out", str(out)) == EXIT_INCOMPLETE
    captured = capsys.readouterr()
    assert "2 separate bodies" in captured.err  # a warning, one line
    assert "pass 0 stopped after" in captured.out and "saw no surface" in captured.out
    assert "program.script" not in {p.name for p in out.iterdir()}
    m = json.loads((out / "metrics.json").read_text())
    assert m["pass_status"] == ["blind"] and m["stopped"]


def test_the_ply_holds_every_point_with_its_normal_pass_and_profile(tmp_path, block, capsys):
    out = tmp_path / "out"
    assert plan(str(block), *FAST, "--robot", "none", "--out", str(out)) == 0
    m = json.loads((out / "metrics.json").read_text())
    ply = trimesh.load(out / "scan.ply", process=False)
    assert len(ply.vertices) == m["n_points"]
    head = (out / "scan.ply").read_bytes().split(b"end_header")[0].decode()
    assert "comment stride 1: every valid point" in head and "units" in head
    props = ("nx", "ny", "nz", "pass", "profile", "distance_error", "orientation_error", "merged")
    for prop in props:
        assert f" {prop}\n" in head
    assert set(np.unique(ply.metadata["_ply_raw"]["vertex"]["data"]["merged"])) <= {0, 1}
    assert f"{m['n_points']:,} points in scan.ply" in capsys.readouterr().out
    assert plan(str(block), *FAST, "--robot", "none", "--out", str(out), "--ply-stride", "8") == 0
    assert "thinned to every 8th ray" in capsys.readouterr().out
    head = (out / "scan.ply").read_bytes().split(b"end_header")[0].decode()
    assert "comment stride 8" in head


def test_parts_export_to_an_unknown_format_leaves_nothing(tmp_path, capsys):
    assert main(["parts", "export", "pen_holder", str(tmp_path / "x.xyz")]) == EXIT_ERROR
    assert "'xyz' is not supported" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_evaluate_json_to_an_unwritable_path_is_refused_first(capsys):
    code = main(["evaluate", "pen_holder", "--policy", "straight", "--json", "/proc/f.json"])
    assert code == EXIT_ERROR
    captured = capsys.readouterr()
    assert "cannot write in /proc" in captured.err and captured.out == ""


def test_n_points_zero_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan", "pen_holder", "--n-points", "0"])
    assert exc.value.code == 2
    assert "--n-points" in capsys.readouterr().err


def _bad_onnx(path, kind):
    from onnx import TensorProto, helper, save

    elem = TensorProto.DOUBLE if kind == "float64" else TensorProto.FLOAT
    shape = [7] if kind == "rank1" else [None, 7]
    inputs = [helper.make_tensor_value_info("obs", elem, shape)]
    if kind == "two_inputs":
        inputs.append(helper.make_tensor_value_info("h", TensorProto.FLOAT, [None, 7]))
    w = helper.make_tensor("W", elem, [7, 3], [0.0] * 21)
    nodes = [
        helper.make_node("MatMul", ["obs", "W"], ["a"]),
        helper.make_node("Cast", ["a"], ["act"], to=TensorProto.FLOAT),
    ]
    out = [helper.make_tensor_value_info("act", TensorProto.FLOAT, [*shape[:-1], 3])]
    model = helper.make_model(
        helper.make_graph(nodes, "g", inputs, out, initializer=[w]),
        opset_imports=[helper.make_opsetid("", 17)],
    )
    model.ir_version = 8
    save(model, str(path))


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("float64", "is tensor(double); a policy takes tensor(float)"),
        ("rank1", "has shape [7]; a policy takes (batch, observation)"),
        ("two_inputs", "has 2 inputs"),
    ],
)
def test_onnx_policies_of_the_wrong_signature(tmp_path, block, capsys, kind, message):
    model = tmp_path / f"{kind}.onnx"
    _bad_onnx(model, kind)
    out = tmp_path / "out"
    code = plan(str(block), "--policy", str(model), "--n-points", "64", "--out", str(out))
    assert code == EXIT_ERROR
    err = capsys.readouterr().err
    assert message in err and str(model) in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGINT, EXIT_INTERRUPTED), (signal.SIGTERM, EXIT_TERMINATED)]
)
def test_interrupted_runs_end_in_one_line_and_leave_nothing(tmp_path, sig, code):
    out = tmp_path / "door"
    proc = subprocess.Popen(
        [sys.executable, "-m", "inspectsdk", "plan", "car_door", "--robot", "none", "--out", out],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # as from a terminal: a shell's background job (`cmd &`) starts with Ctrl-C ignored
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    # wait until the planner is at work (its progress bar), then signal
    deadline = time.monotonic() + 120
    seen = ""
    while "plan:" not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += proc.stderr.read(1)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code
    assert "Traceback" not in err and "no output was changed" in err
    assert not out.exists()
    assert not list(tmp_path.glob(".inspectsdk-*"))


def test_a_signal_that_lands_in_a_compiled_loop_still_ends_as_that_signal(monkeypatch, capsys):
    """A signal that arrives while a numba loop runs comes out of its call as a SystemError
    caused by the signal's exception; the run ends as interrupted (or terminated), and any
    other error stays an internal one."""
    cli = sys.modules["inspectsdk.cli.main"]

    def landing(cause):
        def cmd(args):
            try:
                raise cause
            except BaseException as exc:
                raise SystemError("CPUDispatcher(<function plane_hits>) returned a result "
                                  "with an exception set") from exc  # fmt: skip

        return cmd

    for cause, code, word in (
        (KeyboardInterrupt(), EXIT_INTERRUPTED, "interrupted"),
        (cli._Terminated(), EXIT_TERMINATED, "terminated"),
    ):
        monkeypatch.setattr(cli, "cmd_parts", landing(cause))
        assert main(["parts", "list"]) == code
        err = capsys.readouterr().err
        assert f"inspectsdk: {word}; no output was changed" in err and "internal" not in err
    monkeypatch.setattr(cli, "cmd_parts", landing(ValueError("a bug")))
    assert main(["parts", "list"]) == 1
    assert "internal error: SystemError" in capsys.readouterr().err


def test_policy_actions_out_of_range_are_clipped_with_a_warning(box):
    import inspectsdk as isk
    from inspectsdk.errors import PolicyRangeWarning

    def loud(obs):
        return np.full((len(obs), 3), 1e6)

    with pytest.warns(PolicyRangeWarning, match=r"'loud' returned actions outside \[-1, 1\]"):
        isk.plan_passes(box, [isk.centre_pass(box)], isk.SensorSpec(n_points=64), policy=loud)


def test_policy_errors_name_the_file_not_a_repr(box):
    import inspectsdk as isk
    from inspectsdk.policy import DEFAULT_POLICY, OnnxPolicy, PolicyError, policy_name

    shipped = OnnxPolicy(DEFAULT_POLICY)
    assert policy_name(shipped) == str(DEFAULT_POLICY) and "object at" not in str(shipped)

    def broken(obs):
        return np.zeros((len(obs), 2))

    with pytest.raises(PolicyError, match=r"Policy 'broken': returned shape"):
        isk.plan_passes(box, [isk.centre_pass(box)], isk.SensorSpec(n_points=64), policy=broken)
    with pytest.raises(PolicyError, match=r"Policy '<lambda>': returned something that is not"):
        isk.plan_passes(
            box, [isk.centre_pass(box)], isk.SensorSpec(n_points=64), policy=lambda o: [[1], []]
        )
