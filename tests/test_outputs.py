"""Output folders: nothing inspectsdk did not write is ever deleted or overwritten."""

import json

import pytest

from inspectsdk.outputs import (
    MARKER,
    OutputError,
    OutputFolder,
    atomic_write,
    check_writable_file,
    dumps,
)


def tree(root):
    """{relative path: bytes} of every file under root."""
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def write_outputs(folder, names):
    with folder.staging() as stage:
        for n in names:
            (stage / n).write_text(f"{n} v2")


def test_a_new_folder_gets_the_files_and_a_marker(tmp_path):
    out = tmp_path / "a" / "b"
    write_outputs(OutputFolder(out), ["metrics.json", "scan.ply"])
    assert (out / "scan.ply").read_text() == "scan.ply v2"
    assert json.loads((out / MARKER).read_text())["files"] == ["metrics.json", "scan.ply"]
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "metrics.json", "scan.ply"]


def test_a_folder_of_user_files_is_refused_and_left_alone(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "data.csv").write_text("1,2")
    before = tree(tmp_path)
    with pytest.raises(OutputError, match=r"2 entries that inspectsdk did not write.*--force"):
        OutputFolder(tmp_path)
    assert tree(tmp_path) == before


def test_force_writes_beside_user_files_and_never_over_them(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    write_outputs(OutputFolder(tmp_path, force=True), ["metrics.json"])
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert (tmp_path / "metrics.json").is_file()
    # a user file of an output's name is not replaced, even with --force
    other = tmp_path / "other"
    other.mkdir()
    (other / "scan.ply").write_text("my scan")
    with pytest.raises(OutputError, match=r"would overwrite scan\.ply"):
        write_outputs(OutputFolder(other, force=True), ["scan.ply"])
    assert (other / "scan.ply").read_text() == "my scan"
    assert sorted(p.name for p in other.iterdir()) == ["scan.ply"]


def test_a_rerun_replaces_its_own_files_and_drops_the_stale_ones(tmp_path):
    write_outputs(OutputFolder(tmp_path / "o"), ["metrics.json", "program.script"])
    out = tmp_path / "o"
    (out / "mine.txt").write_text("added by the user later")
    write_outputs(OutputFolder(out), ["metrics.json"])  # no program this time
    assert (out / "metrics.json").read_text() == "metrics.json v2"
    assert not (out / "program.script").exists()  # ours, stale: removed
    assert (out / "mine.txt").read_text() == "added by the user later"
    assert json.loads((out / MARKER).read_text())["files"] == ["metrics.json"]


def test_a_failure_while_writing_changes_nothing(tmp_path):
    write_outputs(OutputFolder(tmp_path / "o"), ["metrics.json"])
    before = tree(tmp_path)
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)), OutputFolder(tmp_path / "o").staging() as stage:
            (stage / "metrics.json").write_text("half")
            raise exc
        assert tree(tmp_path) == before
    with pytest.raises(RuntimeError), OutputFolder(tmp_path / "new").staging() as stage:
        (stage / "x").write_text("half")
        raise RuntimeError
    assert not (tmp_path / "new").exists()  # a folder it made for nothing is removed


def test_files_and_unwritable_places_are_refused(tmp_path):
    (tmp_path / "f.txt").write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        OutputFolder(tmp_path / "f.txt")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        OutputFolder(tmp_path / "f.txt" / "sub")
    with pytest.raises(OutputError, match="cannot write in /proc"):
        OutputFolder("/proc/inspectsdk-out")  # not writable, not even for root
    with pytest.raises(OutputError, match="is a folder"):
        check_writable_file(tmp_path)
    with pytest.raises(OutputError, match="cannot write in /proc"):
        check_writable_file("/proc/figures.json")
    assert tree(tmp_path) == {"f.txt": b"x"}


def test_strict_json_has_no_nan():
    text = dumps({"a": float("nan"), "b": [1.0, float("inf")], "c": 2})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c}")) == {
        "a": None,
        "b": [1.0, None],
        "c": 2,
    }


def test_atomic_write_leaves_no_temporary_file_on_failure(tmp_path):
    target = tmp_path / "x.json"
    target.write_text("old")

    def fail(f):
        f.write("partial")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, fail)
    assert tree(tmp_path) == {"x.json": b"old"}
