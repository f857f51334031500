"""One corrective filter learned on several training moves in the same campaign.

The basis law (:mod:`ffcore.basis_ilc`) learns theta from the trials of one
move. What a filter learned on one move leaves on another is mostly the
friction's effect at that other move's timing (measured on the built-in stage,
issue 19: where the 250 um move last leaves the band after a filter learned on
500 um alone, friction moves the stage by -1.5 um, the filter's correction
+1.4 um and the linear mismatch +0.2 um; the 0.1 um left is what puts it out
of a band y* is only 0.06 um inside of there). Theta fitted on one
deceleration fits that one; a machine's user can play the training moves they
choose, and a fit over several lengths is the fit the unseen lengths need.

A campaign plays, each **round**, every training move once with the current
theta (u*_m + Phi_m theta: each move's own base command and functions on its
own trial grid), then takes one step through the model on all their errors at
once: :class:`~ffcore.basis_ilc.BasisSolver` with the moves' bases stacked,

    dtheta = argmin sum_m ||e_m + Z_m dtheta||^2  (+ w ||dtheta_F||^2),

the least squares of :mod:`ffcore.basis_ilc` on the stacked records (each Z_m
the model's response to move m's functions from rest). One move is the basis
law itself (:func:`ffcore.basis_ilc.learn_basis` without its stopping rules).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .basis import BasisError, BasisSpec
from .basis_ilc import BasisFilter, BasisSolver
from .discretize import DiscreteModel
from .errors import LearningError
from .metrics import first_applied, settling

__all__ = ["TrainingMove", "MoveTrial", "CampaignResult", "campaign_solver", "learn_on_moves", "DIVERGENCE_FACTOR"]

#: a round whose stacked error norm exceeds this many times the first round's ends the campaign
DIVERGENCE_FACTOR = 10.0


@dataclass(frozen=True, eq=False)
class TrainingMove:
    """One training move.

    Attributes
    ----------
    label : str
        How it is reported ("200 um trapezoid").
    command : ndarray
        Its base command u* on its trial grid [m] (:attr:`ffcore.session.LearningSession.basis_base`).
    reference : ndarray
        y* on the same grid [m].
    target_m : float
        The move's end [m].
    window : ndarray or None
        The rest window of its functions (:attr:`ffcore.session.LearningSession.basis_window`).
    """

    label: str
    command: np.ndarray = field(repr=False)
    reference: np.ndarray = field(repr=False)
    target_m: float
    window: np.ndarray | None = field(default=None, repr=False)


@dataclass(frozen=True)
class MoveTrial:
    """One training move played in one round."""

    round: int
    move: str
    max_abs_error_m: float          # max |y - y*| over the trial
    error_norm_m: float             # ||y - y*||
    settle_s: float | None          # the one rule of ffcore.metrics, from the first applied sample


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """A campaign on several training moves.

    Attributes
    ----------
    rounds : list of list of MoveTrial
        rounds[k][m]: move m in round k (round 0: theta as given, zeros by default).
    thetas : list of ndarray
        theta played in each round.
    best : int
        The round with the smallest stacked error norm.
    stopped : str
        Why the campaign ended.
    names : tuple of str
        The functions.
    """

    rounds: list
    thetas: list
    best: int
    stopped: str
    names: tuple

    @property
    def theta(self) -> np.ndarray:
        """theta of the best round."""
        return self.thetas[self.best]

    def filter(self, spec: BasisSpec, dt: float, *, learned_on: dict | None = None) -> BasisFilter:
        """The best round's theta as a portable :class:`~ffcore.basis_ilc.BasisFilter`."""
        return BasisFilter(spec=spec, names=self.names, theta=tuple(self.theta), sample_rate_hz=1.0 / dt,
                           learned_on=dict(learned_on or {}))


def campaign_solver(model: DiscreteModel, moves: Sequence[TrainingMove], *, spec: BasisSpec = BasisSpec(),
                    weight: float = 0.0, estimator: str = "ls") -> BasisSolver:
    """The campaign's least squares: `spec`'s functions on every move's grid, their model responses stacked
    and factored (:class:`~ffcore.basis_ilc.BasisSolver`). It depends on the model and the moves, not on the
    stage they are played on: a campaign repeated on other stages passes it to :func:`learn_on_moves`.

    Raises
    ------
    LearningError
        No move, or a basis refused on a move's grid (named).
    """
    moves = list(moves)
    if not moves:
        raise LearningError("a campaign needs at least one training move")
    try:
        bases = [spec.build(m.reference, model.dt, command=m.command, window=m.window) for m in moves]
        return BasisSolver(model, bases, weight=weight, estimator=estimator)
    except BasisError as exc:
        raise LearningError(str(exc)) from None


def learn_on_moves(plant: Callable[[np.ndarray, int, int], np.ndarray], model: DiscreteModel,
                   moves: Sequence[TrainingMove], *, epsilon: float, spec: BasisSpec = BasisSpec(), rounds: int,
                   weight: float = 0.0, estimator: str = "ls", theta=None,
                   progress: Callable[[MoveTrial], None] | None = None,
                   solver: BasisSolver | None = None) -> CampaignResult:
    """The campaign of the module docstring: `rounds` updates after round 0.

    Parameters
    ----------
    plant : callable
        ``plant(command, round, move_index)`` plays one command and returns its measured output on the
        trial grid [m].
    model : DiscreteModel
    moves : sequence of TrainingMove
        At least one.
    epsilon : float
        Settling band half-width [m] (reported).
    spec, weight, estimator
        The basis and its least squares (:class:`~ffcore.basis_ilc.BasisSolver`).
    rounds : int
        Updates, >= 0.
    theta : array_like, optional
        Starting coefficients (default zeros).
    progress : callable, optional
        Told about every trial.
    solver : BasisSolver, optional
        :func:`campaign_solver` for the same `model` and `moves` (its `spec`, `weight` and `estimator` are
        then the campaign's); default: built here.

    Raises
    ------
    LearningError
        No move, a negative number of rounds, a basis refused on a move's grid (named), a `solver` for
        other moves, an output of the wrong shape or not finite.
    """
    moves = list(moves)
    if not moves:
        raise LearningError("a campaign needs at least one training move")
    if isinstance(rounds, bool) or not isinstance(rounds, (int, np.integer)) or rounds < 0:
        raise LearningError(f"rounds must be an integer >= 0, got {rounds!r}")
    if solver is None:
        solver = campaign_solver(model, moves, spec=spec, weight=weight, estimator=estimator)
    elif solver.model is not model or [b.samples for b in solver.bases] != [m.command.size for m in moves]:
        raise LearningError(f"the solver was prepared for {len(solver.bases)} moves of "
                            f"{[b.samples for b in solver.bases]} samples on its own model; expected this model "
                            f"and these {len(moves)} moves of {[m.command.size for m in moves]} samples")
    bases = list(solver.bases)
    th = np.zeros(bases[0].size) if theta is None else np.array(theta, dtype=float)
    if th.shape != (bases[0].size,):
        raise LearningError(f"theta has shape {th.shape}; expected ({bases[0].size},) for {bases[0].names}")
    played, thetas, norms = [], [], []
    stopped = f"played {rounds} rounds"
    for k in range(rounds + 1):
        errors, outputs, trials = [], [], []
        for i, (m, b) in enumerate(zip(moves, bases)):
            u = m.command + b.matrix @ th
            y = np.asarray(plant(u, k, i), dtype=float)
            if y.shape != u.shape or not np.all(np.isfinite(y)):
                raise LearningError(f"round {k}, {m.label}: the output must be {u.size} finite samples, got shape "
                                    f"{y.shape}")
            e = y - m.reference
            st = settling(y, m.target_m, epsilon, model.dt, start=first_applied(u)).time_s
            t = MoveTrial(round=k, move=m.label, max_abs_error_m=float(np.max(np.abs(e))),
                          error_norm_m=float(np.linalg.norm(e)), settle_s=st)
            trials.append(t)
            errors.append(e)
            outputs.append(y)
            if progress is not None:
                progress(t)
        played.append(trials)
        thetas.append(th.copy())
        norms.append(float(np.sqrt(sum(t.error_norm_m ** 2 for t in trials))))
        if norms[-1] > DIVERGENCE_FACTOR * norms[0]:
            stopped = (f"diverging: the stacked error norm of round {k} is {norms[-1] / norms[0]:.3g} times round "
                       f"0's (more than {DIVERGENCE_FACTOR:g})")
            break
        if k < rounds:
            try:
                th = th + solver.step(np.concatenate(errors), output=np.concatenate(outputs))
            except BasisError as exc:
                raise LearningError(f"round {k}: {exc}") from None
    return CampaignResult(rounds=played, thetas=thetas, best=int(np.argmin(norms)), stopped=stopped,
                          names=bases[0].names)
