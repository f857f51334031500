"""Result rows: what one case reports, as one JSON line of the results file.

Schema ``ffc.sweep-row/1``: ``case_id``, ``index``, ``values`` (the swept
parameters), ``outcome`` (one of :data:`OUTCOMES`), the last trial's
``settle_s`` / ``max_abs_error_m`` / ``rms_error_m`` (null when no trial ran
or the case did not settle), ``trials`` (played), ``error_type`` /
``error`` (failed cases), ``stopped`` (why the learning ended), ``history``
(per trial: [settle_s, max_abs_error_m, rms_error_m, holds], trial 0 = the
feedforward alone), ``holds`` (the last trial's settling time holds,
:mod:`ffcore.holds`) and ``run`` (host, pid, wall time: the only part that
depends on where and when the case ran; ``cpu_s`` is the case's CPU time in its worker).
"""

from __future__ import annotations

import math
import os
import socket
from dataclasses import dataclass, field

from .spec import Case

__all__ = ["TrialMetrics", "CaseResult", "make_row", "failed_row", "outcome_of", "OUTCOMES", "ROW_SCHEMA"]

OUTCOMES = ("settled", "not settled", "diverged", "failed")
ROW_SCHEMA = "ffc.sweep-row/1"


@dataclass(frozen=True)
class TrialMetrics:
    """One trial: settling time [s] (None: not settled), max and RMS of y - y* [m], whether it holds."""

    settle_s: float | None
    max_abs_error_m: float
    rms_error_m: float
    holds: bool | None = None

    @property
    def settled(self) -> bool:
        """Settled, and the settling holds (or was not judged)."""
        return self.settle_s is not None and self.holds is not False


def outcome_of(trials: list, stopped_by_guard: bool) -> str:
    """``diverged`` only when the guard stopped a case whose max error did not fall every trial; else by the
    last trial: ``settled`` (and holds) or ``not settled``."""
    errors = [t.max_abs_error_m for t in trials]
    fell = all(b < a for a, b in zip(errors, errors[1:]))
    if stopped_by_guard and not fell:
        return "diverged"
    return "settled" if trials and trials[-1].settled else "not settled"


@dataclass
class CaseResult:
    trials: list = field(default_factory=list)    # TrialMetrics, trial 0 = the feedforward alone
    outcome: str = "failed"
    stopped: str = ""
    error_type: str = ""
    error: str = ""


def make_row(case: Case, result: CaseResult, *, elapsed_s: float, cpu_s: float = 0.0) -> dict:
    """The results row of a case (schema ``ffc.sweep-row/1``)."""
    last = result.trials[-1] if result.trials else None
    return {
        "schema": ROW_SCHEMA,
        "case_id": case.case_id,
        "index": case.index,
        "values": dict(case.values),
        "outcome": result.outcome,
        "settle_s": _num(last.settle_s) if last else None,
        "holds": last.holds if last else None,
        "max_abs_error_m": _num(last.max_abs_error_m) if last else None,
        "rms_error_m": _num(last.rms_error_m) if last else None,
        "trials": len(result.trials),
        "error_type": result.error_type,
        "error": result.error,
        "stopped": result.stopped,
        "history": [[_num(t.settle_s), _num(t.max_abs_error_m), _num(t.rms_error_m), t.holds]
                    for t in result.trials],
        "run": {"host": socket.gethostname(), "pid": os.getpid(), "elapsed_s": round(elapsed_s, 6),
                "cpu_s": round(cpu_s, 6)},
    }


def failed_row(case: Case, exc: BaseException, *, elapsed_s: float = 0.0) -> dict:
    """The row of a case whose worker could not return one (the worker died, the task was lost)."""
    return make_row(case, CaseResult(outcome="failed", error_type=type(exc).__name__, error=str(exc)),
                    elapsed_s=elapsed_s)


def _num(x):
    """JSON-safe number: None for None and non-finite values."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None

