"""The sweep's folder: its manifest and its append-only results file.

``sweep.json`` (schema ``ffc.sweep/1``) names the population: a fingerprint
of the ordered case ids and a description of the sweep. A folder holding
another sweep is refused, so results of two populations never mix.

``cases.jsonl`` gets one line per finished case (see :mod:`ffc.sweep.rows`),
written as the case finishes, flushed and fsync'd: a sweep killed at any
moment keeps every case it had finished. A row whose case id is already in
the file is not written again (a task that Dask ran twice, a resumed sweep),
so every case appears once. On opening, a last line cut short by a crash
(no newline) is dropped and the case runs again. The file is locked while a
sweep writes into it (POSIX ``flock``): two sweeps cannot share a folder at
the same time.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from ffcore.atomic import write_text_atomic
from ffcore.sampling import canonical

from ..outdir import check_writable
from .rows import ROW_SCHEMA
from .spec import Case, SweepError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock, one sweep per folder is then the user's care
    fcntl = None

__all__ = ["ResultStore", "fingerprint", "MANIFEST", "RESULTS", "SCHEMA"]

SCHEMA = "ffc.sweep/1"
MANIFEST = "sweep.json"
RESULTS = "cases.jsonl"


def fingerprint(cases: list[Case]) -> str:
    """Hash of the ordered case ids: what the population is."""
    return hashlib.sha256(canonical([c.case_id for c in cases]).encode()).hexdigest()[:16]


class ResultStore:
    """Open (or create) the results of a sweep in `folder`.

    Attributes
    ----------
    rows : dict
        case id -> row, every case finished so far (the latest row of a case wins).
    dropped : int
        Lines of the file that could not be read (a line cut short by a crash).
    """

    def __init__(self, folder: str | os.PathLike, cases: list[Case], description: dict):
        self.folder = check_writable(folder)
        self.path = self.folder / RESULTS
        self.ids = {c.case_id for c in cases}
        manifest = {"schema": SCHEMA, "fingerprint": fingerprint(cases), "cases": len(cases),
                    "sweep": description}
        mpath = self.folder / MANIFEST
        if mpath.exists():
            self._check_manifest(mpath, manifest, cases)
        elif self.path.exists():
            raise SweepError(f"folder {str(self.folder)!r} holds {RESULTS} but no {MANIFEST}: it is not a sweep "
                             "folder this command wrote; use another --out")
        self._fh = open(self.path, "ab+")
        if fcntl is not None:
            try:
                fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                self._fh.close()
                raise SweepError(f"another sweep is writing into {str(self.folder)!r}; wait for it or use "
                                 "another --out") from None
        if not mpath.exists():
            write_text_atomic(mpath, json.dumps(manifest, indent=2) + "\n")
        self.rows, self.dropped = self._read()

    def _check_manifest(self, mpath: Path, manifest: dict, cases: list[Case]) -> None:
        try:
            old = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise SweepError(f"{str(mpath)!r} is corrupt ({exc}); use another --out") from None
        if not isinstance(old, dict) or old.get("schema") != SCHEMA:
            raise SweepError(f"{str(mpath)!r} is not a {SCHEMA} manifest; use another --out")
        if old.get("fingerprint") != manifest["fingerprint"]:
            raise SweepError(f"folder {str(self.folder)!r} holds the results of another sweep ({old.get('cases')} "
                             f"cases; this one has {len(cases)}, another population or other settings); "
                             "use another --out, or rerun the same sweep there to resume it")

    def _read(self) -> tuple[dict, int]:
        self._fh.seek(0)
        data = self._fh.read()
        rows, dropped = {}, 0
        end = data.rfind(b"\n") + 1
        if end < len(data):  # the last line was cut short: drop it, the case runs again
            self._fh.truncate(end)
            self._fh.flush()
            os.fsync(self._fh.fileno())
            dropped += 1
        for line in data[:end].splitlines():
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except ValueError:
                dropped += 1
                continue
            if isinstance(row, dict) and row.get("schema") == ROW_SCHEMA and row.get("case_id") in self.ids:
                rows[row["case_id"]] = row
        self._fh.seek(0, os.SEEK_END)
        return rows, dropped

    def add(self, row: dict, *, replace: bool = False) -> bool:
        """Append `row` (durably) unless its case is already recorded; True when written.

        With `replace` (``--retry-failed``) a recorded case gets a second row; the last one wins.
        """
        cid = row["case_id"]
        if cid not in self.ids:
            raise SweepError(f"row for case {cid!r}, which is not in this sweep")
        if cid in self.rows and not replace:
            return False
        line = json.dumps(row, allow_nan=False, separators=(",", ":")) + "\n"
        self._fh.write(line.encode("utf-8"))
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.rows[cid] = row
        return True

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()  # closing releases the lock

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False
