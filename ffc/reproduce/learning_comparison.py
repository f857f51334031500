"""Learning toward the optimum, and the update laws compared on mismatched stages.

**The task** (issue: learning toward the LP optimum). The LP of
:func:`ffcore.optimal.minimum_settling` gives the command with the smallest
settling time T* on the model. Played on the built-in stage it falls short
(friction near the end of the move, mode and delay mismatch); learning corrects
it toward y* = G u_LP. Goal: max |y - y*| < epsilon and settling into the
epsilon band by T* + 10 us on the stage.

**Why the reference comes from a tightened band.** An LP optimum sits on its
constraints: the 1 um optimum's output touches +-1 um at several samples after
T* and ends on the band edge. A learned output that is within anything short
of 1e-12 m of it leaves the band at one of those samples, so it cannot settle
by T* (measured: no law settles at all with it). The reference is therefore the
LP optimum for the band ``reference_fraction * epsilon`` (default 0.5 um),
which on the model settles in the epsilon band by T* + 10 us (one sample at
100 kHz) and leaves the rest of the band for the stage's tracking error.

**The comparison.** Every law of :data:`COMPARED` on the default stage and on
three mismatched ones (:func:`mismatched_plants`), from two starts: the LP's
command (the paper's architecture: a model-based feedforward plus a learned
correction) and zero input (learning the optimum from scratch, as the paper's
Fig. 14 run does for a half-sine). Per run: trials to max |y - y*| < epsilon,
trials to that and settling by T* + 10 us, the last trial's error and
settling, and whether the error 2-norm fell at every trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ffcore import ContinuousModel, DiscreteModel
from ffcore.errors import DesignError, FFCoreError
from ffcore.ilc import ILCOptions, ILCResult
from ffcore.ilc_methods import DEFAULT_Q_CUTOFF_HZ, LearningLaw, learn_with
from ffcore.metrics import first_applied, settling
from ffcore.optimal import OptimalResult, minimum_settling
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant, PlantParams
from ffcore.spec import HOLD_AFTER_REST_S, TAIL_S, Spec

from ..optimum import search_lps
from ..text import ms as _ms
from ..text import trial as _trial

__all__ = ["COMPARED", "Scenario", "Row", "Comparison", "reference_lp", "reference_spec", "optimal_scenario", "mismatched_plants",
           "run_law", "row_of", "compare", "for_reproduce", "TRIALS", "REFERENCE_FRACTION"]

#: the laws compared, by table name
COMPARED: dict[str, LearningLaw] = {
    "gradient (Algorithm 1)": LearningLaw(method="gradient"),
    "norm-optimal, w = 0.01": LearningLaw(method="norm-optimal", weight=0.01),
    "Gauss-Newton, 10 CG steps": LearningLaw(method="gauss-newton", inner_iterations=10),
    "CG across trials (PR+)": LearningLaw(method="cg"),
    f"norm-optimal + Q {DEFAULT_Q_CUTOFF_HZ / 1e3:g} kHz": LearningLaw(method="norm-optimal", weight=0.01,
                                                                 q_cutoff_hz=DEFAULT_Q_CUTOFF_HZ),
}

#: learning trials after the initial one, per start
TRIALS = {"LP command": 5, "zero input": 8}

#: reference band of the LP that gives y*, relative to epsilon
REFERENCE_FRACTION = 0.5


@dataclass(frozen=True, eq=False)
class Scenario:
    """Learning toward the optimum on one trial grid (SI units).

    Attributes
    ----------
    command : ndarray
        The reference LP's command on the trial grid (held after its end).
    reference : ndarray
        y* = G command.
    rest_index : int
        First sample from which y* is at rest (the end of the move).
    hold_from : int or None
        The correction is held from this sample (rest of y* + 3 ms).
    optimal_settle_s : float
        T*: the LP optimum for the epsilon band (certified, on the model).
    target_settle_s : float
        T* + 10 us: what learning has to reach on the stage.
    reference_band_m : float
        Band of the reference LP [m].
    reference_settle_s : float or None
        Settling of y* into the epsilon band.
    optimal : OptimalResult
        The epsilon-band LP (T*).
    reference_lp : OptimalResult
        The reference-band LP (y*).
    dt : float
    """

    command: np.ndarray
    reference: np.ndarray
    rest_index: int
    hold_from: int | None
    optimal_settle_s: float
    target_settle_s: float
    reference_band_m: float
    reference_settle_s: float | None
    optimal: OptimalResult
    reference_lp: OptimalResult
    dt: float


@dataclass(frozen=True)
class Row:
    """One learning run of the comparison."""

    start: str
    method: str
    plant: str
    trials: int                    # learning trials played after the initial one
    trials_to_1um: int | None      # first trial with max |y - y*| < epsilon
    trials_to_target: int | None   # ... and settled by T* + 10 us
    final_max_abs_error_m: float
    final_settle_s: float | None
    monotonic: bool                # error 2-norm fell at every trial
    monotonic_move: bool           # the 2-norm of y - y* during the move (before y* rests) fell at every trial
    largest_growth: float          # max over trials of ||e_k+1|| / ||e_k|| - 1 (<= 0 when monotonic)
    stopped: str
    error_norms_m: tuple[float, ...]

    def to_json(self) -> dict:
        return {"start": self.start, "method": self.method, "plant": self.plant, "trials": self.trials,
                "trials_to_1um": self.trials_to_1um, "trials_to_target": self.trials_to_target,
                "final_max_abs_error_m": self.final_max_abs_error_m, "final_settle_s": self.final_settle_s,
                "monotonic": self.monotonic, "monotonic_move": self.monotonic_move,
                "largest_growth": self.largest_growth, "stopped": self.stopped,
                "error_norms_m": list(self.error_norms_m)}


@dataclass(frozen=True, eq=False)
class Comparison:
    scenario: Scenario
    rows: list[Row]
    results: dict            # (start, method, plant) -> ILCResult

    def setup_json(self) -> dict:
        s = self.scenario
        return {"optimal_settle_s": s.optimal_settle_s, "target_settle_s": s.target_settle_s,
                "reference_band_m": s.reference_band_m, "reference_settle_s": s.reference_settle_s,
                "samples": int(s.reference.size), "rest_index": s.rest_index,
                "hold_from": s.hold_from,
                "trials": dict(TRIALS), "laws": {name: _law_json(law) for name, law in COMPARED.items()}}


def _law_json(law: LearningLaw) -> dict:
    return {"method": law.method, "weight": law.weight if law.method == "norm-optimal" else None,
            "inner_iterations": law.inner_iterations, "q_cutoff_hz": law.q_cutoff_hz}


def reference_lp(spec: Spec, dmodel: DiscreteModel, *, reference_fraction: float = REFERENCE_FRACTION,
                 guess_s: float | None = None) -> OptimalResult:
    """The LP optimum for the band `reference_fraction` * epsilon, whose model output is y*.

    `guess_s` (the epsilon-band optimum, say) only saves LPs (:func:`ffcore.optimal.minimum_settling`).
    """
    return search_lps(dmodel, reference_spec(spec, reference_fraction), guess_s=guess_s).result()


def reference_spec(spec: Spec, reference_fraction: float = REFERENCE_FRACTION) -> Spec:
    """`spec` with the reference LP's band, `reference_fraction` * epsilon: :func:`reference_lp` is
    ``ffc.optimum.search_lps(dmodel, reference_spec(spec), ...).result()`` (``ffc reproduce`` solves its LPs on
    the worker that imports neither scipy.signal nor this package, and verifies them here)."""
    return replace(spec, epsilon_m=reference_fraction * spec.epsilon_m)


def optimal_scenario(spec: Spec, dmodel: DiscreteModel, *, reference_fraction: float = REFERENCE_FRACTION,
                     optimal: OptimalResult | None = None, reference=None) -> Scenario:
    """The LP optimum T*, the reference LP (band `reference_fraction` * epsilon) and the trial grid.

    `optimal` may pass an already computed epsilon-band LP (``ffc reproduce``
    computes it for its own entry), `reference` a callable returning the
    reference LP, :func:`reference_lp` for the same `reference_fraction`
    (``ffc reproduce`` solves it on the other core and passes the future's
    ``result``). The trial lasts until the reference LP's
    command is held plus :data:`ffcore.spec.TAIL_S`; the correction is
    held from :data:`ffcore.spec.HOLD_AFTER_REST_S` after y* comes to rest,
    as in Section III.
    """
    opt = optimal or minimum_settling(dmodel, spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s,
                                      a_max=spec.a_max_m_s2)
    # the narrower band settles no earlier: the epsilon optimum is a close guess (same answer, fewer LPs)
    ref_lp = reference() if reference is not None else reference_lp(
        spec, dmodel, reference_fraction=reference_fraction, guess_s=opt.settle_s if opt.feasible else None)
    if not (opt.feasible and ref_lp.feasible):
        raise DesignError(f"no optimum to learn toward: {opt.message if not opt.feasible else ref_lp.message}")
    dt = dmodel.dt
    n = ref_lp.active_samples + int(math.ceil(TAIL_S / dt))
    u = ref_lp.command
    u = np.concatenate([u, np.full(n - u.size, u[-1])]) if u.size < n else u[:n].copy()
    ref = dmodel.simulate(u)
    rest = int(np.flatnonzero(np.abs(ref - ref[-1]) > 1e-3 * spec.epsilon_m)[-1]) + 1
    hold = rest + int(math.ceil(HOLD_AFTER_REST_S / dt))
    return Scenario(command=u, reference=ref, rest_index=rest, hold_from=hold if hold < n else None,
                    optimal_settle_s=opt.settle_s, target_settle_s=opt.settle_s + 10e-6,
                    reference_band_m=reference_fraction * spec.epsilon_m,
                    reference_settle_s=settling(ref, spec.length_m, spec.epsilon_m, dt, start=first_applied(u)).time_s,
                    optimal=opt, reference_lp=ref_lp, dt=dt)


def mismatched_plants(base: PlantParams = HARDWARE_LIKE, *, dt: float) -> dict[str, PlantParams]:
    """The default stage and three mismatched ones: friction doubled, 6.9 kHz mode +5 %, one-sample delay."""
    return {
        "default": base,
        "friction x2": base.with_values(coulomb_n=2 * base.coulomb_n, stribeck_n=2 * base.stribeck_n),
        "6.9 kHz mode +5 %": base.with_values(mode_frequency_shift=0.05),
        "1-sample delay": base.with_values(input_delay_s=dt),
    }


def run_law(scenario: Scenario, spec: Spec, dmodel: DiscreteModel, plant: PhysicalPlant, law: LearningLaw, *,
            start: str, trials: int) -> ILCResult:
    """One learning run from the LP command (``start="LP command"``) or from zero (``"zero input"``)."""
    if start not in TRIALS:
        raise ValueError(f"start {start!r} is unknown; expected one of {tuple(TRIALS)}")
    u0 = scenario.command if start == "LP command" else np.zeros_like(scenario.command)
    dt = dmodel.dt

    def trial(u, k):
        return plant.simulate(u, dt, trial=k).position

    return learn_with(trial, dmodel, u0, scenario.reference, target=spec.length_m, epsilon=spec.epsilon_m,
                      law=law, options=ILCOptions(max_iterations=trials, hold_from=scenario.hold_from))


def row_of(result: ILCResult, scenario: Scenario, spec: Spec, *, start: str, method: str, plant: str) -> Row:
    its = result.iterations
    eps = spec.epsilon_m
    limit = scenario.target_settle_s + 1e-3 * scenario.dt
    to_1um = next((i.iteration for i in its if i.max_abs_error_m < eps), None)
    to_target = next((i.iteration for i in its if i.max_abs_error_m < eps and i.settle_s is not None
                      and i.settle_s <= limit), None)
    norms = [i.error_norm for i in its]
    growth = max((b / a - 1.0 for a, b in zip(norms, norms[1:])), default=0.0)
    move = [float(np.linalg.norm(i.output[:scenario.rest_index] - scenario.reference[:scenario.rest_index]))
            for i in its]
    return Row(start=start, method=method, plant=plant, trials=its[-1].iteration, trials_to_1um=to_1um,
               trials_to_target=to_target, final_max_abs_error_m=its[-1].max_abs_error_m,
               final_settle_s=its[-1].settle_s, monotonic=bool(growth < 0.0),
               monotonic_move=all(b < a for a, b in zip(move, move[1:])), largest_growth=float(growth),
               stopped=result.stopped, error_norms_m=tuple(norms))


def compare(spec: Spec, model: ContinuousModel, dmodel: DiscreteModel, *, base: PlantParams = HARDWARE_LIKE,
            laws: dict[str, LearningLaw] | None = None, starts: dict[str, int] | None = None,
            plants: dict[str, PlantParams] | None = None, optimal: OptimalResult | None = None,
            reference=None, progress=print) -> Comparison:
    """Every law on every plant from every start (:data:`COMPARED`, :func:`mismatched_plants`, :data:`TRIALS`);
    `optimal` and `reference` as in :func:`optimal_scenario`."""
    laws = COMPARED if laws is None else laws
    starts = TRIALS if starts is None else starts
    plants = mismatched_plants(base, dt=dmodel.dt) if plants is None else plants
    progress("learning toward the optimum: LP optimum and reference")
    sc = optimal_scenario(spec, dmodel, optimal=optimal, reference=reference)
    rows, results = [], {}
    for pname, params in plants.items():
        plant = PhysicalPlant(model, params)
        for start, trials in starts.items():
            for mname, law in laws.items():
                res = run_law(sc, spec, dmodel, plant, law, start=start, trials=trials)
                row = row_of(res, sc, spec, start=start, method=mname, plant=pname)
                rows.append(row)
                results[(start, mname, pname)] = res
                progress(f"  {pname} / {start} / {mname}: 1 um at trial {_trial(row.trials_to_1um)}, "
                         f"target at {_trial(row.trials_to_target)}, last max|e| "
                         f"{row.final_max_abs_error_m * 1e6:.3f} um, settle {_ms(row.final_settle_s)}")
    return Comparison(scenario=sc, rows=rows, results=results)


def for_reproduce(spec: Spec, model: ContinuousModel, dmodel: DiscreteModel, base: PlantParams, *,
                  optimal: OptimalResult | None = None, reference=None, progress=print
                  ) -> tuple[Comparison | None, list[dict], dict]:
    """What ``ffc reproduce`` stores: (comparison, results.json rows, setup); `optimal` and `reference` as in
    :func:`optimal_scenario`.

    When the specification has no optimum (or the LP fails) the comparison is
    skipped: rows are empty and the setup says why.
    """
    try:
        comp = compare(spec, model, dmodel, base=base, optimal=optimal, reference=reference, progress=progress)
    except FFCoreError as exc:
        progress(f"learning comparison skipped: {exc}")
        return None, [], {"skipped": str(exc)}
    return comp, [r.to_json() for r in comp.rows], comp.setup_json()
