"""Gradient iterative learning control, Algorithm 1 of Section III.

    du = -alpha G* (y - y*)                                           eq. (8)

G* is the adjoint of the discrete model on the trial's finite horizon: the
transpose of the lifted lower-triangular Toeplitz matrix, applied as time
reversal, SOS filtering with G and time reversal again (O(N) per trial).

On the exact linear model the error obeys e+ = (I - alpha G G^T) e, so the
error norm decreases monotonically for 0 < alpha < 2 / sigma_max(G)^2, and
sigma_max(G) <= ||G||_inf on any horizon: :func:`safe_step` returns the step
in that range that balances the contraction at DC and at the gain peak. A line search on the model
(``line_search=True``) takes the exact minimiser along -G* e of the model's
predicted error instead.

The learning loop (:func:`learn`) runs trials on any plant (a callable that
maps a command to the measured output), keeps every iteration's record, stops
on ||e|| or ||du||, and guards against divergence: when the error's 2-norm grows for
``patience`` trials in a row beyond ``growth_tolerance`` of the best while
the max error does not fall, it stops and keeps the best iterate (a trial
whose max error fell is not diverging, whatever its 2-norm did). A plant failure (non-finite output, an exception
of any type raised by the plant) ends the run the same way, with the reason recorded
and every trial before it kept; KeyboardInterrupt and SystemExit are not caught.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .discretize import DiscreteModel
from .errors import FFCoreError, LearningError
from .metrics import first_applied, settling, tracking

__all__ = ["ILCOptions", "ILCIteration", "ILCResult", "safe_step", "gradient_update", "learn"]


@dataclass(frozen=True)
class ILCOptions:
    """Options of :func:`learn`.

    Attributes
    ----------
    alpha : float or None
        Step size; None = :func:`safe_step` of the model.
    line_search : bool
        Choose each step by exact line search on the model (alpha ignored).
    max_iterations : int
        Trials after the initial one.
    tol_error : float
        Stop when max |y - y*| falls below this [m] (0 = never).
    tol_update : float
        Stop when max |du| falls below this [m] (0 = never).
    growth_tolerance : float
        Relative growth of the error 2-norm over the best one counted as growth.
    patience : int
        Consecutive growing trials that stop the run (divergence guard).
    hold_from : int or None
        Hold the correction constant from this sample on (du[k] = du[hold_from]
        for k >= hold_from): a point-to-point move ends at rest, and without it
        the last samples of a finite trial are almost unreachable (an input
        can only affect later outputs), so their error would barely shrink.
        The descent direction is then P P^T G* e, P = [I, 1/sqrt(n)] the
        orthonormal hold map (the tail of G* e replaced by its mean).
    """

    alpha: float | None = None
    line_search: bool = False
    max_iterations: int = 10
    tol_error: float = 0.0
    tol_update: float = 0.0
    growth_tolerance: float = 0.05
    patience: int = 2
    hold_from: int | None = None

    def __post_init__(self):
        if self.alpha is not None and not (self.alpha > 0 and math.isfinite(self.alpha)):
            raise LearningError(f"alpha must be a positive finite number, got {self.alpha!r}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 0):
            raise LearningError(f"max_iterations must be an integer >= 0, got {self.max_iterations!r}")
        for name in ("tol_error", "tol_update", "growth_tolerance"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise LearningError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (isinstance(self.patience, int) and self.patience >= 1):
            raise LearningError(f"patience must be an integer >= 1, got {self.patience!r}")
        if self.hold_from is not None and not (isinstance(self.hold_from, int) and self.hold_from >= 1):
            raise LearningError(f"hold_from must be None or an integer >= 1, got {self.hold_from!r}")


@dataclass(frozen=True)
class ILCIteration:
    """One trial. Iteration 0 is the run with the initial input."""

    iteration: int
    command: np.ndarray
    output: np.ndarray
    error_norm: float          # ||y - y*||_2 [m]
    max_abs_error_m: float
    rms_error_m: float
    update_norm: float         # max |du| that produced this trial's command [m] (0 for iteration 0)
    alpha: float               # step that produced it (0 for iteration 0)
    settle_s: float | None     # settling into the target band, from the first applied command sample


@dataclass(frozen=True)
class ILCResult:
    iterations: list[ILCIteration]
    best: int                  # index of the iterate with the smallest error norm
    stopped: str               # why the loop ended
    reference: np.ndarray = field(repr=False)

    @property
    def best_iteration(self) -> ILCIteration:
        return self.iterations[self.best]

    @property
    def final(self) -> ILCIteration:
        return self.iterations[-1]


def safe_step(model: DiscreteModel) -> float:
    """2 / (G(1)^2 + ||G||_inf^2): inside the monotone range (0, 2 / ||G||_inf^2).

    The step that balances the contraction |1 - alpha sigma^2| of the error at
    DC (sigma = |G(1)|, what a point-to-point move's error is mostly made of)
    and at the gain peak (sigma = ||G||_inf): both become
    (||G||^2 - G(1)^2) / (||G||^2 + G(1)^2) (0.24 for the paper's model).

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> round(safe_step(zoh(ContinuousModel.from_data(load_model()), 100e3)), 4)
    0.8174
    """
    peak, dc = model.hinf_norm(), abs(model.dc_gain)
    return 2.0 / (dc**2 + peak**2)


def _hold_project(x: np.ndarray, k: int | None) -> np.ndarray:
    """P P^T with P = [I, 1/sqrt(n)] (orthonormal columns): the tail from k replaced by its mean.

    Normalised so that the held coordinate has the same scale as the others:
    the spectral norm of G P stays that of G and the step sizes keep meaning.
    """
    if k is None or k >= x.size:
        return x
    out = x.copy()
    out[k:] = x[k:].mean()
    return out


def gradient_update(model: DiscreteModel, error: np.ndarray, alpha: float | None = None, *,
                    line_search: bool = False, hold_from: int | None = None) -> tuple[np.ndarray, float]:
    """Eq. (8): du = -alpha G* e; returns (du, alpha used).

    With ``line_search`` alpha minimises ||e - alpha G du_dir||_2 on the model.
    With ``hold_from`` the direction is P P^T G* e (see :class:`ILCOptions`).
    """
    e = np.asarray(error, dtype=float)
    if not np.all(np.isfinite(e)):
        k = int(np.flatnonzero(~np.isfinite(e))[0])
        raise LearningError(f"tracking error has a non-finite value {float(e[k])!r} at sample {k}")
    G = model.as_filter()
    g = _hold_project(G.adjoint(e), hold_from)
    if line_search:
        Gg = G.apply_causal(g)
        denom = float(Gg @ Gg)
        alpha = float(e @ Gg) / denom if denom > 0 else 0.0
    elif alpha is None:
        alpha = safe_step(model)
    elif not (alpha > 0 and math.isfinite(alpha)):
        raise LearningError(f"alpha must be a positive finite number, got {alpha!r}")
    return -alpha * g, float(alpha)


def learn(plant: Callable[[np.ndarray, int], np.ndarray], model: DiscreteModel, u0: np.ndarray,
          reference: np.ndarray, *, target: float, epsilon: float, options: ILCOptions = ILCOptions(),
          progress: Callable[[ILCIteration], None] | None = None,
          update: Callable[[np.ndarray], tuple[np.ndarray, float]] | None = None) -> ILCResult:
    """Run Algorithm 1 (or another update law through `update`).

    Parameters
    ----------
    plant : callable (command, trial) -> measured output
        One trial on the system (same length as the command, at rest before sample 0).
    model : DiscreteModel
        The model whose adjoint gives the descent direction.
    u0 : ndarray
        Initial command u* (from a feedforward design, or zeros).
    reference : ndarray
        y* on the same grid (G u*, or a shifted y_des).
    target, epsilon : float
        Final position and band [m], for each trial's settling time.
    update : callable error -> (du, step), optional
        The update law; default :func:`gradient_update` with `options`
        (alpha, line_search, hold_from). Another law (see
        :mod:`ffcore.ilc_methods`) gets the error y - y* of the trial just
        played and returns the correction and the step it took; the loop,
        the stopping rules and the divergence guard stay the same.

    Examples
    --------
    >>> from ffcore import ContinuousModel, design, load_model, zoh
    >>> from ffcore.spec import Spec
    >>> d = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> ff = design("aci", d, Spec().profile(), epsilon=1e-6)
    >>> y_star = d.simulate(ff.command)
    >>> res = learn(lambda u, k: d.simulate(u), d, 0.9 * ff.command, y_star, target=500e-6, epsilon=1e-6,
    ...             options=ILCOptions(max_iterations=3))      # the model as the plant: monotone
    >>> errors = [it.max_abs_error_m for it in res.iterations]
    >>> len(errors), all(b < a for a, b in zip(errors, errors[1:]))
    (4, True)
    """
    u = np.array(u0, dtype=float)
    ref = np.asarray(reference, dtype=float)
    if u.ndim != 1 or u.shape != ref.shape:
        raise LearningError(f"command has shape {u.shape} and reference {ref.shape}; expected equal 1-D shapes")
    if not np.all(np.isfinite(u)):
        raise LearningError("the initial command has non-finite values")
    alpha = options.alpha if (options.alpha is not None or options.line_search) else safe_step(model)
    records: list[ILCIteration] = []
    best = 0
    growing = 0
    stopped = f"reached max_iterations = {options.max_iterations}"
    du_norm, step = 0.0, 0.0
    for it in range(options.max_iterations + 1):
        try:
            y = np.asarray(plant(u, it), dtype=float)
            if y.shape != u.shape:
                raise LearningError(f"plant returned shape {y.shape}; expected {u.shape}")
            tr = tracking(y, ref)
        except Exception as exc:  # noqa: BLE001 - any plant failure ends the run, the history kept
            # (a vendor's plant may raise anything; KeyboardInterrupt and SystemExit still propagate)
            what = str(exc) if isinstance(exc, FFCoreError) else f"{type(exc).__name__}: {exc}"
            stopped = f"trial {it} failed: {what}; kept the best iterate ({best})"
            break
        e = y - ref
        st = settling(y, target, epsilon, model.dt, start=first_applied(u))
        rec = ILCIteration(it, u.copy(), y, float(np.linalg.norm(e)), tr.max_abs_error_m, tr.rms_error_m,
                           du_norm, step, st.time_s)
        records.append(rec)
        if progress is not None:
            progress(rec)
        if rec.error_norm < records[best].error_norm:
            best, growing = it, 0
        elif (rec.error_norm > records[best].error_norm * (1 + options.growth_tolerance)
              and rec.max_abs_error_m >= records[-2].max_abs_error_m):
            growing += 1
            if growing >= options.patience:
                stopped = (f"diverging: the error grew for {growing} trials in a row "
                           f"({records[best].error_norm:.3g} -> {rec.error_norm:.3g}); kept the best iterate ({best})")
                break
        if options.tol_error > 0 and rec.max_abs_error_m < options.tol_error:
            stopped = f"max |y - y*| = {rec.max_abs_error_m:.3g} m below tol_error"
            break
        if it == options.max_iterations:
            break
        if update is None:
            du, step = gradient_update(model, e, alpha, line_search=options.line_search, hold_from=options.hold_from)
        else:
            du, step = update(e)
            du = np.asarray(du, dtype=float)
            if du.shape != u.shape or not np.all(np.isfinite(du)):
                raise LearningError(f"the update law returned shape {du.shape} or non-finite values; "
                                    f"expected {u.shape} finite values")
        du_norm = float(np.max(np.abs(du)))
        if options.tol_update > 0 and du_norm < options.tol_update:
            stopped = f"max |du| = {du_norm:.3g} m below tol_update"
            break
        u = u + du
    if not records:
        raise LearningError(f"the initial trial failed: {stopped}")
    return ILCResult(iterations=records, best=best, stopped=stopped, reference=ref)
