"""Output folders that never lose a user's files. In use::

    folder = OutputFolder("out/pen_holder")          # checked now: before any heavy work
    with folder.staging() as stage:                  # a hidden folder inside it
        (stage / "metrics.json").write_text(...)
    # on success each staged file replaces its namesake (os.replace), one by one; on any
    # failure, Ctrl-C or SIGTERM the staging folder is removed and nothing else is touched

An output folder carries a marker file (:data:`MARKER`) that lists the files inspectsdk wrote
there. A later run replaces those files, and removes those of them it no longer writes; it
never deletes or overwrites any other file. A folder that exists, is not empty and has no
marker is refused unless ``force=True``, and even then only files of other names may be there.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from ._version import __version__
from .errors import SubjectError

#: The marker file an inspectsdk output folder carries (JSON: ``{"files": [...]}``).
MARKER = ".inspectsdk-output.json"
_STAGING_PREFIX = ".inspectsdk-staging-"


class OutputError(SubjectError, OSError):
    """An output path cannot be used: the path and what is wrong with it."""

    label, subject_attr = "Output", "path"


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None, so that ``json.dumps(...,
    allow_nan=False)`` writes strict JSON (NaN and infinity are not JSON: they become null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    return value


def dumps(value: Any) -> str:
    """Strict JSON text of ``value`` (:func:`strict_json`), indented, with a final newline."""
    return json.dumps(strict_json(value), indent=2, allow_nan=False) + "\n"


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write (by a library that takes a path), renamed
    to ``path`` when the block ends without error; on an error (or a signal) it is removed
    and ``path`` itself is never touched."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600 files
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write(path: Path, write: Callable[[IO[Any]], object], binary: bool = False) -> None:
    """Write ``path`` through a temporary file beside it, then rename: a failure (or a
    signal) never leaves a half-written file, and never touches ``path`` itself."""
    with atomic_path(path) as tmp, open(tmp, "wb" if binary else "w") as f:
        write(f)


def check_writable_file(path: str | os.PathLike[str], what: str = "output file") -> Path:
    """Raise :class:`OutputError` unless a file can be written at ``path`` (its folder
    exists or can be made, and is writable; ``path`` is not a folder). Creates nothing."""
    p = Path(path)
    if p.is_dir():
        raise OutputError(str(p), f"is a folder; the {what} must be a file path")
    folder = _first_existing(p.parent)
    if not folder.is_dir():
        raise OutputError(str(p), f"{folder} is a file, not a folder")
    _probe(folder, str(p))
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputError(str(p), "the file exists and is not writable")
    return p


def _first_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe(folder: Path, what: str) -> None:
    """Raise :class:`OutputError` unless a file can be made in ``folder`` (made, then
    removed: permission bits alone do not tell, for root or on a read-only file system)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".inspectsdk-probe-", dir=folder)
    except OSError as exc:
        raise OutputError(what, f"cannot write in {folder}: {exc.strerror}") from exc
    os.close(fd)
    os.unlink(probe)


class OutputFolder:
    """A folder that inspectsdk writes its outputs into without touching anything else.

    Checks the folder when built (raises :class:`OutputError`): it must not be a file, must
    be writable (or creatable), and must be new, empty, or an earlier inspectsdk output (it
    carries :data:`MARKER`), unless ``force``. Nothing is created until :meth:`staging`.
    """

    def __init__(self, path: str | os.PathLike[str], force: bool = False):
        self.path = Path(path)
        self.force = force
        p = self.path
        if p.exists() and not p.is_dir():
            raise OutputError(str(p), "is a file, not a folder")
        if p.is_dir():
            _probe(p, str(p))
            self.previous = self._read_marker()
            theirs = sorted(
                e.name
                for e in p.iterdir()
                if e.name != MARKER
                and not e.name.startswith(_STAGING_PREFIX)
                and e.name not in self.previous
            )
            if theirs and not self.previous and not force:
                shown = ", ".join(theirs[:5]) + (", …" if len(theirs) > 5 else "")
                raise OutputError(
                    str(p),
                    f"the folder holds {len(theirs)} "
                    f"{'entry' if len(theirs) == 1 else 'entries'} that inspectsdk did not write "
                    f"({shown}); choose a new or empty folder, or pass --force to write "
                    "beside them (inspectsdk never deletes or overwrites files it did not write)",
                )
            self.foreign = set(theirs)
        else:
            parent = _first_existing(p.parent)
            if not parent.is_dir():
                raise OutputError(str(p), f"{parent} is a file, not a folder")
            _probe(parent, str(p))
            self.previous = set()
            self.foreign = set()

    def _read_marker(self) -> set[str]:
        marker = self.path / MARKER
        if not marker.is_file():
            return set()
        try:
            files = json.loads(marker.read_text()).get("files", [])
        except (OSError, ValueError, AttributeError):
            return set()
        ok = [f for f in files if isinstance(f, str) and "/" not in f]
        return {f for f in ok if f not in ("", ".", "..", MARKER)}

    @contextlib.contextmanager
    def staging(self) -> Iterator[Path]:
        """A fresh hidden folder inside the output folder to write into; on a clean exit,
        :meth:`commit` moves its files into place; on any exception (Ctrl-C and SIGTERM
        included, see :func:`inspectsdk.cli.main`) it is removed and nothing else changes."""
        created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(str(self.path), f"cannot create it: {exc.strerror}") from exc
        try:
            stage = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=self.path))
        except OSError as exc:
            raise OutputError(str(self.path), f"cannot write there: {exc.strerror}") from exc
        try:
            yield stage
            self.commit(stage)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
            if created and not any(self.path.iterdir()):
                self.path.rmdir()

    def commit(self, stage: Path) -> list[str]:
        """Move the staged files into the folder, each by ``os.replace``; remove the files of
        an earlier run that this one did not write; update the marker. Returns the names."""
        names = sorted(e.name for e in stage.iterdir())
        clash = sorted(set(names) & self.foreign)
        if clash:
            raise OutputError(
                str(self.path),
                f"would overwrite {', '.join(clash)}, which inspectsdk did not write; move "
                "them or choose another folder",
            )
        for n in names:
            if (stage / n).is_dir():
                raise OutputError(str(stage / n), "staged outputs must be files")
        # the marker first, listing old and new files: an interruption leaves no file of ours
        # unlisted
        self._write_marker(self.previous | set(names))
        for n in names:
            os.replace(stage / n, self.path / n)
        for stale in sorted(self.previous - set(names)):
            target = self.path / stale
            if target.is_file() or target.is_symlink():
                target.unlink()
        self._write_marker(set(names))
        self.previous = set(names)
        return names

    def _write_marker(self, files: set[str]) -> None:
        data = {"written_by": f"inspectsdk {__version__}", "files": sorted(files)}
        atomic_write(self.path / MARKER, lambda f: f.write(dumps(data)))
