"""Faster learning laws beside Algorithm 1: norm-optimal ILC, conjugate gradients, Q-filter.

Every law here predicts with the model G (the lifted lower-triangular Toeplitz
matrix of the discrete model on the trial's horizon) and uses it only through
O(N) filtering: ``G x`` is :meth:`DigitalFilter.apply_causal`, ``G^T x`` is
:meth:`DigitalFilter.adjoint` (time reversal). No N x N matrix is formed.

With ``hold_from = k`` the correction is parametrised as du = P v, with
P = [I_k, 1/sqrt(n) 1] the orthonormal hold map of :class:`ffcore.ilc.ILCOptions`
(the tail from k is one coordinate): ||du|| = ||v||, and every law below
works on v.

``"gradient"``
    Algorithm 1, eq. (8): du = -alpha P P^T G^T e (:func:`ffcore.ilc.gradient_update`).
``"norm-optimal"``
    du minimises ||e + G du||^2 + w ||du||^2, the model's prediction of the
    next trial's error plus a weight on the input change (Amann, Owens and
    Rogers, "Iterative learning control for discrete-time systems with
    exponential rate of convergence", IEE Proc. D 143, 1996), solved exactly
    as the finite-horizon LQ problem it is (:mod:`ffcore.norm_optimal`: a
    Riccati recursion once per model, weight, length and hold, then one
    backward and one forward pass per update, O(N n)). On the exact model the error contracts by
    w / (sigma^2 + w) along each singular direction: monotone for any w > 0,
    and w trades speed against robustness.
``"gauss-newton"``
    The same least squares with w = 0 (a Gauss-Newton step on the model),
    regularised by truncating the inner conjugate-gradient iteration (CGLS) at
    ``inner_iterations`` steps: the small singular values that the
    non-minimum-phase zeros put into G are reached last, so a truncated solve
    leaves them alone.
``"cg"``
    Nonlinear conjugate gradients *across trials* (Polak-Ribiere with
    restarts, PR+): the gradient g_k = P P^T G^T e_k is measured on the
    plant's error, the direction d_k = -g_k + beta_k d_{k-1}, and the step is
    the exact minimiser of the model's predicted error ||e_k + a G d_k||^2. On
    the exact linear model this is CGLS, one iteration per trial.

``"basis"``
    A corrective filter du = Phi theta on a basis of functions of the
    reference (:mod:`ffcore.basis`), theta learned by least squares through
    the model or by instrumental variables (:mod:`ffcore.basis_ilc`). Unlike
    the laws above it learns a filter, not a record: it carries over to other
    moves. It keeps theta across calls.

A **Q-filter** (``q_cutoff_hz``) makes any law robust to model error at high
frequency: the learned correction Delta = u - u0 is filtered at every trial,
Delta_{k+1} = Q (Delta_k + du_k), with Q a zero-phase Butterworth low-pass
(forward-backward, gain |B(f)|^2: -6 dB at the cutoff, no phase). Where the
model's phase is wrong the unfiltered error grows from trial to trial; with Q
the map Delta -> Q (I - L G_p) Delta contracts wherever |Q| is small enough,
at the price of not learning there. Choose the cutoff below the frequencies
whose phase the model does not know (:data:`DEFAULT_Q_CUTOFF_HZ`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from .lazy import signal as sig
from scipy.sparse.linalg import LinearOperator, lsqr

from .basis import BasisSpec
from .basis_ilc import BasisUpdate
from .checks import integer_at_least
from .discretize import DiscreteModel
from .errors import LearningError
from .ilc import ILCOptions, ILCResult, gradient_update, learn, safe_step
from .norm_optimal import norm_optimal_gains
from .spec import BASIS_ESTIMATORS, UPDATE_LAWS

__all__ = ["LAWS", "LearningLaw", "InnerSolve", "ZeroPhaseLowpass", "HoldMap", "norm_optimal_update",
           "gauss_newton_update", "make_update", "learn_with", "DEFAULT_Q_CUTOFF_HZ"]

#: the update laws, by name (the names live in :mod:`ffcore.spec`)
LAWS = UPDATE_LAWS

#: Q-filter cutoff used by the comparison [Hz]: below the paper's 5.06 kHz
#: zero pair and the 6.94 kHz mode (1.8 % damping), where a few per cent of
#: frequency error turns the model's phase by up to 180 deg
DEFAULT_Q_CUTOFF_HZ = 4000.0


@dataclass(frozen=True)
class LearningLaw:
    """How the correction is computed from a trial's error (keyword options).

    Attributes
    ----------
    method : str
        One of :data:`LAWS`.
    weight : float
        w of ``"norm-optimal"``: weight on ||du||^2 against ||e||^2 (both in
        m^2; compare with |G(1)|^2 = 0.934 for the paper's model), > 0; of
        ``"basis"``: weight on the FIR families' scaled coefficient change
        (:class:`ffcore.basis_ilc.BasisSolver`), >= 0.
    alpha : float or None
        Step of ``"gradient"``; None = :func:`ffcore.ilc.safe_step`.
    inner_tol : float
        Relative residual at which the inner LSQR solve of ``"gauss-newton"`` stops.
    inner_iterations : int or None
        The truncation of ``"gauss-newton"``'s inner LSQR (None = 10).
        ``"norm-optimal"`` is solved exactly and takes neither.
    q_cutoff_hz : float or None
        Q-filter cutoff [Hz] (None = no Q-filter); see the module docstring.
    q_order : int
        Butterworth order of one pass (the zero-phase filter has twice the order).
    basis : BasisSpec
        The functions of ``"basis"``.
    estimator : {"ls", "iv"}
        How ``"basis"`` estimates theta: least squares through the model or instrumental variables.
    """

    method: str = "norm-optimal"
    weight: float = 0.02
    alpha: float | None = None
    inner_tol: float = 1e-10
    inner_iterations: int | None = None
    q_cutoff_hz: float | None = None
    q_order: int = 2
    basis: BasisSpec = BasisSpec()
    estimator: str = "ls"

    def __post_init__(self):
        if self.method not in LAWS:
            raise LearningError(f"learning law {self.method!r} is unknown; expected one of {LAWS}")
        if self.method == "basis":
            if not (self.weight >= 0 and math.isfinite(self.weight)):
                raise LearningError(f"weight must be a finite number >= 0, got {self.weight!r}")
        elif not (self.weight > 0 and math.isfinite(self.weight)):
            raise LearningError(f"weight must be a positive finite number, got {self.weight!r}")
        if self.estimator not in BASIS_ESTIMATORS:
            raise LearningError(f"estimator {self.estimator!r} is unknown; expected one of {BASIS_ESTIMATORS}")
        if not isinstance(self.basis, BasisSpec):
            raise LearningError(f"basis must be a BasisSpec, got {self.basis!r}")
        if self.alpha is not None and not (self.alpha > 0 and math.isfinite(self.alpha)):
            raise LearningError(f"alpha must be a positive finite number, got {self.alpha!r}")
        if not (0 < self.inner_tol < 1):
            raise LearningError(f"inner_tol must be in (0, 1), got {self.inner_tol!r}")
        if self.inner_iterations is not None and not (isinstance(self.inner_iterations, int)
                                                      and self.inner_iterations >= 1):
            raise LearningError(f"inner_iterations must be None or an integer >= 1, got {self.inner_iterations!r}")
        if self.q_cutoff_hz is not None and not (self.q_cutoff_hz > 0 and math.isfinite(self.q_cutoff_hz)):
            raise LearningError(f"q_cutoff_hz must be None or a positive finite number [Hz], got {self.q_cutoff_hz!r}")
        if not (isinstance(self.q_order, int) and 1 <= self.q_order <= 8):
            raise LearningError(f"q_order must be an integer in 1..8, got {self.q_order!r}")

    @property
    def label(self) -> str:
        """Short name for tables: the method, its weight, its Q-filter."""
        text = self.method
        if self.method == "norm-optimal":
            text += f" (w={self.weight:g})"
        elif self.method == "basis":
            text += f" ({self.basis.text}, {self.estimator})"
        if self.q_cutoff_hz is not None:
            text += f" + Q {self.q_cutoff_hz / 1e3:g} kHz"
        return text


@dataclass(frozen=True)
class InnerSolve:
    """Result of an inner least-squares solve.

    Attributes
    ----------
    du : ndarray
        The correction [m], held from `hold_from` when one was given.
    iterations : int
        Inner LSQR iterations taken (``"gauss-newton"``); 1 for the exact
        norm-optimal solve (one backward and one forward pass); 0 when the
        right-hand side P^T G^T e was zero (du = 0, nothing solved).
    relative_residual : float
        Of the normal equations, ||b - A v|| / ||b||, at the end (0 when b = 0).
    predicted_error_norm : float
        ||e + G du||_2 on the model [m].
    """

    du: np.ndarray
    iterations: int
    relative_residual: float
    predicted_error_norm: float


class HoldMap:
    """P = [I_k, 1/sqrt(n) 1]: the orthonormal map from k + 1 coordinates to a record held from k.

    Parameters
    ----------
    samples : int
        Record length N.
    hold_from : int or None
        First held sample k (None, or k >= N: no hold, P = I).
    fixed : bool
        The held tail is fixed (not learned): P = [I_k; 0], k coordinates
        (the final value is set by :func:`ffcore.holds.final_command` instead).
    """

    def __init__(self, samples: int, hold_from: int | None, *, fixed: bool = False):
        self.samples = int(samples)
        self.k = None if hold_from is None or hold_from >= samples else int(hold_from)
        self.fixed = bool(fixed) and self.k is not None
        self._s = None if self.k is None else math.sqrt(self.samples - self.k)

    @property
    def size(self) -> int:
        """Number of free coordinates."""
        if self.k is None:
            return self.samples
        return self.k if self.fixed else self.k + 1

    def restrict(self, x: np.ndarray) -> np.ndarray:
        """P^T x."""
        if self.k is None:
            return np.array(x, dtype=float)
        if self.fixed:
            return np.array(x[:self.k], dtype=float)
        return np.concatenate([x[:self.k], [x[self.k:].sum() / self._s]])

    def expand(self, v: np.ndarray) -> np.ndarray:
        """P v."""
        if self.k is None:
            return np.array(v, dtype=float)
        if self.fixed:
            return np.concatenate([v[:self.k], np.zeros(self.samples - self.k)])
        return np.concatenate([v[:self.k], np.full(self.samples - self.k, v[self.k] / self._s)])

    def project(self, x: np.ndarray) -> np.ndarray:
        """P P^T x: the tail from k replaced by its mean (by zero when fixed)."""
        return self.expand(self.restrict(x))


class ZeroPhaseLowpass:
    """Q: forward-backward Butterworth low-pass on a record, zero phase.

    The record is preceded by zeros (it starts from rest) and followed by its
    last value (it ends held) for ``pad`` samples before filtering, so a
    constant tail stays constant and nothing leaks in from outside.

    Parameters
    ----------
    cutoff_hz : float
        Cutoff of one pass [Hz]; the zero-phase gain there is 1/2 (-6 dB).
    dt : float
        Sample period [s].
    order : int
        Order of one pass.
    """

    def __init__(self, cutoff_hz: float, dt: float, order: int = 2):
        nyquist = 0.5 / dt
        if not 0 < cutoff_hz < nyquist:
            raise LearningError(f"q_cutoff_hz = {cutoff_hz!r} Hz must be between 0 and Nyquist ({nyquist:g} Hz)")
        self.cutoff_hz, self.dt, self.order = float(cutoff_hz), float(dt), int(order)
        self.sos = sig.butter(order, cutoff_hz, fs=1.0 / dt, output="sos")
        # the slowest pole's decay to 1e-12, in samples
        r = max(abs(p) for p in sig.sos2zpk(self.sos)[1])
        self.pad = int(math.ceil(math.log(1e-12) / math.log(r))) if r > 0 else 8

    def gain(self, f_hz) -> np.ndarray:
        """|Q| at `f_hz` [Hz]: |B(exp(j 2 pi f dt))|^2."""
        _, h = sig.sosfreqz(self.sos, worN=np.atleast_1d(np.asarray(f_hz, dtype=float)), fs=1.0 / self.dt)
        return np.abs(h) ** 2

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        ext = np.concatenate([np.zeros(self.pad), x, np.full(self.pad, x[-1])])
        return sig.sosfiltfilt(self.sos, ext, padtype=None)[self.pad:self.pad + x.size]


# --------------------------------------------------------------------------- inner solves


def _check_error(error) -> np.ndarray:
    e = np.asarray(error, dtype=float)
    if e.ndim != 1 or e.size < 2:
        raise LearningError(f"tracking error must be a 1-D record of at least 2 samples, got shape {e.shape}")
    if not np.all(np.isfinite(e)):
        k = int(np.flatnonzero(~np.isfinite(e))[0])
        raise LearningError(f"tracking error has a non-finite value {float(e[k])!r} at sample {k}")
    return e


def _normal_residual(G, P: HoldMap, e: np.ndarray, du: np.ndarray, weight: float, bnorm: float) -> float:
    """||P^T G^T (e + G du) + w P^T du|| / ||P^T G^T e||: the normal equations' relative residual, by filtering."""
    r = P.restrict(G.adjoint(e + G.apply_causal(du))) + weight * P.restrict(du)
    return float(np.linalg.norm(r)) / bnorm


def norm_optimal_update(model: DiscreteModel, error, *, weight: float, hold_from: int | None = None,
                        fixed_tail: bool = False) -> InnerSolve:
    """du = argmin ||e + G du||^2 + w ||du||^2 (du held from `hold_from`), exactly, in O(N n).

    The gains of the finite-horizon LQ problem (:func:`ffcore.norm_optimal.norm_optimal_gains`)
    are computed once per model, weight, length, hold and tail and cached; the
    update is one backward pass for the costate and one forward pass for du. The
    result's ``relative_residual`` is computed independently of that solve, from
    the normal equations (P^T G^T G P + w I) v = -P^T G^T e with G applied as its
    SOS filter and adjoint (three more passes): a check, about 1e-13 here.

    Parameters
    ----------
    model : DiscreteModel
        G.
    error : ndarray
        e = y - y* of the trial just played [m].
    weight : float
        w > 0 [dimensionless: m^2 of input change per m^2 of error].
    hold_from : int, optional
        See :class:`ffcore.ilc.ILCOptions`.
    fixed_tail : bool
        The tail from `hold_from` is not learned (du = 0 there; :class:`HoldMap`).

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> g = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> e = np.r_[np.zeros(50), np.full(150, 1e-6)]
    >>> s = norm_optimal_update(g, e, weight=0.02)
    >>> bool(s.predicted_error_norm < 0.1 * np.linalg.norm(e)), s.iterations, bool(s.relative_residual < 1e-10)
    (True, 1, True)
    """
    if not (weight > 0 and math.isfinite(weight)):
        raise LearningError(f"weight must be a positive finite number, got {weight!r}")
    e = _check_error(error)
    G = model.as_filter()
    P = HoldMap(e.size, hold_from, fixed=fixed_tail)
    bnorm = float(np.linalg.norm(P.restrict(G.adjoint(e))))
    if bnorm == 0.0:
        return InnerSolve(np.zeros_like(e), 0, 0.0, float(np.linalg.norm(e)))
    gains = norm_optimal_gains(model, float(weight), e.size, P.k, tail="fixed" if P.fixed else "held")
    du = gains.solve(e)
    residual = _normal_residual(G, P, e, du, float(weight), bnorm)
    return InnerSolve(du, 1, residual, float(np.linalg.norm(e + G.apply_causal(du))))


def gauss_newton_update(model: DiscreteModel, error, *, iterations: int = 10, hold_from: int | None = None,
                        rtol: float = 1e-10, fixed_tail: bool = False) -> InnerSolve:
    """du = argmin ||e + G du||^2, the least-squares solve truncated at `iterations` (LSQR, i.e. CGLS).

    Truncated CGLS on G^T G from du = 0 minimises the model's predicted
    error over the Krylov space of G^T G and G^T e; it reaches the small
    singular values (the non-minimum-phase directions) last, which keeps the
    step bounded. LSQR (Paige and Saunders 1982) after k steps from v = 0 is
    CGLS after k steps in exact arithmetic: the minimiser over the Krylov
    space K_k(A^T A, A^T b), A = G P (matrix-free: G by filtering, G^T by time
    reversal), b = -e. It stops at `rtol` or after `iterations` steps,
    whichever comes first.
    """
    integer_at_least("iterations", iterations, 1, LearningError)
    e = _check_error(error)
    G = model.as_filter()
    P = HoldMap(e.size, hold_from, fixed=fixed_tail)
    A = LinearOperator((e.size, P.size), matvec=lambda v: G.apply_causal(P.expand(v)),
                       rmatvec=lambda r: P.restrict(G.adjoint(r)), dtype=float)
    bnorm = float(np.linalg.norm(P.restrict(G.adjoint(e))))
    if bnorm == 0.0:
        return InnerSolve(np.zeros_like(e), 0, 0.0, float(np.linalg.norm(e)))
    v, _, its, *_ = lsqr(A, -e, atol=rtol, btol=rtol, conlim=0.0, iter_lim=iterations)
    du = P.expand(v)
    return InnerSolve(du, int(its), _normal_residual(G, P, e, du, 0.0, bnorm),
                      float(np.linalg.norm(e + G.apply_causal(du))))


# --------------------------------------------------------------------------- trial-to-trial laws


class _CGAcrossTrials:
    """Polak-Ribiere (PR+) conjugate gradients, one direction per trial, exact step on the model."""

    def __init__(self, model: DiscreteModel, hold: HoldMap):
        self.G = model.as_filter()
        self.hold = hold
        self.g_prev: np.ndarray | None = None
        self.d_prev: np.ndarray | None = None

    def __call__(self, e: np.ndarray) -> tuple[np.ndarray, float]:
        g = self.hold.project(self.G.adjoint(e))
        d = -g
        if self.g_prev is not None:
            beta = max(0.0, float(g @ (g - self.g_prev)) / float(self.g_prev @ self.g_prev))
            d = -g + beta * self.d_prev
            if float(d @ g) >= 0.0:      # not a descent direction: restart
                d = -g
        self.g_prev, self.d_prev = g, d
        Gd = self.G.apply_causal(d)
        denom = float(Gd @ Gd)
        step = -float(e @ Gd) / denom if denom > 0 else 0.0
        return step * d, step


def make_update(model: DiscreteModel, law: LearningLaw, *, samples: int, hold_from: int | None = None,
                reference=None, command=None, theta=None, basis_window=None,
                fixed_tail: bool = False) -> Callable[[np.ndarray], tuple[np.ndarray, float]]:
    """The update function of `law` for :func:`ffcore.ilc.learn` (``update=``).

    It maps the error of the trial just played to (du, step). ``"cg"``, the
    Q-filter and ``"basis"`` keep memory across calls (the previous direction,
    the learned correction, theta), so build a new one for every learning run.
    The step is the gradient's alpha, the CG line-search step, or 1 for the
    least-squares laws. With `fixed_tail` the tail from `hold_from` is not
    learned (du = 0 there). ``"basis"`` needs the `reference` y* and the
    `command` u* of the run (its functions' inputs, with the rest window `basis_window`) and may start from `theta`;
    it returns a :class:`ffcore.basis_ilc.BasisUpdate` (attribute ``theta``).
    Its correction is a function of y* and u*, which rest at the end of the
    trial: it needs no hold, and its tail is theta's (never fixed).
    """
    hold = HoldMap(samples, hold_from, fixed=fixed_tail)
    if law.method == "basis":
        if reference is None or command is None:
            raise LearningError("the basis law needs the run's reference y* and command u*")
        if fixed_tail:
            raise LearningError("the basis law's command is u* + Phi theta: its tail cannot be fixed apart from "
                                "theta (final_value free)")
        upd = BasisUpdate(model, law.basis, reference=reference, command=command, weight=law.weight,
                          estimator=law.estimator, theta=theta, window=basis_window)
        if upd.basis.samples != samples:
            raise LearningError(f"reference has {upd.basis.samples} samples; expected {samples}")
        if law.q_cutoff_hz is not None:
            raise LearningError("the basis law takes no Q-filter (its correction is a filter of y* already)")
        return upd
    if law.method == "gradient":
        alpha = safe_step(model) if law.alpha is None else law.alpha
        G = model.as_filter()

        def raw(e):
            if not hold.fixed:
                return gradient_update(model, _check_error(e), alpha, hold_from=hold.k)
            return -alpha * hold.project(G.adjoint(_check_error(e))), float(alpha)
    elif law.method == "norm-optimal":
        def raw(e):
            return norm_optimal_update(model, e, weight=law.weight, hold_from=hold.k, fixed_tail=hold.fixed).du, 1.0
    elif law.method == "gauss-newton":
        def raw(e):
            return gauss_newton_update(model, e, iterations=law.inner_iterations or 10, hold_from=hold.k,
                                       rtol=law.inner_tol, fixed_tail=hold.fixed).du, 1.0
    else:
        raw = _CGAcrossTrials(model, hold)
    if law.q_cutoff_hz is None:
        return raw
    q = ZeroPhaseLowpass(law.q_cutoff_hz, model.dt, law.q_order)
    learned = np.zeros(samples)

    def filtered(e):
        nonlocal learned
        du, step = raw(e)
        new = hold.project(q(learned + du))
        du, learned = new - learned, new
        return du, step

    return filtered


def learn_with(plant: Callable[[np.ndarray, int], np.ndarray], model: DiscreteModel, u0, reference, *,
               target: float, epsilon: float, law: LearningLaw = LearningLaw(),
               options: ILCOptions = ILCOptions(), progress=None) -> ILCResult:
    """:func:`ffcore.ilc.learn` with the update law `law` (same loop, stopping rules and divergence guard).

    ``options.hold_from`` holds the correction of every law; ``options.alpha``
    and ``line_search`` are Algorithm 1's and are ignored here (the gradient
    law takes ``law.alpha``).
    """
    u0 = np.asarray(u0, dtype=float)
    update = make_update(model, law, samples=u0.size, hold_from=options.hold_from, reference=reference, command=u0)
    return learn(plant, model, u0, reference, target=target, epsilon=epsilon, options=options,
                 progress=progress, update=update)
