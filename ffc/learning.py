"""A learning run on the built-in physical stage, set up as the controller FMU sets up its session.

What ``ffc learn``, the sweep's built-in cases and ``ffc reproduce``'s Section
III share: :func:`run_learning` (one run, Algorithm 1 or another law of
:mod:`ffcore.ilc_methods`), :func:`session_config` (the trial grid, reference
and hold of :class:`ffcore.session.SessionConfig`), :func:`first_within` and
the figures of one run (:func:`learning_figures`, ``ffc learn --out``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ffcore import ModelData

from ffcore.basis import BasisError
from ffcore.basis_campaign import TrainingMove, learn_on_moves
from ffcore.basis_ilc import BasisFilter
from ffcore.holds import hold_check
from ffcore.ilc import ILCIteration, ILCOptions, ILCResult
from ffcore.ilc_methods import LearningLaw
from ffcore.limits import NO_LIMITS, DriveLimits
from ffcore.lms import adapt
from ffcore.metrics import first_applied, settling
from ffcore.plant import PhysicalPlant
from ffcore.session import LearningSession, SessionConfig
from ffcore.spec import HOLD_AFTER_REST_S, TAIL_S, Spec
from ffcore.trial_update import extended, learn_on_plant

from .text import ms

__all__ = ["LearningRun", "run_learning", "run_lms", "run_basis_campaign", "session_config", "first_within", "learning_figures",
           "filter_for", "trial_error_panel"]


@dataclass
class LearningRun:
    name: str
    initial: str
    profile_kind: str
    profile_duration_s: float
    reference_shift: int
    result: ILCResult
    model_output: np.ndarray   # G u0 on the model
    dt: float
    filter: BasisFilter | None = None   # the corrective filter learned (basis law, LMS)
    model_settle_s: float | None = None   # settling of G u0 on the model (the one rule of ffcore.metrics)
    target_m: float = float("nan")        # the move's final position [m]
    epsilon_m: float = float("nan")       # the band [m]
    holds: list = field(default_factory=list)      # HoldCheck per iteration
    warnings: list = field(default_factory=list)   # what the limits and the hold check said, per update

    def start_s(self, command) -> float:
        """Time of a trial command's first applied sample on the trial grid [s] (where settling is counted from)."""
        return first_applied(command) * self.dt

    def json(self, alpha: float | None) -> dict:
        return {
            "initial": self.initial,
            "alpha": alpha,
            "profile": self.profile_kind,
            "profile_duration_s": self.profile_duration_s,
            "reference_shift_s": self.reference_shift * self.dt,
            "stopped": self.result.stopped,
            "iterations": [{"iteration": it.iteration, "settle_s": it.settle_s,
                            "holds": None if i >= len(self.holds) else self.holds[i].holds,
                            "max_abs_error_m": it.max_abs_error_m, "rms_error_m": it.rms_error_m}
                           for i, it in enumerate(self.result.iterations)],
        }


def run_learning(name: str, spec: Spec, data: ModelData, plant: PhysicalPlant, *, profile_kind: str,
                 initial: str, reference: str, options: ILCOptions, reference_shift: int | None = None,
                 j_max: float | None = None, law: LearningLaw | None = None, limits: DriveLimits = NO_LIMITS,
                 final_value: str = "record", start_filter: BasisFilter | None = None,
                 progress=print, on_iteration=None) -> LearningRun:
    """One learning run on the plant, set up exactly as the controller FMU sets up its session.

    `initial` is a design method ("aci", ...) or "zero"; `reference` is
    "model" (y* = G u*) or "shifted" (y_des delayed by `reference_shift`
    samples, default the model's group delay). `law` replaces Algorithm 1 by
    another update law of :mod:`ffcore.ilc_methods` (same loop and guard).
    Every update goes through :class:`ffcore.trial_update.CommandUpdate` (the
    final value, the drive's `limits`), as in the session. The built-in plant
    plays each command for as long as its settling needs to be known to hold
    (:mod:`ffcore.holds`): the law learns from the trial's samples, the
    settling time and the hold check read the whole record. With the basis
    law, `start_filter` (a filter learned on another move) gives the first
    trial's theta: u* + Phi theta, the carry-over. `on_iteration(it)`
    receives each trial's :class:`~ffcore.ilc.ILCIteration` as it finishes
    (``ffc learn`` keeps them when interrupted).
    """
    if start_filter is not None and (law is None or law.method != "basis"):
        raise BasisError("a starting filter belongs to the basis law (--method basis)")
    session = LearningSession(session_config(spec, data, profile_kind=profile_kind, initial=initial,
                                             reference=reference, reference_shift=reference_shift,
                                             alpha=options.alpha, j_max=j_max, limits=limits,
                                             final_value=final_value))
    dt = session.dt
    hold_from = options.hold_from if options.hold_from is not None else session.hold_from

    def report(it, hold):
        if on_iteration is not None:
            on_iteration(it)
        st = ms(it.settle_s)
        if it.settle_s is not None and not hold.holds:
            st += " (does not hold)"
        progress(f"  {name} trial {it.iteration}: max|e| {it.max_abs_error_m * 1e6:8.3f} um, "
                 f"rms {it.rms_error_m * 1e6:7.3f} um, settle {st}")

    theta = None
    if start_filter is not None:
        theta = filter_for(start_filter, session, law).theta
    basis = law is not None and law.method == "basis"
    u0 = session.basis_base if basis else session.initial_command   # the basis law's base rests at the end
    run = learn_on_plant(lambda u, k: plant.simulate(u, dt, trial=k).position, session.dmodel,
                         u0, session.reference, hold_from=hold_from, target=spec.length_m,
                         epsilon=spec.epsilon_m, options=options,
                         law=law or LearningLaw(method="gradient", alpha=session.alpha), limits=limits,
                         final_value=final_value, theta=theta,
                         basis_window=session.basis_window if basis else None, progress=report)
    learned = None
    if run.basis is not None:
        best = run.result.best
        learned = run.basis.filter(best, learned_on=_learned_on(spec, profile_kind, initial, reference, law.label,
                                                                best))
    y_model, model_settle = _model_run(session, spec, u0)
    return LearningRun(name=name, initial=initial, profile_kind=profile_kind,
                       profile_duration_s=session.profile.duration_s, reference_shift=session.reference_shift,
                       result=run.result, model_output=y_model, dt=dt, model_settle_s=model_settle,
                       target_m=spec.length_m, epsilon_m=spec.epsilon_m, holds=run.holds,
                       warnings=[*session.warnings, *run.warnings], filter=learned)


def _model_run(session: LearningSession, spec: Spec, u0=None) -> tuple[np.ndarray, float | None]:
    """G u0 on the model (default the session's initial command) and its settling time (ffcore.metrics' rule)."""
    u0 = session.initial_command if u0 is None else u0
    y_model = session.dmodel.simulate(u0)
    st = settling(y_model, spec.length_m, spec.epsilon_m, session.dt, start=first_applied(u0))
    return y_model, st.time_s


def _learned_on(spec: Spec, profile_kind: str, initial: str, reference: str, law: str, trials: int) -> dict:
    return {"length_m": spec.length_m, "profile": profile_kind, "initial": initial, "reference": reference,
            "law": law, "trials": trials}


def run_basis_campaign(name: str, spec: Spec, data: ModelData, plant: PhysicalPlant, *, profile_kind: str,
                       initial: str, reference: str, law: LearningLaw, rounds: int, train_lengths,
                       reference_shift: int | None = None, j_max: float | None = None, final_value: str = "record",
                       start_filter: BasisFilter | None = None, progress=print, on_iteration=None) -> LearningRun:
    """The basis law learned on the run's move and on `train_lengths` [m] (the same profile) in one campaign.

    Every round plays each training move once, then one least-squares step on all their errors
    (:func:`ffcore.basis_campaign.learn_on_moves`). Each command is played as :func:`run_learning` plays it (held
    on until the model's tail has decayed: the settling times and hold checks read the whole record). The run's
    iterations are the run's own move's trials, one per round; its filter applies to any move.
    """
    lengths = [float(x) for x in train_lengths]
    if not lengths:
        raise BasisError("a campaign on several moves needs at least one other training length")
    if any(abs(x - spec.length_m) <= 1e-12 for x in lengths) or len(set(lengths)) != len(lengths):
        raise BasisError(f"training lengths {lengths} must differ from each other and from the move itself "
                         f"({spec.length_m:g} m)")
    sessions = [LearningSession(session_config(replace(spec, length_m=L), data, profile_kind=profile_kind,
                                               initial=initial, reference=reference,
                                               reference_shift=reference_shift, j_max=j_max,
                                               final_value=final_value))
                for L in [spec.length_m, *lengths]]
    own, dt = sessions[0], sessions[0].dt
    moves = [TrainingMove(label=f"{s.config.length_m * 1e6:g} um {profile_kind}", command=s.basis_base,
                          reference=s.reference, target_m=s.config.length_m, window=s.basis_window)
             for s in sessions]
    theta = None if start_filter is None else filter_for(start_filter, own, law).theta
    records = {}

    def play(u, k, i):
        y = plant.simulate(extended(sessions[i].dmodel, u, spec.epsilon_m), dt, trial=k).position
        records[k, i] = (u.copy(), y)
        return y[:u.size]

    its, holds = [], []

    def report(t):
        if t.move != moves[0].label:
            progress(f"  {name} round {t.round} {t.move}: max|e| {t.max_abs_error_m * 1e6:8.3f} um")
            return
        u, y = records[t.round, 0]
        n = u.size
        e = y[:n] - own.reference
        st = settling(y, spec.length_m, spec.epsilon_m, dt, start=first_applied(u)).time_s
        hc = hold_check(own.dmodel, u, y, target=spec.length_m, epsilon=spec.epsilon_m)
        it = ILCIteration(t.round, u, y[:n], float(np.linalg.norm(e)), float(np.max(np.abs(e))),
                          float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(u - own.basis_base))),
                          0.0 if t.round == 0 else 1.0, st)
        its.append(it)
        holds.append(hc)
        if on_iteration is not None:
            on_iteration(it)
        flag = " (does not hold)" if st is not None and not hc.holds else ""
        progress(f"  {name} round {t.round} {t.move}: max|e| {it.max_abs_error_m * 1e6:8.3f} um, "
                 f"rms {it.rms_error_m * 1e6:7.3f} um, settle {ms(st)}{flag}")

    camp = learn_on_moves(play, own.dmodel, moves, epsilon=spec.epsilon_m, spec=law.basis, rounds=rounds,
                          weight=law.weight, estimator=law.estimator, theta=theta, progress=report)
    res = ILCResult(iterations=its, best=camp.best, stopped=camp.stopped, reference=own.reference)
    learned_on = _learned_on(spec, profile_kind, initial, reference, law.label, camp.best)
    learned_on["training_lengths_m"] = [spec.length_m, *lengths]
    y_model, model_settle = _model_run(own, spec, own.basis_base)
    return LearningRun(name=name, initial=initial, profile_kind=profile_kind,
                       profile_duration_s=own.profile.duration_s, reference_shift=own.reference_shift, result=res,
                       model_output=y_model, dt=dt, model_settle_s=model_settle, target_m=spec.length_m,
                       epsilon_m=spec.epsilon_m, holds=holds, warnings=[w for s in sessions for w in s.warnings],
                       filter=camp.filter(law.basis, dt, learned_on=learned_on))


def filter_for(f: BasisFilter, session: LearningSession, law: LearningLaw) -> BasisFilter:
    """`f` checked for use on `session`'s move: the same basis, sample rate, initial design and reference.

    The functions act on y* and u*, which the initial design and the reference kind define: a filter
    learned with another design would meet other signals. Raises BasisError naming the difference.
    """
    if f.spec != law.basis:
        raise BasisError(f"the filter's basis is {f.spec.text} with {f.spec.taps} taps (preview {f.spec.lead}); "
                         f"this run's is {law.basis.text} with {law.basis.taps} (preview {law.basis.lead}): give the "
                         "same --basis, --taps and --preview")
    if abs(f.sample_rate_hz - 1.0 / session.dt) > 1e-9 * f.sample_rate_hz:
        raise BasisError(f"the filter was learned at {f.sample_rate_hz:g} Hz; this run is at {1.0 / session.dt:g} Hz")
    c = session.config
    for key, mine in (("initial", c.initial), ("reference", c.reference)):
        theirs = f.learned_on.get(key)
        if theirs is not None and theirs != mine:
            raise BasisError(f"the filter was learned with {key} {theirs!r}; this run uses {mine!r} (its functions "
                             "act on y* and u*, which depend on it)")
    return f


def run_lms(name: str, spec: Spec, data: ModelData, plant: PhysicalPlant, *, profile_kind: str, initial: str,
            reference: str, law: LearningLaw, step: float, moves: int, reference_shift: int | None = None,
            j_max: float | None = None, start_filter: BasisFilter | None = None, progress=print,
            on_iteration=None) -> LearningRun:
    """Moves played one after the other with the filtered-reference LMS adapting theta at every sample.

    The moves are reported as iterations (iteration k = move k; ``alpha`` is the normalised step);
    the filter after the last move is the run's ``filter``.
    """
    session = LearningSession(session_config(spec, data, profile_kind=profile_kind, initial=initial,
                                             reference=reference, reference_shift=reference_shift, j_max=j_max))
    dt = session.dt
    # the basis law's held base and rest window, and no adaptation from the hold on: the command rests at the end
    base = session.basis_base
    basis = law.basis.build(session.reference, dt, command=base, window=session.basis_window)
    theta = None if start_filter is None else filter_for(start_filter, session, law).theta
    its: list[ILCIteration] = []
    holds = []

    def report(m):
        e = m.output - session.reference
        it = ILCIteration(m.move, m.command, m.output, float(np.linalg.norm(e)), m.max_abs_error_m, m.rms_error_m,
                          float(np.max(np.abs(m.command - base))), step, m.settle_s)
        its.append(it)
        holds.append(hold_check(session.dmodel, m.command, m.output, target=spec.length_m, epsilon=spec.epsilon_m))
        if on_iteration is not None:
            on_iteration(it)
        progress(f"  {name} move {m.move}: max|e| {m.max_abs_error_m * 1e6:8.3f} um, rms {m.rms_error_m * 1e6:7.3f} "
                 f"um, settle {ms(m.settle_s)}")

    out = adapt(plant, session.dmodel, basis, initial_command=base, reference=session.reference,
                target=spec.length_m, epsilon=spec.epsilon_m, moves=moves, step=step, theta=theta,
                hold_from=session.hold_from if session.basis_held else None, progress=report)
    best = min(range(len(its)), key=lambda i: its[i].error_norm)
    res = ILCResult(iterations=its, best=best, stopped=f"played {moves} moves", reference=session.reference)
    learned = BasisFilter(spec=law.basis, names=basis.names, theta=tuple(out.theta), sample_rate_hz=1.0 / dt,
                          learned_on=_learned_on(spec, profile_kind, initial, reference, f"lms (step {step:g})",
                                                 moves))
    y_model, model_settle = _model_run(session, spec)
    return LearningRun(name=name, initial=initial, profile_kind=profile_kind,
                       profile_duration_s=session.profile.duration_s, reference_shift=session.reference_shift,
                       result=res, model_output=y_model, dt=dt, model_settle_s=model_settle, target_m=spec.length_m,
                       epsilon_m=spec.epsilon_m, filter=learned, holds=holds)


def session_config(spec: Spec, data: ModelData, *, profile_kind: str, initial: str, reference: str,
                   reference_shift: int | None = None, alpha: float | None = None,
                   j_max: float | None = None, limits: DriveLimits = NO_LIMITS,
                   final_value: str = "record") -> SessionConfig:
    """The learning session of a run: the same trial grid, reference and hold as the controller FMU."""
    return SessionConfig(model=data, profile_kind=profile_kind, length_m=spec.length_m, v_max_m_s=spec.v_max_m_s,
                         a_max_m_s2=spec.a_max_m_s2, j_max_m_s3=j_max if profile_kind == "scurve" else None,
                         epsilon_m=spec.epsilon_m, initial=initial, reference=reference,
                         reference_shift=reference_shift, alpha=alpha, sample_rate_hz=spec.sample_rate_hz,
                         tail_s=TAIL_S, hold_after_rest_s=HOLD_AFTER_REST_S, u_max_m=limits.u_max_m,
                         du_max_m_s=limits.du_max_m_s, d2u_max_m_s2=limits.d2u_max_m_s2, limits=limits.mode,
                         final_value=final_value)


def first_within(run: LearningRun, epsilon: float) -> int | None:
    """First iteration whose max tracking error is below epsilon and that settles."""
    for it in run.result.iterations:
        if it.max_abs_error_m < epsilon and it.settle_s is not None:
            return it.iteration
    return None


def trial_error_panel(r: LearningRun, iterations, *, styles=("-",), colors=None):
    """The error panel of some trials of a run: y - y_d zoomed on the band, each trial's settling instant marked."""
    from . import plots  # matplotlib (the cli extra): only when figures are asked for

    um, ms_ = 1e6, 1e3
    t = np.arange(r.result.reference.size) * r.dt * ms_
    lines, marks = [], []
    for i, it in enumerate(iterations):
        color = f"C{i}" if colors is None else colors[i]
        lines.append(plots.Line(t, (it.output - r.target_m) * um, f"trial {it.iteration}", styles[i % len(styles)],
                                color=color))
        at = None if it.settle_s is None else (r.start_s(it.command) + it.settle_s) * ms_
        marks.append(plots.Settle(at, f"trial {it.iteration}" + ("" if at is None else f" settles {ms(it.settle_s)}"),
                                  color))
    return plots.ErrorPanel(lines, epsilon=r.epsilon_m * um, settles=marks)


def learning_figures(r: LearningRun, spec: Spec, stage, *, shown: int | None = None) -> list[str]:
    """Output, input and convergence figures of one learning run (``ffc learn``)."""
    from . import plots  # matplotlib (the cli extra): only when figures are asked for

    um, ms = 1e6, 1e3
    its = r.result.iterations
    k = len(its) - 1 if shown is None else min(shown, len(its) - 1)
    t = np.arange(r.result.reference.size) * r.dt * ms
    win = (0, max(1.6 * r.profile_duration_s, 1.2e-3) * ms)
    itk = its[k]
    paths = [
        plots.time_series(stage.file("figures/output.png"),
                          [[plots.Line(t, r.result.reference * um, "reference y*", "--"),
                            plots.Line(t, its[0].output * um, "trial 0", ":"),
                            plots.Line(t, itk.output * um, f"trial {k}")],
                           trial_error_panel(r, [its[0], itk], styles=[":", "-"]),
                           [plots.Line(t, (itk.output - r.result.reference) * um, f"y - y*, trial {k}")]],
                          title="ILC: output", ylabels=["position [um]", "y - y_d [um]", "y - y* [um]"], xlim=win),
        plots.time_series(stage.file("figures/input.png"),
                          [[plots.Line(t, its[0].command * um, "initial input", "--"),
                            plots.Line(t, itk.command * um, f"trial {k}")]],
                          title="ILC: input", ylabels=["command [um]"], xlim=win),
        plots.semilogy_series(stage.file("figures/convergence.png"),
                              [[plots.Line([i.iteration for i in its], [i.max_abs_error_m * um for i in its], "max", "o-"),
                                plots.Line([i.iteration for i in its], [i.rms_error_m * um for i in its], "rms", "s--")],
                               [plots.Line([i.iteration for i in its],
                                           [np.nan if i.settle_s is None else i.settle_s * ms for i in its], "", "o-")]],
                              title="ILC convergence", ylabels=["error [um]", "settling [ms]"], xlabel="iteration",
                              logy=[True, False], hlines=[spec.epsilon_m * um, None]),
    ]
    return [str(p.relative_to(stage.path)) for p in paths]
