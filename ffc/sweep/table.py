"""The results table: one row per case, sorted by case index (CSV; Parquet where pyarrow is installed).

Columns: ``case_id``, ``index``, the swept parameters (in sweep order),
``outcome``, the last trial's ``settle_s`` / ``max_abs_error_m`` /
``rms_error_m``, ``trials``, ``error_type``, ``error``, ``stopped``, then per
trial k = 0..K: ``settle_s_k``, ``max_abs_error_m_k``, ``rms_error_m_k``
(empty / null where the case did not settle or did not reach trial k).
SI units. Floats are written with ``repr``: the shortest text that reads back
as the same number, so two tables are equal exactly when their numbers are.
Nothing of where or when a case ran is in the table (see ``cases.jsonl``).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Sequence

from ffcore.atomic import write_bytes_atomic, write_text_atomic

__all__ = ["table_columns", "write_csv", "write_parquet", "have_parquet"]

_FRONT = ("case_id", "index")
_RESULT = ("outcome", "settle_s", "holds", "max_abs_error_m", "rms_error_m", "trials", "error_type", "error",
           "stopped")
_PER_TRIAL = ("settle_s", "max_abs_error_m", "rms_error_m", "holds")


def table_columns(rows: Sequence[dict], swept: Sequence[str], n_trials: int) -> dict[str, list]:
    """Column name -> values (rows sorted by index)."""
    rows = sorted(rows, key=lambda r: r["index"])
    cols: dict[str, list] = {}
    for name in _FRONT:
        cols[name] = [r[name] for r in rows]
    for name in swept:
        cols[name] = [r["values"].get(name) for r in rows]
    for name in _RESULT:
        cols[name] = [r.get(name) for r in rows]
    for j, name in enumerate(_PER_TRIAL):
        for k in range(n_trials):
            cols[f"{name}_{k}"] = [r["history"][k][j] if k < len(r["history"]) and j < len(r["history"][k]) else None
                                   for r in rows]
    return cols


def _text(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(path: str | Path, cols: dict[str, list]) -> Path:
    """The table as CSV (header row), written whole or not at all."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(cols))
    for row in zip(*cols.values()):
        w.writerow([_text(v) for v in row])
    return write_text_atomic(path, buf.getvalue())


def have_parquet() -> bool:
    try:
        import pyarrow  # noqa: F401  (optional dependency)
    except ImportError:
        return False
    return True


def write_parquet(path: str | Path, cols: dict[str, list]) -> Path:
    """The table as Parquet (needs pyarrow), written whole or not at all."""
    import pyarrow as pa  # optional dependency: only called when have_parquet()
    import pyarrow.parquet as pq

    arrays = {}
    for name, values in cols.items():
        present = [v for v in values if v is not None]
        if present and all(isinstance(v, str) for v in present):
            typ = pa.string()
        elif present and all(isinstance(v, bool) for v in present):
            typ = pa.bool_()
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            typ = pa.int64()
        else:
            typ = pa.float64()
            values = [None if v is None else float(v) for v in values]
        arrays[name] = pa.array(values, type=typ)
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table(arrays), sink)
    return write_bytes_atomic(path, sink.getvalue().to_pybytes())
