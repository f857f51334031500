"""Output folders that receive results whole or not at all.

Files are written into a hidden staging folder beside the destination and
moved into place only when everything has been produced; a failure removes
the staging folder and leaves the destination as it was.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from ffcore.errors import FFCoreError

__all__ = ["OutputError", "StagedOutput", "check_writable"]


class OutputError(FFCoreError, OSError):
    """An output folder or file cannot be written."""


def check_writable(path: str | os.PathLike) -> Path:
    """Create `path` (a folder) if needed and check that files can be written in it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".ffc-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"output folder {str(path)!r} cannot be written: {exc.strerror or exc}") from exc
    return path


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
