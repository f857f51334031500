"""Adaptation within a move: the paper's adaptive FIR corrective filter, a filtered-reference LMS.

The paper's next step: "use an FIR filter with adaptive coefficients to
generate the corrective input (similar to the adaptive least mean square
filter)", so that no batch of trials is needed. Here the command is

    u_k = u*_k + phi_k^T w_k

with phi_k the basis functions of the reference at sample k (:mod:`ffcore.basis`;
FIR taps on y* are the paper's FIR filter, any family works) and w the
coefficients, adapted at every sample from the error e_k = y_k - y*_k measured
at t_k. The update is the *modified* filtered-reference LMS (Bjarnason 1992;
the filtered-x LMS of Morgan 1980 and Widrow with the plant's memory taken out
of the error):

    z_k   = (G Phi)_k                                  the filtered reference (model response to each function)
    e^_k  = e_k - (G du_played)_k + z_k^T w_k           the error the current w would have given
    w_k+1 = w_k - mu z_k e^_k,      du_k = phi_k^T w_k+1

On the model (plant = G) e^_k = e0_k + z_k^T w_k exactly (e0: the error of u*
alone), so the adaptation is LMS on a static regression, and for

    0 < mu < 2 / max_k ||z_k||^2

the coefficients stay bounded, the error's energy over a move of any length is
bounded by the initial coefficient distance and the best frozen-coefficient
residual, and when a frozen w makes the error zero the error tends to zero
(the proof, its assumptions and what it does not cover are in
``docs/design/lms.md``). The step is given normalised, mu = step / max_k ||z_k||^2
on unit-scaled functions: the bound is step < 2 (:data:`STEP_BOUND`), and a
step at or above it is refused.

On the real stage the model error of the played correction enters e^_k; that
loop is not covered by the proof (the averaged condition, that Z^T X has
eigenvalues with positive real parts, is measured by :func:`averaged_condition`).

The coefficients carry over from move to move (no batch update between them):
a machine that keeps moving keeps adapting.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .basis import Basis, BasisError
from .discretize import DiscreteModel
from .errors import LearningError
from .metrics import settling, tracking
from .spec import LMS_STEP

__all__ = ["STEP_BOUND", "LMSBound", "LMSMove", "LMSResult", "lms_bound", "adapt", "averaged_condition"]

#: the normalised step's stability bound: step = mu max_k ||z_k||^2 < 2
STEP_BOUND = 2.0


@dataclass(frozen=True)
class LMSBound:
    """The step-size bound of a basis on a trial grid.

    Attributes
    ----------
    zeta2 : float
        max_k ||z_k||^2 of the unit-scaled filtered reference [1].
    peak_sample : int
        The sample where it is reached.
    mu_max : float
        2 / zeta2: the largest step on the unit-scaled functions [1].
    """

    zeta2: float
    peak_sample: int
    mu_max: float

    def check(self, step: float) -> float:
        """`step` (normalised) when 0 < step < 2; otherwise an error saying the bound."""
        if not (step > 0 and math.isfinite(step)):
            raise LearningError(f"LMS step must be a positive finite number, got {step!r}")
        if step >= STEP_BOUND:
            raise LearningError(
                f"LMS step {step!r} is not below the stability bound {STEP_BOUND:g} (mu < 2 / max_k ||z_k||^2 = "
                f"{self.mu_max:.6g} on the unit-scaled basis, the peak at sample {self.peak_sample}; "
                "docs/design/lms.md)")
        return float(step)


def _scaled(basis: Basis, model: DiscreteModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    Z = basis.filtered(model.as_filter())
    s = np.sqrt(np.sum(Z * Z, axis=0))
    zero = [basis.names[i] for i in range(basis.size) if not s[i] > 0]
    if zero:
        raise BasisError(f"{', '.join(zero)} {'is' if len(zero) == 1 else 'are'} zero on this trial (no model response); "
                         "remove them from the basis")
    return basis.matrix / s, Z / s, s


def lms_bound(basis: Basis, model: DiscreteModel) -> LMSBound:
    """The bound of the module docstring for `basis` on its trial grid."""
    _, Z, _ = _scaled(basis, model)
    z2 = np.sum(Z * Z, axis=1)
    k = int(np.argmax(z2))
    return LMSBound(zeta2=float(z2[k]), peak_sample=k, mu_max=2.0 / float(z2[k]))


def averaged_condition(Z: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Eigenvalues of Z^T X (unit-scaled by Z's column norms): the averaged FxLMS condition.

    With X the plant's response to the functions (measured, :meth:`ffcore.basis.Basis.measured_response`)
    and Z the model's, slow adaptation is stable when every eigenvalue has a positive real part
    (the model's filtered reference is within 90 degrees of the plant's).
    """
    s = np.sqrt(np.sum(Z * Z, axis=0))
    return np.linalg.eigvals((Z / s).T @ (X / s))


class _ModelStepper:
    """G applied one sample at a time (scipy's sosfilt recursion, then gain and the delay)."""

    def __init__(self, model: DiscreteModel):
        g = model.as_filter()
        if not g.is_causal:
            raise LearningError("the LMS needs a causal model filter")
        if g.shift < 1:
            raise LearningError("the LMS needs a strictly proper model (its output at sample k may not depend "
                                "on the command at k); this model has a direct feedthrough")
        self.sos = [tuple(float(c) for c in row) for row in g.sos]
        self.gain, self.shift = float(g.gain), int(g.shift)
        self.z = [[0.0, 0.0] for _ in self.sos]
        self.pending = deque([0.0] * self.shift)

    def output(self) -> float:
        """(G x)_k for the inputs pushed so far (x_0 .. x_k-1)."""
        return self.pending[0]

    def push(self, x: float) -> None:
        for (b0, b1, b2, _a0, a1, a2), z in zip(self.sos, self.z):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        self.pending.popleft()
        self.pending.append(self.gain * x)


@dataclass(frozen=True, eq=False)
class LMSMove:
    """One move played while the coefficients adapt.

    Attributes
    ----------
    move : int
    command, output : ndarray
        The command played and the measured position [m].
    theta_start, theta_end : ndarray
        The coefficients at the move's first and after its last sample (the functions' units).
    max_abs_error_m, rms_error_m : float
        Of y - y* over the move's trial.
    settle_s : float or None
        Settling into the target band.
    theta_trace : ndarray or None
        With ``record=True``: the coefficients after each sample's update (N, p), the functions' units.
    """

    move: int
    command: np.ndarray = field(repr=False)
    output: np.ndarray = field(repr=False)
    theta_start: np.ndarray = field(repr=False)
    theta_end: np.ndarray = field(repr=False)
    max_abs_error_m: float
    rms_error_m: float
    settle_s: float | None
    theta_trace: np.ndarray | None = field(default=None, repr=False)


@dataclass(frozen=True, eq=False)
class LMSResult:
    moves: list
    theta: np.ndarray           # after the last move
    bound: LMSBound
    step: float                 # normalised
    names: tuple

    @property
    def final(self) -> LMSMove:
        return self.moves[-1]


def adapt(plant, model: DiscreteModel, basis: Basis, *, initial_command, reference, target: float,
          epsilon: float, moves: int, step: float = LMS_STEP, theta=None, record: bool = False,
          hold_from: int | None = None, progress: Callable[[LMSMove], None] | None = None) -> LMSResult:
    """Play `moves` moves one after the other, adapting the coefficients at every sample.

    Parameters
    ----------
    plant
        A plant with ``start()`` (a state at rest with ``position`` [m] and ``advance(u, dt)``)
        and ``measure(y, trial, rng=...)`` / ``noise_generator(trial)`` (:class:`ffcore.plant.PhysicalPlant`).
    model : DiscreteModel
        G: the filtered reference and the model output of the played correction.
    basis : Basis
        The functions on the move's trial grid.
    initial_command, reference : ndarray
        u* and y* on the trial grid [m].
    target, epsilon : float
        Band centre and half-width [m] (the moves' settling).
    moves : int
        Moves to play, >= 1.
    step : float
        Normalised step, 0 < step < 2 (mu = step / max_k ||z_k||^2).
    theta : array_like, optional
        Starting coefficients (the functions' units); default zeros.
    record : bool
        Keep every sample's coefficients (:attr:`LMSMove.theta_trace`).
    hold_from : int, optional
        From this sample on the coefficients do not adapt (a zero step; they resume at the next move's first
        sample). With a base command and functions that rest from there (the basis law's held base and rest
        window, :attr:`ffcore.session.LearningSession.basis_base`), the command then rests at the trial's end:
        phi_k^T w is constant once phi_k is and w is frozen. The stability argument holds with the step 0 at those
        samples (docs/design/lms.md). None: every sample adapts.

    Raises
    ------
    LearningError
        A step at or above the bound (saying it), a model with a direct feedthrough, bad records.
    """
    u0 = np.asarray(initial_command, dtype=float)
    ref = np.asarray(reference, dtype=float)
    if u0.shape != ref.shape or u0.shape != (basis.samples,):
        raise LearningError(f"command {u0.shape}, reference {ref.shape} and basis ({basis.samples} samples) must "
                            "have the same length")
    if not (isinstance(moves, int) and moves >= 1):
        raise LearningError(f"moves must be an integer >= 1, got {moves!r}")
    Phi, Z, s = _scaled(basis, model)
    bound = lms_bound(basis, model)
    mu = bound.check(step) / bound.zeta2
    w = np.zeros(basis.size) if theta is None else np.asarray(theta, dtype=float) * s
    if w.shape != (basis.size,) or not np.all(np.isfinite(w)):
        raise LearningError(f"theta must be {basis.size} finite numbers (the functions {basis.names})")
    dt, n = model.dt, basis.samples
    if hold_from is not None and not (isinstance(hold_from, (int, np.integer)) and 0 <= hold_from <= n):
        raise LearningError(f"hold_from must be a sample in 0..{n} (the trial's samples), got {hold_from!r}")
    adapting = n if hold_from is None else int(hold_from)
    records = []
    for m in range(moves):
        rng = plant.noise_generator(m)
        state = plant.start()
        g = _ModelStepper(model)
        y = np.empty(n)
        u = np.empty(n)
        w_start = w / s
        trace = np.empty((n, basis.size)) if record else None
        for k in range(n):
            y[k] = float(plant.measure(np.array([state.position]), m, rng=rng)[0])
            zk = Z[k]
            if k < adapting:
                e_hat = (y[k] - ref[k]) - g.output() + float(zk @ w)
                w = w - (mu * e_hat) * zk
            if trace is not None:
                trace[k] = w / s
            du = float(Phi[k] @ w)
            u[k] = u0[k] + du
            if not math.isfinite(u[k]):
                raise LearningError(f"the LMS diverged at move {m}, sample {k} (a non-finite command)")
            g.push(du)
            state.advance(u[k], dt)
        tr = tracking(y, ref)
        rec = LMSMove(move=m, command=u, output=y, theta_start=w_start, theta_end=w / s,
                      max_abs_error_m=tr.max_abs_error_m, rms_error_m=tr.rms_error_m,
                      settle_s=settling(y, target, epsilon, dt).time_s, theta_trace=trace)
        records.append(rec)
        if progress is not None:
            progress(rec)
    return LMSResult(moves=records, theta=w / s, bound=bound, step=float(step), names=basis.names)
