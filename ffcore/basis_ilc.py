"""Learning the corrective filter from trials: theta by least squares through the model, or by instrumental variables.

The command of trial k is u_k = u* + Phi theta_k (:mod:`ffcore.basis`: Phi
holds the basis functions of the reference on the trial grid). After the
trial, with its error e_k = y_k - y*:

``"ls"`` (least squares through the model)
    dtheta = argmin ||e_k + Z dtheta||^2 + w ||dtheta_F||^2 (scaled), Z = G Phi,
    the model's response to each function. This is norm-optimal ILC
    restricted to the span of the basis (a Gauss-Newton step on theta); its
    gradient Z^T e = Phi^T G^T e is Algorithm 1's G* e projected on the basis.
    The regressor Z is computed from the model and y*, not from measurements:
    zero-mean measurement noise in e_k moves dtheta by a zero-mean amount
    (unbiased), but the fixed point, Z^T e = 0, is where the *model* says the
    error is orthogonal to the basis.
``"iv"`` (instrumental variables)
    dtheta solves Z^T (e_k + X_k dtheta) + w dtheta_F = 0 with X_k the
    plant's response to each function *estimated from the trial's measured
    output* (:meth:`ffcore.basis.Basis.measured_response`: the LTI functions
    commute with the plant, so G phi(y_k) is G_p phi(y*) up to the model
    output of the learned correction) and Z as the instruments: a Newton step
    with the data's Jacobian. X_k carries the measurement noise, so the plain
    least-squares estimate with it, argmin ||e_k + X_k dtheta||, is biased
    (X^T X holds the noise's energy: the gains shrink, jerk and snap the most,
    whose stencils amplify white noise by 1/dt^3 and 1/dt^4); the instruments
    Z are uncorrelated with the noise, so the estimate stays unbiased
    (``tests/test_basis_ilc.py`` shows both over seeded noise). The taps on u*
    (``command-fir``) keep the model's column in X_k, as the Coulomb terms do:
    adjacent shifts of u* are nearly the same function (their scaled model
    responses have condition 2.4e4 on the paper's move; 9.5e4 with the
    derivative terms, against 54 for the derivative terms alone), and the
    data's columns, off the model's by the stage's mismatch in that nearly
    singular direction, halve the system's smallest singular value: the
    Newton step overshot there and the campaign grew trial after trial
    (measured over 8 trials, error norm: 1-sample delay stage 71 um -> 1.3e5 um,
    friction x2 up and down between 2 and 12 um, 1.98 -> 4.10 um at trial 7). With the model's
    columns for the taps the campaigns fall like least squares'
    (``tests/test_basis_ilc.py``); the derivative and FIR-on-y* gains keep the
    data's Jacobian.

Numerics: the columns are scaled to unit model response (s_i = ||Z_i||, so
the coefficients are well conditioned whatever their units); the stacked
matrix A = [Z S^-1; sqrt(w) E_F] (E_F: one row per FIR function, the weight on
their scaled coefficients; w = 0 drops them) is factored once per trial grid
by Householder QR. A function whose scaled column lies within
:data:`~ffcore.spec.BASIS_RANK_RTOL` of the span of the ones before it (|R_jj|
below it) is redundant on this trial's data and refused, naming it and the
functions it is a combination of. "ls" is then a triangular solve of
R dtheta = -Q^T b, "iv" an LU solve of (Q^T X_a) dtheta = -Q^T b. O(N p^2)
once, O(N p) per trial, p the number of functions; no N x N matrix.

The learned filter (:class:`BasisFilter`: the basis, theta, the trial set-up it
was learned with) is what carries over: on another move the command is the
plain feedforward of that move plus Phi(y*_new) theta, without new trials.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from .atomic import write_text_atomic
from .basis import Basis, BasisError, BasisSpec
from .discretize import DiscreteModel
from .ilc import ILCOptions, learn
from .spec import BASIS_ESTIMATORS, BASIS_RANK_RTOL

__all__ = ["BasisSolver", "BasisUpdate", "BasisFilter", "FILTER_SCHEMA", "redundancy_message", "learn_basis"]

#: schema of a learned corrective filter's file
FILTER_SCHEMA = "ffcore.basis-filter/1"


def redundancy_message(names, R: np.ndarray, rtol: float) -> str | None:
    """Why the factored basis is rank-deficient (None when it is not).

    ``R`` is the triangular factor of the scaled, stacked basis (unit columns);
    function j is redundant when |R_jj| < rtol: its column is within rtol of
    the span of the columns before it, with the coefficients
    c = R[:j, :j]^-1 R[:j, j] (named where |c_i| is at least 1e-6 of the largest).
    """
    d = np.abs(np.diag(R))
    bad = [j for j in range(d.size) if not d[j] >= rtol]
    if not bad:
        return None
    j = bad[0]
    if j == 0:
        of = "it is zero on this trial's data"
    else:
        c = sla.solve_triangular(R[:j, :j], R[:j, j]) if np.all(d[:j] >= rtol) else np.ones(j)
        big = np.abs(c) >= 1e-6 * np.max(np.abs(c)) if np.any(c) else np.zeros(j, bool)
        parts = [names[i] for i in range(j) if big[i]]
        of = (f"its model response is within {d[j]:.2g} of its norm of a combination of {', '.join(parts)}"
              if parts else "it is zero on this trial's data")
    others = [names[k] for k in bad[1:]]
    more = f" (also redundant: {', '.join(others)})" if others else ""
    return (f"the basis is rank-deficient on this trial's data: {names[j]} is redundant, {of}{more}; remove "
            "functions (fewer taps, other families) or give the FIR families a weight > 0")


class BasisSolver:
    """The factored least-squares problem of one basis on one trial grid (see the module docstring).

    Parameters
    ----------
    model : DiscreteModel
        G, applied as its SOS filter.
    basis : Basis, or a sequence of Basis
        The functions on the trial grid; several (the same functions on several moves' grids, played in the
        same campaign): Z stacks each one's model response (G applied to each move from rest), and the
        error and output of a step are the moves' records concatenated in the same order.
    weight : float
        w >= 0 on the FIR families' scaled coefficients (against ||e||^2 [m^2]).
    estimator : {"ls", "iv"}
    rtol : float
        Rank tolerance on |R_jj| (unit columns).

    Raises
    ------
    BasisError
        A function that is zero or redundant on the trial's data (named), an
        unknown estimator, a negative weight.
    """

    def __init__(self, model: DiscreteModel, basis: Basis, *, weight: float, estimator: str = "ls",
                 rtol: float = BASIS_RANK_RTOL):
        if estimator not in BASIS_ESTIMATORS:
            raise BasisError(f"estimator {estimator!r} is unknown; expected one of {BASIS_ESTIMATORS}")
        if not (weight >= 0 and math.isfinite(weight)):
            raise BasisError(f"weight must be a finite number >= 0, got {weight!r}")
        self.bases = tuple(basis) if isinstance(basis, (list, tuple)) else (basis,)
        if not self.bases or any(b.names != self.bases[0].names for b in self.bases):
            raise BasisError("the bases of a stacked solve must be the same functions on each move's grid")
        basis = self.bases[0]
        self.model, self.basis = model, basis
        self.weight, self.estimator = float(weight), estimator
        self.G = model.as_filter()
        self.Z = np.vstack([b.filtered(self.G) for b in self.bases])
        self.scale = np.sqrt(np.sum(self.Z * self.Z, axis=0))
        zero = [basis.names[i] for i in range(basis.size) if not self.scale[i] > 0]
        if zero:
            raise BasisError(f"the basis is rank-deficient on this trial's data: {', '.join(zero)} "
                             f"{'is' if len(zero) == 1 else 'are'} zero (no model response on this trial); remove "
                             "them (command-fir needs a non-zero initial command)")
        self.penalty_rows = np.flatnonzero(basis.penalised) if self.weight > 0 else np.zeros(0, int)
        #: the functions whose column the "iv" regressor takes from the model, not the data: the taps on u*
        #: (see the module docstring)
        self.model_columns = np.array([k == "command" for k in basis.kinds], dtype=bool)
        A = self._stack(self.Z)
        self.Q, self.R = np.linalg.qr(A, mode="reduced")
        why = redundancy_message(basis.names, self.R, rtol)
        if why:
            raise BasisError(why)

    @property
    def samples(self) -> int:
        """Samples of the stacked records (one move's trial grid unless several bases were given)."""
        return sum(b.samples for b in self.bases)

    def _stack(self, M: np.ndarray) -> np.ndarray:
        """[M S^-1; sqrt(w) E_F]."""
        Ms = M / self.scale
        if self.penalty_rows.size == 0:
            return Ms
        E = np.zeros((self.penalty_rows.size, self.basis.size))
        E[np.arange(self.penalty_rows.size), self.penalty_rows] = math.sqrt(self.weight)
        return np.vstack([Ms, E])

    def step(self, error, *, output=None) -> np.ndarray:
        """dtheta [the functions' units] from the trial's error e = y - y* [m] (and, for "iv", its output y [m])."""
        e = np.asarray(error, dtype=float)
        if e.shape != (self.samples,):
            raise BasisError(f"the error has shape {e.shape}; expected ({self.samples},)")
        bad = np.flatnonzero(~np.isfinite(e))
        if bad.size:
            raise BasisError(f"the error has a non-finite value {float(e[bad[0]])!r} at sample {int(bad[0])}")
        rhs = -(self.Q[:self.samples].T @ e)
        if self.estimator == "ls":
            d = sla.solve_triangular(self.R, rhs)
        else:
            if output is None:
                raise BasisError("the iv estimator needs the trial's measured output")
            y = np.asarray(output, dtype=float)
            if y.shape != (self.samples,):
                raise BasisError(f"the output has shape {y.shape}; expected ({self.samples},)")
            cut = np.cumsum([0] + [b.samples for b in self.bases])
            X = np.vstack([b.measured_response(y[i:j], self.G, self.Z[i:j])
                           for b, i, j in zip(self.bases, cut[:-1], cut[1:])])
            X[:, self.model_columns] = self.Z[:, self.model_columns]     # the taps on u*: the model's columns
            M = self.Q.T @ self._stack(X)
            try:
                lu = sla.lu_factor(M, check_finite=True)
            except (ValueError, sla.LinAlgError) as exc:
                raise BasisError(f"instrumental variables: the trial's data-driven regressor is unusable ({exc})") \
                    from None
            piv = np.abs(np.diag(lu[0]))
            if not np.all(piv > BASIS_RANK_RTOL * max(float(np.max(piv)), 1e-300)):
                k = int(np.argmin(piv))
                raise BasisError(f"instrumental variables: the trial's data-driven regressor is singular against the "
                                 f"model's instruments at {self.basis.names[k]} (pivot {piv[k]:.2g}); use estimator ls")
            d = sla.lu_solve(lu, rhs)
        return d / self.scale

    def predicted_error(self, error, dtheta) -> np.ndarray:
        """The model's prediction of the next trial's error, e + Z dtheta [m]."""
        return np.asarray(error, dtype=float) + self.Z @ np.asarray(dtheta, dtype=float)


class BasisUpdate:
    """The basis law as an update for :func:`ffcore.ilc.learn`: error -> (du, 1.0), keeping theta.

    Parameters
    ----------
    model : DiscreteModel
    spec : BasisSpec
    reference : ndarray
        y* on the trial grid [m] (the basis is built on it).
    command : ndarray
        u* on the trial grid [m] (the ``command-fir`` family's input).
    weight, estimator
        See :class:`BasisSolver`.
    theta : array_like, optional
        Starting coefficients (a filter learned before); default zeros.
    window : ndarray, optional
        The rest window of the functions of y* (:func:`ffcore.basis.rest_window`).

    Attributes
    ----------
    basis : Basis
    solver : BasisSolver
    theta : ndarray
        The coefficients of the command the next trial plays.
    history : list of ndarray
        theta of every trial so far (history[k]: trial k's), the next one last.
    """

    def __init__(self, model: DiscreteModel, spec: BasisSpec, *, reference, command, weight: float,
                 estimator: str = "ls", theta=None, window=None):
        self.reference = np.asarray(reference, dtype=float)
        self.basis = spec.build(self.reference, model.dt, command=command, window=window)
        self.solver = BasisSolver(model, self.basis, weight=weight, estimator=estimator)
        self.theta = np.zeros(self.basis.size) if theta is None else np.array(theta, dtype=float)
        if self.theta.shape != (self.basis.size,):
            raise BasisError(f"theta has shape {self.theta.shape}; expected ({self.basis.size},)")
        self.history = [self.theta.copy()]

    def __call__(self, error, output=None) -> tuple[np.ndarray, float]:
        """(Phi dtheta, 1.0) from the trial's error e = y - y* (and its measured output y; default y* + e)."""
        e = np.asarray(error, dtype=float)
        if self.solver.estimator == "iv" and output is None:
            output = self.reference + e
        d = self.solver.step(e, output=output)
        self.theta = self.theta + d
        self.history.append(self.theta.copy())
        return self.basis.matrix @ d, 1.0

    def filter(self, trial: int | None = None, *, learned_on: dict | None = None) -> "BasisFilter":
        """theta of `trial` (default: the current one) as a portable :class:`BasisFilter`."""
        theta = self.theta if trial is None else self.history[trial]
        return BasisFilter(spec=self.basis.spec, names=self.basis.names, theta=tuple(theta),
                           sample_rate_hz=1.0 / self.solver.model.dt, learned_on=dict(learned_on or {}))


@dataclass(frozen=True)
class BasisFilter:
    """A learned corrective filter: the basis, its coefficients, and the set-up they were learned with.

    Attributes
    ----------
    spec : BasisSpec
    names : tuple of str
        The functions (spec.names).
    theta : tuple of float
        Their coefficients, in their units (:mod:`ffcore.basis`).
    sample_rate_hz : float
        The FIR taps are per sample: the filter applies at this rate only.
    learned_on : dict
        What it was learned on (move, profile, initial design, reference, law, trials): reported, and
        the initial design and reference kind are checked where it is applied (the basis acts on
        y* and u*, which depend on them).
    """

    spec: BasisSpec
    names: tuple[str, ...]
    theta: tuple[float, ...]
    sample_rate_hz: float
    learned_on: dict = field(default_factory=dict)

    def __post_init__(self):
        if tuple(self.names) != self.spec.names:
            raise BasisError(f"filter names {tuple(self.names)} do not match its basis {self.spec.names}")
        th = tuple(float(t) for t in self.theta)
        if len(th) != len(self.names) or not all(math.isfinite(t) for t in th):
            raise BasisError(f"filter theta must be {len(self.names)} finite numbers, got {self.theta!r}")
        object.__setattr__(self, "theta", th)
        object.__setattr__(self, "names", tuple(self.names))

    def correction(self, reference, dt: float, *, command=None, window=None) -> np.ndarray:
        """du = Phi(y*, u*) theta on another move's trial grid [m] (with that move's rest `window`, if any).

        Raises
        ------
        BasisError
            A sample period other than the filter's, or the basis's own errors.
        """
        if abs(1.0 / dt - self.sample_rate_hz) > 1e-9 * self.sample_rate_hz:
            raise BasisError(f"the filter was learned at {self.sample_rate_hz:g} Hz; this trial runs at "
                             f"{1.0 / dt:g} Hz (its FIR taps are per sample)")
        return self.spec.build(reference, dt, command=command, window=window).correction(np.asarray(self.theta))

    def to_json(self) -> dict:
        return {"schema": FILTER_SCHEMA, "basis": self.spec.to_json(), "names": list(self.names),
                "theta": list(self.theta), "sample_rate_hz": self.sample_rate_hz, "learned_on": self.learned_on}

    @classmethod
    def from_json(cls, d) -> "BasisFilter":
        if not isinstance(d, dict) or d.get("schema") != FILTER_SCHEMA:
            raise BasisError(f"not a {FILTER_SCHEMA} filter")
        try:
            return cls(spec=BasisSpec.from_json(d["basis"]), names=tuple(d["names"]), theta=tuple(d["theta"]),
                       sample_rate_hz=float(d["sample_rate_hz"]), learned_on=dict(d.get("learned_on", {})))
        except (KeyError, TypeError) as exc:
            raise BasisError(f"{FILTER_SCHEMA} filter is malformed: missing or mistyped {exc}") from None

    def save(self, path) -> Path:
        """Write the filter as JSON, atomically (whole or not at all)."""
        return write_text_atomic(path, json.dumps(self.to_json(), indent=1) + "\n")

    @classmethod
    def load(cls, path) -> "BasisFilter":
        try:
            raw = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise BasisError(f"filter file {str(path)!r} cannot be read: {exc}") from None
        try:
            return cls.from_json(raw)
        except BasisError as exc:
            raise BasisError(f"filter file {str(path)!r}: {exc}") from None


def learn_basis(plant, model: DiscreteModel, initial_command, reference, *, target: float, epsilon: float,
                spec: BasisSpec = BasisSpec(), weight: float = 0.0, estimator: str = "ls", theta=None,
                window=None, options=None, progress=None):
    """Trials with the basis law from u* + Phi theta: (:class:`ffcore.ilc.ILCResult`, :class:`BasisUpdate`).

    The loop, the stopping rules and the divergence guard are :func:`ffcore.ilc.learn`'s
    (``options.hold_from`` is not used: the correction rests with y* and u*). The returned
    update holds the last theta; its filter is :meth:`BasisUpdate.filter`.
    """
    u_star = np.asarray(initial_command, dtype=float)
    upd = BasisUpdate(model, spec, reference=reference, command=u_star, weight=weight, estimator=estimator,
                      theta=theta, window=window)
    start = u_star + upd.basis.correction(upd.theta)
    res = learn(plant, model, start, reference, target=target, epsilon=epsilon,
                options=options if options is not None else ILCOptions(), progress=progress, update=upd)
    return res, upd
