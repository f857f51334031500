"""Output folders and files: checked before a command runs, results whole or not at all.

* :func:`check_writable` (a folder) and :func:`check_file` (a file) refuse, with
  one line naming the path, what cannot be written: a read-only folder, a file
  where a folder should be, a folder where a file should be.
* :func:`claimed`: the command line checks every output a command declares
  (``set_defaults(outputs=...)``) before the command runs, and afterwards
  removes the folders it created that are still empty (a failed run leaves no
  empty output folder behind).
* :class:`StagedOutput`: files are written into a hidden staging folder beside
  the destination and moved into place only when everything has been
  produced; a failure removes the staging folder and leaves the destination as
  it was.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterable, Iterator

from ffcore.errors import FFCoreError

__all__ = ["OutputError", "StagedOutput", "check_writable", "check_file", "claimed", "FOLDER", "FILE"]

#: the kinds of output a command declares
FOLDER, FILE = "folder", "file"


class OutputError(FFCoreError, OSError):
    """An output folder or file cannot be written."""


def check_writable(path: str | os.PathLike) -> Path:
    """Create `path` (a folder) if needed and check that files can be written in it."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"output folder {str(path)!r} is a file; expected a folder (or a name that does not exist)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".ffc-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"output folder {str(path)!r} cannot be written: {exc.strerror or exc}") from exc
    return path


def check_file(path: str | os.PathLike) -> Path:
    """Check that the file `path` can be written: not a folder, its folder writable (created if needed)."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"output file {str(path)!r} is a folder; expected a file name")
    check_writable(path.parent if str(path.parent) else Path("."))
    return path


def _missing(path: Path) -> list[Path]:
    """`path` and those of its parents that do not exist yet, deepest first."""
    out = []
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


@contextlib.contextmanager
def claimed(outputs: Iterable[tuple[str | os.PathLike, str]]) -> Iterator[None]:
    """Check `outputs` ((path, :data:`FOLDER` or :data:`FILE`) pairs) and clean up after the run.

    Every folder is checked (created if needed) and every file's folder, before the
    body runs; afterwards -- success, failure or interruption -- the folders created
    here that are still empty are removed again.
    """
    created: list[Path] = []
    try:
        for path, kind in outputs:
            if kind not in (FOLDER, FILE):
                raise ValueError(f"output kind {kind!r} is unknown; expected {FOLDER!r} or {FILE!r}")
            folder = Path(path) if kind == FOLDER else (Path(path).parent if str(Path(path).parent) else Path("."))
            created += _missing(folder)
            check_writable(path) if kind == FOLDER else check_file(path)
        yield
    finally:
        for d in created:  # deepest first; a folder that received anything stays
            try:
                d.rmdir()
            except OSError:
                pass


class StagedOutput:
    """Context manager: ``with StagedOutput(dir) as stage: write into stage.path``."""

    def __init__(self, dest: str | os.PathLike):
        self.dest = check_writable(dest)
        self.path: Path | None = None

    def __enter__(self) -> "StagedOutput":
        self.path = Path(tempfile.mkdtemp(dir=self.dest, prefix=".staging-"))
        return self

    def file(self, relative: str) -> Path:
        p = self.path / relative
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if exc_type is None:
                for src in sorted(self.path.rglob("*")):
                    if src.is_file():
                        target = self.dest / src.relative_to(self.path)
                        target.parent.mkdir(parents=True, exist_ok=True)
                        os.replace(src, target)
        finally:
            shutil.rmtree(self.path, ignore_errors=True)
        return False
