"""One case, as a worker runs it: the feedforward trial, then the learning trials.

:func:`run_case` never raises for a failing case: an exception anywhere (a
design that cannot be computed, a plant that cannot be built, an FMU call
that fails) becomes outcome ``failed`` with the exception's type and message,
beside the trials that completed before it. Outcomes:

``settled``
    the last trial played settles into the +-epsilon band (settling time
    recorded) and the settling holds (:mod:`ffcore.holds`: the built-in plant
    plays each command until that is known; a vendor FMU's trial must be long
    enough);
``not settled``
    it does not, or its settling does not hold;
``diverged``
    the divergence guard of :func:`ffcore.ilc.learn` stopped the learning
    (the error grew for ``patience`` trials in a row) and the max error did
    not fall every trial; the vendor-FMU runner applies the same guard with
    the same defaults;
``failed``
    an exception, recorded as ``error_type`` and ``error``.

Everything a case computes comes from the case itself (its plant parameters,
its noise seed, its settings): never from the worker, the order or the time.
The ``run`` block of a row (worker host, process id, wall time) is the only
part that differs from one run to another, and it is not part of the table.

The built-in plant runs in-process with ffcore (the same set-up as
:func:`ffc.learning.run_learning`, with the trial length a setting);
vendor-FMU cases run through :mod:`ffc.sweep.fmuplant`, imported only then
(fmpy is an optional dependency).
"""

from __future__ import annotations

import time

from ffcore import ContinuousModel
from ffcore.ilc import ILCOptions
from ffcore.ilc_methods import LearningLaw
from ffcore.limits import DriveLimits
from ffcore.modelfile import parse_model
from ffcore.plant import PhysicalPlant, PlantParams
from ffcore.sampling import canonical
from ffcore.session import LearningSession, SessionConfig
from ffcore.trial_update import learn_on_plant

from .rows import CaseResult, TrialMetrics, make_row, outcome_of
from .spec import Case

__all__ = ["run_case", "session_config"]


def run_case(case: Case, assets: dict | None = None) -> dict:
    """Run `case`; return its results row (a JSON-ready dict). `assets`: FMU sha256 -> bytes or a local path."""
    t0, c0 = time.perf_counter(), time.process_time()
    result = CaseResult()
    try:
        if case.kind == "builtin":
            _run_builtin(case, result)
        else:
            from .fmuplant import run_fmu_case  # fmpy is needed for FMU cases only

            run_fmu_case(case, assets or {}, result)
    except Exception as exc:  # a case that raises is a result, not the end of the sweep
        result.outcome, result.error_type, result.error = "failed", type(exc).__name__, str(exc)
    return make_row(case, result, elapsed_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0)


def session_config(case: Case) -> SessionConfig:
    """The learning session of a case (the controller FMU builds the same one from its parameters)."""
    s = case.settings
    return SessionConfig(
        model=parse_model(case.model), profile_kind=s["profile"], length_m=s["length_m"], v_max_m_s=s["v_max_m_s"],
        a_max_m_s2=s["a_max_m_s2"], j_max_m_s3=s["j_max_m_s3"] if s["profile"] == "scurve" else None,
        epsilon_m=s["epsilon_m"], initial=s["design"], reference=s["reference"], reference_shift=None,
        alpha=s["alpha"] or None, sample_rate_hz=s["sample_rate_hz"], tail_s=s["tail_s"],
        hold_after_rest_s=s["hold_after_rest_s"], u_max_m=s["u_max_m"] or None, du_max_m_s=s["du_max_m_s"] or None,
        d2u_max_m_s2=s["d2u_max_m_s2"] or None, limits=s["limits"], final_value=s["final_value"])


_PREPARED: dict[str, tuple[LearningSession, ContinuousModel]] = {}


def _prepared(case: Case) -> tuple[LearningSession, ContinuousModel]:
    """Design, reference and model of a case's settings, built once per worker process.

    Keyed by the canonical text of the model and the settings: cases that differ
    only in their plant share it. Building them is deterministic, so the cache
    cannot change a result; the session is only read (learn() keeps its own command).
    """
    key = canonical({"model": case.model, "settings": case.settings})
    hit = _PREPARED.get(key)
    if hit is None:
        session = LearningSession(session_config(case))
        hit = (session, ContinuousModel.from_data(session.config.model))
        if len(_PREPARED) >= 16:
            _PREPARED.pop(next(iter(_PREPARED)))
        _PREPARED[key] = hit
    return hit


def _run_builtin(case: Case, result: CaseResult) -> None:
    s = case.settings
    session, cont = _prepared(case)
    plant = PhysicalPlant(cont, PlantParams(**case.plant))
    failures: list[Exception] = []
    dt = session.dt

    def trial(u, k):
        try:
            return plant.simulate(u, dt, trial=k).position
        except Exception as exc:
            failures.append(exc)
            raise

    c = session.config
    opts = ILCOptions(alpha=s["alpha"] or None, max_iterations=s["iterations"])
    run = learn_on_plant(trial, session.dmodel, session.initial_command, session.reference,
                         hold_from=session.hold_from, target=s["length_m"], epsilon=s["epsilon_m"], options=opts,
                         law=LearningLaw(method="gradient", alpha=session.alpha),
                         limits=DriveLimits(c.u_max_m, c.du_max_m_s, c.d2u_max_m_s2, c.limits),
                         final_value=c.final_value,
                         progress=lambda it, hold: result.trials.append(
                             TrialMetrics(it.settle_s, it.max_abs_error_m, it.rms_error_m, bool(hold.holds))))
    res = run.result
    result.stopped = res.stopped
    if failures:  # learn() ended the run on a plant failure and kept the trials before it
        exc = failures[-1]
        result.outcome, result.error_type, result.error = "failed", type(exc).__name__, str(exc)
    else:
        result.outcome = outcome_of(result.trials, res.stopped.startswith("diverging"))
