"""Carry-over: a corrective filter learned on one move, applied to unseen moves without trials (issue 19).

The paper's learning (Algorithm 1) learns one command for one move. The basis
law (:mod:`ffcore.basis_ilc`) learns a filter, u = u* + Phi(y*, u*) theta, whose
coefficients apply to any move. The experiment, on the built-in stage and on
the mismatched stages of the learning comparison
(:func:`.learning_comparison.mismatched_plants`):

1. **Learn** on the paper's 500 um trapezoid (initial design ACI, y* = G u*),
   :data:`TRIALS` trials, with each basis of :data:`BASES` and, for the
   comparison, plain ILC: Algorithm 1 and norm-optimal ILC. Trials to learn:
   the first trial within epsilon of y* that settles within
   :data:`TARGET_FACTOR` of the model-based settling time.
2. **Apply** to every unseen move of :data:`ffcore.spec.CARRY_OVER_MOVES`,
   first trial only: the plain feedforward u* of that move; plain ILC's
   correction learned on 500 um replayed scaled by the length ratio (the
   plain-ILC answer to a new move; index-aligned from the first sample, its
   held tail continued); u* + Phi theta with each learned filter. Every move's
   u* is its design's command given the model's final value from the hold
   (:attr:`ffcore.session.LearningSession.basis_base`, what the basis law plays),
   and the filters' functions are windowed to rest (``basis_window``), so every
   command rests at the trial's end; plain ILC's correction is taken against
   the 500 um move's same base.

Per move: the largest |y - y*| after the move (from the first sample at which
the planned profile rests), the settling time, the model-based settling time
(y* = G u* on the model) and the target: settled within epsilon and by
:data:`TARGET_FACTOR` times the model-based settling time. Where the target is
missed the row says why, measured: when the output last leaves the band, how
far y* itself is from the band edge there and what y - y* is.

Whether it holds: each command is played on past the trial, its last value
held until the model's tail has decayed (:func:`ffcore.trial_update.extended`,
what ``ffc learn`` plays); the metrics above read the trial's samples, as the
learning comparison does, and ``holds`` says whether the stage stays in the
band after the trial too (the settling time of the whole record is the
trial's). Where it does not, ``hold_why`` says where the record ends and how
much the command still moves at the trial's last sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ffcore import ContinuousModel, ModelData
from ffcore.basis import BasisSpec
from ffcore.basis_campaign import TrainingMove, campaign_solver, learn_on_moves
from ffcore.ilc import ILCOptions, learn
from ffcore.ilc_methods import LearningLaw, learn_with
from ffcore.metrics import settling
from ffcore.plant import PhysicalPlant, PlantParams
from ffcore.session import LearningSession
from ffcore.spec import CARRY_OVER_MOVES, CARRY_OVER_TRAINING, ILC_WEIGHT, J_MAX_M_S3, Spec
from ffcore.trial_update import extended

from ..learning import session_config
from ..text import ms as _ms
from .learning_comparison import mismatched_plants

__all__ = ["BASES", "FILTERS", "ILC_LAWS", "TRIALS", "TARGET_FACTOR", "LearnRow", "MoveRow", "CarryOver", "run",
           "PLAIN", "REPLAYED"]

#: the bases learned and carried over
_DERIVATIVES = BasisSpec(families=("derivatives",))
_COMMAND_FIR = BasisSpec(families=("derivatives", "command-fir"))
#: the model's modes beside them (ffcore.basis, "modes": the command that corrects each pole pair's frequency and
#: damping; its pole pairs are the model's, filled in by run)
_MODES = BasisSpec(families=("derivatives", "command-fir", "modes"))
_LEARNED_ON = (None,)     # the run's own move (the paper's 500 um trapezoid by default)
#: the filters learned and carried over, by table name: (basis, training moves: (length [m], profile), None for
#: the run's move). The first three learn on the paper's move alone; the last two on the training moves of
#: ffcore.spec.CARRY_OVER_TRAINING, every round playing each once (ffcore.basis_campaign)
FILTERS: dict[str, tuple[BasisSpec, tuple]] = {
    "basis: derivatives": (_DERIVATIVES, _LEARNED_ON),
    "basis: derivatives + command FIR": (_COMMAND_FIR, _LEARNED_ON),
    "basis: derivatives + command FIR + modes": (_MODES, _LEARNED_ON),
    "basis: derivatives, 3 lengths": (_DERIVATIVES, CARRY_OVER_TRAINING),
    "basis: derivatives + command FIR, 3 lengths": (_COMMAND_FIR, CARRY_OVER_TRAINING),
}
#: the bases by table name
BASES: dict[str, BasisSpec] = {name: b for name, (b, _) in FILTERS.items()}
#: plain ILC learned for comparison; the first one's correction is the one replayed on unseen moves
ILC_LAWS: dict[str, LearningLaw | None] = {
    f"norm-optimal ILC, w = {ILC_WEIGHT:g}": LearningLaw(method="norm-optimal", weight=ILC_WEIGHT),
    "gradient ILC (Algorithm 1)": None,
}
#: learning trials on the 500 um move after the initial one (rounds of the filters learned on several moves)
TRIALS = 5
#: the target: settled by this factor times the move's model-based settling time
TARGET_FACTOR = 1.05
#: the rows of the unseen moves besides the filters'
PLAIN = "plain feedforward"
REPLAYED = "plain ILC replayed scaled"


@dataclass(frozen=True)
class LearnRow:
    """Learning on the 500 um move: one method on one stage."""

    plant: str
    method: str
    trials_to_learn: int | None      # first trial (round) within epsilon and settled within TARGET_FACTOR
    final_max_abs_error_m: float
    final_settle_s: float | None
    model_settle_s: float | None
    moves_per_round: int = 1         # training moves played per round (1: a round is a trial)

    def to_json(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class MoveRow:
    """The first trial of one unseen move with one command, on one stage."""

    plant: str
    length_m: float
    profile: str
    method: str
    model_settle_s: float | None      # y* = G u* on the model
    max_error_after_m: float          # max |y - y*| from the planned profile's rest on
    settle_s: float | None
    target_met: bool
    why: str                          # "" when the target is met
    holds: bool = True                # the command held on after the trial: the settling time unchanged
    hold_why: str = ""                # "" when it holds

    def to_json(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class CarryOver:
    learning: list
    moves: list
    filters: dict                     # (plant, basis name) -> theta list
    learned_on_m: float
    errors: dict = field(default_factory=dict, repr=False)   # (length, profile, method) -> y - y*, first stage
    rests: dict = field(default_factory=dict, repr=False)    # (length, profile) -> the profile's rest sample
    dt: float = 0.0

    def to_json(self) -> dict:
        """``results.json``'s ``carry_over`` entry."""
        return {"setup": {"trials": TRIALS, "target_factor": TARGET_FACTOR, "learned_on_m": self.learned_on_m,
                          "moves": [{"length_m": L, "profile": p} for L, p in CARRY_OVER_MOVES],
                          "bases": {k: v.to_json() for k, v in BASES.items()},
                          "training": {k: [None if m is None else {"length_m": m[0], "profile": m[1]} for m in t]
                                       for k, (_, t) in FILTERS.items()},
                          "replayed": next(iter(ILC_LAWS))},
                "learning": [r.to_json() for r in self.learning], "moves": [r.to_json() for r in self.moves],
                "filters": [{"plant": p, "basis": b, "theta": t} for (p, b), t in self.filters.items()]}


def _session(spec: Spec, data: ModelData, length_m: float, profile: str) -> LearningSession:
    """The move's learning session with the basis law's held base (:attr:`LearningSession.basis_base`)."""
    s = replace(spec, length_m=length_m)
    return LearningSession(replace(session_config(s, data, profile_kind=profile, initial="aci", reference="model",
                                                  j_max=J_MAX_M_S3 if profile == "scurve" else None),
                                   update_law="basis"))


def _target(settle_s, model_settle_s, dt) -> bool:
    return settle_s is not None and model_settle_s is not None and \
        settle_s <= TARGET_FACTOR * model_settle_s + 1e-3 * dt


def _training_move(s: LearningSession, move) -> TrainingMove:
    L, prof = move
    return TrainingMove(label=f"{L * 1e6:g} um {prof}", command=s.basis_base, reference=s.reference, target_m=L,
                        window=s.basis_window)


def _learned(progress, plant: str, row: LearnRow) -> None:
    to, per = row.trials_to_learn, row.moves_per_round
    what = "trial" if per == 1 else f"round ({per} moves each)"
    progress(f"  carry-over {plant}: {row.method} learns the 500 um move in {'no' if to is None else to} "
             f"{what}{'s' if to != 1 and per == 1 else ''} (last max|e| {row.final_max_abs_error_m * 1e6:.3f} um, "
             f"settle {_ms(row.final_settle_s)})")


def _why(y, ref, target, epsilon, dt, settle_s, model_settle_s) -> str:
    """The measured reason a move misses the target (the last exit from the band)."""
    if settle_s is None:
        return f"not settled within the {y.size * dt * 1e3:.3g} ms trial (final error {abs(y[-1] - target) * 1e6:.2f} um)"
    k = int(round(settle_s / dt)) - 1          # the last sample outside the band
    edge = epsilon - abs(ref[k] - target)
    return (f"last outside the band at {k * dt * 1e3:.3f} ms (> {TARGET_FACTOR:g} x {model_settle_s * 1e3:.3f} ms): "
            f"y - y* = {(y[k] - ref[k]) * 1e6:+.2f} um there, where y* is {edge * 1e6:.2f} um inside the band")


def _hold_why(u, y, n, target, epsilon, dt, held_settle_s, dc_gain) -> str:
    """Why a command held on after the trial leaves the band (measured on the whole record)."""
    where = "never settles" if held_settle_s is None else f"settles only at {held_settle_s * 1e3:.3f} ms"
    head = (f"held on after the trial it {where} (|y - target| = {abs(y[-1] - target) * 1e6:.2f} um at the "
            f"record's end, {y.size * dt * 1e3:.3g} ms); ")
    step = abs(u[n - 1] - u[n - 2])
    if step > 0:
        return head + f"the command still moves {step * 1e9:.0f} nm per sample at the trial's last sample"
    return head + (f"the command rests at the trial's end, where the model puts the output "
                   f"{(dc_gain * u[n - 1] - target) * 1e6:+.2f} um off the target")


def run(spec: Spec, data: ModelData, cont: ContinuousModel, base: PlantParams, *, progress=print,
        plants: dict | None = None, moves=CARRY_OVER_MOVES) -> CarryOver:
    """The experiment of the module docstring on every stage of `plants` (default: the learning comparison's)."""
    learned = _session(spec, data, spec.length_m, "trapezoid")
    dt = learned.dt
    bases = {name: b.for_model(data.poles) for name, b in BASES.items()}
    plants = mismatched_plants(base, dt=dt) if plants is None else plants
    unseen = [(L, p, _session(spec, data, L, p)) for L, p in moves]
    own = (spec.length_m, "trapezoid")
    training = {name: [own if m is None else m for m in ts] for name, (_, ts) in FILTERS.items()}
    training_sessions = {m: _training_move(learned if m == own else _session(spec, data, *m), m)
                         for m in dict.fromkeys(m for ts in training.values() for m in ts)}
    learning_rows, move_rows, filters, errors, rests = [], [], {}, {}, {}
    first_plant = next(iter(plants))
    eps = spec.epsilon_m
    model_settle0 = settling(learned.reference, spec.length_m, eps, dt).time_s
    # the functions of a move and the campaigns' least squares depend on the moves alone: built once for
    # every stage
    built = {(L, prof, name): bspec.build(s.reference, dt, command=s.basis_base, window=s.basis_window)
             for L, prof, s in unseen for name, bspec in bases.items()}
    solvers = {name: campaign_solver(learned.dmodel, [training_sessions[m] for m in training[name]], spec=bspec)
               for name, bspec in bases.items()}
    for pname, params in plants.items():
        plant = PhysicalPlant(cont, params)

        def trial(u, k, _plant=plant):
            return _plant.simulate(u, dt, trial=k).position

        kw = dict(target=spec.length_m, epsilon=eps)
        opts = ILCOptions(max_iterations=TRIALS, hold_from=learned.hold_from)
        thetas, corrections = {}, {}
        results = {}
        for name, bspec in bases.items():
            camp = learn_on_moves(lambda u, k, i, _plant=plant: _plant.simulate(u, dt, trial=k).position,
                                  learned.dmodel, [training_sessions[m] for m in training[name]], epsilon=eps,
                                  spec=bspec, rounds=TRIALS, solver=solvers[name])
            thetas[name] = camp.theta
            filters[(pname, name)] = [float(t) for t in camp.theta]
            at = training[name].index(own) if own in training[name] else 0
            mine = [r[at] for r in camp.rounds]                     # the run's own move's trials
            to = next((t.round for t in mine if t.max_abs_error_m < eps and _target(t.settle_s, model_settle0, dt)),
                      None)
            learning_rows.append(LearnRow(plant=pname, method=name, trials_to_learn=to,
                                          final_max_abs_error_m=mine[-1].max_abs_error_m,
                                          final_settle_s=mine[-1].settle_s, model_settle_s=model_settle0,
                                          moves_per_round=len(training[name])))
            _learned(progress, pname, learning_rows[-1])
        for name, law in ILC_LAWS.items():
            if law is None:
                res = learn(trial, learned.dmodel, learned.design_command, learned.reference, options=opts, **kw)
            else:
                res = learn_with(trial, learned.dmodel, learned.design_command, learned.reference, law=law,
                                 options=opts, **kw)
            corrections[name] = res.best_iteration.command - learned.basis_base
            results[name] = res
        for name, res in results.items():
            to = next((it.iteration for it in res.iterations if it.max_abs_error_m < eps
                       and _target(it.settle_s, model_settle0, dt)), None)
            learning_rows.append(LearnRow(plant=pname, method=name, trials_to_learn=to,
                                          final_max_abs_error_m=res.final.max_abs_error_m,
                                          final_settle_s=res.final.settle_s, model_settle_s=model_settle0))
            _learned(progress, pname, learning_rows[-1])
        replay = corrections[next(iter(ILC_LAWS))]
        for L, prof, s in unseen:
            n, ref = s.samples, s.reference
            rest = s.profile.samples_to_rest(dt)
            model_settle = settling(ref, L, eps, dt).time_s
            held = np.concatenate([replay, np.full(max(0, n - replay.size), replay[-1])])[:n]
            base = s.basis_base
            commands = {PLAIN: base, REPLAYED: base + (L / spec.length_m) * held}
            for name in bases:
                commands[name] = base + built[(L, prof, name)].correction(thetas[name])
            rests[(L, prof)] = rest
            for method, u in commands.items():
                held = trial(extended(s.dmodel, u, eps), 0)     # causal: its first n samples are the trial's
                y = held[:n]
                if pname == first_plant:
                    errors[(L, prof, method)] = y - ref
                st = settling(y, L, eps, dt).time_s
                held_st = settling(held, L, eps, dt).time_s
                holds = st is not None and held_st is not None and abs(held_st - st) < 1e-3 * dt
                ok = _target(st, model_settle, dt)
                why = "" if ok else _why(y, ref, L, eps, dt, st, model_settle)
                move_rows.append(MoveRow(plant=pname, length_m=L, profile=prof, method=method,
                                         model_settle_s=model_settle,
                                         max_error_after_m=float(np.max(np.abs(y[rest:] - ref[rest:]))),
                                         settle_s=st, target_met=ok, why=why, holds=holds,
                                         hold_why="" if holds else _hold_why(u, held, n, L, eps, dt, held_st,
                                                                                  s.dmodel.dc_gain)))
            progress(f"  carry-over {pname}: {L * 1e6:g} um {prof}: " + ", ".join(
                f"{r.method} {_ms(r.settle_s)}" for r in move_rows[-len(commands):]) + f" (model {_ms(model_settle)})")
    return CarryOver(learning=learning_rows, moves=move_rows, filters=filters, learned_on_m=spec.length_m,
                     errors=errors, rests=rests, dt=dt)
