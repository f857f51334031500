"""Settling that holds: is a record long enough to trust its settling time, and where should the command end.

A settling time read from a finite record says the output stayed in the band
*until the record ended*. Whether it stays there afterwards depends on what
is still decaying when the command comes to rest. After the command's last
change (sample r, value u_f) the model's output is

    y_k = y_inf + sum_i a_i lambda_i^(k - r),    y_inf = G(1) u_f,

with lambda_i the discrete poles and a_i the modal amplitudes of the state at
r relative to the equilibrium of u_f (x_r - x_inf in the eigenvector basis,
times C). So |y_k - y_inf| <= sum_i |a_i| |lambda_i|^(k - r) for every later
k: the bound decreases monotonically, and the record is **long enough** once
it has fallen below :data:`~ffcore.spec.HOLD_FRACTION` epsilon (a tenth) by
the record's end.

**The rule** (:func:`hold_check`): a settling time *holds* when the record
settled, the final value is inside the band with the remaining bound, and
either the record is long enough (above), or an explicit hold check passed (the final command played on for a given time,
``ffc cosim --hold T``, the built-in plant's extended trials) with the output
in the band throughout. Otherwise the result names the tail the record
needed. The final value is the record's where the record is long enough (the
mean of its last :data:`STEADY_WINDOW_S`: by the bound, the model has less than
a tenth of epsilon left to move after it, and the record carries what the model
lacks, such as a stage's static friction that a learned command's final value
compensates), else the model's G(1) u_f. The slowest, least damped modes dominate the needed tail: a slow
real pole near a zero (a PID integrator's dipole) has a small residue but a
long time constant, and leaves the band only after a short record ends.

**Where the command ends** (:func:`final_command`): the final value that puts
the output on the target, u_f = target / G(1) by the model, or, on a record
whose end is steady, u_f + (target - y_end) / G(1) with y_end the mean of
the record's last samples. A learning law that moves the final value to
make a short window's error small (the tail of a finite trial is almost
unobservable) leaves the stage creeping toward G(1) u_f after the window:
the learned command's final value is fixed here instead, and the law
learns the rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .discretize import DiscreteModel
from .errors import SimulationError
from .lazy import signal as sig
from .spec import HOLD_FRACTION

__all__ = ["HoldCheck", "ModalTail", "modal_tail", "hold_check", "rest_index", "final_command", "steady_value",
           "STEADY_WINDOW_S"]

#: the last stretch of a record averaged for its steady value [s] (at most a tenth of the record's tail)
STEADY_WINDOW_S = 1e-3


@dataclass(frozen=True)
class ModalTail:
    """What the model says about a command's tail.

    Attributes
    ----------
    rest : int
        Sample from which the command is constant.
    final_command_m : float
        u_f [m].
    final_output_m : float
        y_inf = G(1) u_f [m].
    amplitudes_m : ndarray
        |a_i| at the rest sample [m], per pole.
    radii : ndarray
        |lambda_i|.
    """

    rest: int
    final_command_m: float
    final_output_m: float
    amplitudes_m: np.ndarray
    radii: np.ndarray

    def bound(self, m) -> np.ndarray:
        """sum_i |a_i| |lambda_i|^m: the largest |y - y_inf| m samples after rest [m]."""
        m = np.atleast_1d(np.asarray(m, dtype=float))
        return np.sum(self.amplitudes_m[None, :] * self.radii[None, :] ** m[:, None], axis=1)

    def samples_below(self, level: float) -> int:
        """Samples after rest from which the bound stays below `level` [m]."""
        if float(self.bound(0)[0]) <= level:
            return 0
        hi = 1
        while float(self.bound(hi)[0]) > level:
            hi *= 2
            if hi > 1 << 40:
                raise SimulationError("the model's tail never decays (a pole on the unit circle?)")
        lo = hi // 2
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if float(self.bound(mid)[0]) > level:
                lo = mid
            else:
                hi = mid
        return hi


@dataclass(frozen=True)
class HoldCheck:
    """Whether a settling time holds after the record ends.

    Attributes
    ----------
    holds : bool
    settled : bool
        The record settled into the band.
    long_enough : bool
        The record outlasts the decay of the model's tail below HOLD_FRACTION epsilon.
    explicit : bool
        An explicit hold check was played (the record includes it).
    needed_tail_s : float
        Time after the command's rest the record needs [s].
    record_tail_s : float
        Time after the command's rest the record has [s].
    final_output_m : float
        The model's final value G(1) u_f [m].
    record_final_m : float or None
        The record's steady end [m] (:func:`steady_value`), the final value judged when the record is long
        enough; None otherwise (the model's is judged).
    reason : str
        Why it does not hold ("" when it does).
    """

    holds: bool
    settled: bool
    long_enough: bool
    explicit: bool
    needed_tail_s: float
    record_tail_s: float
    final_output_m: float
    reason: str = ""
    record_final_m: float | None = None


def rest_index(u, *, rtol: float = 1e-12) -> int:
    """First sample from which `u` stays constant (to `rtol` of max |u|).

    >>> rest_index([0.0, 1.0, 2.0, 2.0, 2.0])
    2
    """
    u = np.asarray(u, dtype=float)
    scale = max(float(np.max(np.abs(u))), 1e-300)
    moving = np.flatnonzero(np.abs(u - u[-1]) > rtol * scale)
    return int(moving[-1]) + 1 if moving.size else 0


def modal_tail(model: DiscreteModel, command) -> ModalTail:
    """The model's state at the command's rest, as modal amplitudes about the final equilibrium.

    The state at the rest sample r, in modal coordinates z = V^-1 x, is
    z_r = sum_k lam^(r-1-k) (V^-1 Bd) u_k: one first-order recursion per mode
    (``scipy.signal.lfilter``, O(r n), no Python loop over samples); the rest
    is closed form.
    """
    u = np.asarray(command, dtype=float)
    r = rest_index(u)
    Ad, Bd, Cd = model.Ad, model.Bd, model.Cd
    n = Ad.shape[0]
    uf = float(u[-1])
    x_inf = np.linalg.solve(np.eye(n) - Ad, Bd * uf)
    lam, V = np.linalg.eig(Ad)
    # s_i = sum_k lam_i^(r-1-k) u_k: the last output of y_k = lam_i y_(k-1) + u_k
    s = np.array([sig.lfilter([1.0], [1.0, -li], u[:r])[-1] if r else 0.0 for li in lam], dtype=complex)
    z = np.linalg.solve(V, Bd.astype(complex)) * s
    a = np.abs((Cd @ V) * (z - np.linalg.solve(V, x_inf.astype(complex))))
    return ModalTail(rest=r, final_command_m=uf, final_output_m=float(Cd @ x_inf + model.Dd * uf),
                     amplitudes_m=a, radii=np.abs(lam))


def hold_check(model: DiscreteModel, command, output, *, target: float, epsilon: float,
               explicit_hold_samples: int = 0) -> HoldCheck:
    """The rule of this module's docstring for one record.

    Parameters
    ----------
    model : DiscreteModel
        The model the command was designed or learned with.
    command : array_like
        The command played [m]; a record longer than it means the last value was held.
    output : array_like
        The record [m], sample 0 = the command's first sample.
    target, epsilon : float
        Band centre and half-width [m].
    explicit_hold_samples : int
        Samples at the end of the record that are an explicit hold check (the
        final command played on beyond the trial).
    """
    y = np.asarray(output, dtype=float)
    u = np.asarray(command, dtype=float)
    if y.size > u.size:
        u = np.concatenate([u, np.full(y.size - u.size, u[-1])])
    u = u[:y.size]
    dt = model.dt
    tail = modal_tail(model, u)
    level = HOLD_FRACTION * epsilon
    need = tail.samples_below(level)
    have = y.size - tail.rest
    outside = np.flatnonzero(np.abs(y - target) >= epsilon)
    settled = outside.size == 0 or int(outside[-1]) < y.size - 1
    long_enough = have >= need
    explicit = explicit_hold_samples > 0
    in_hold = explicit and (outside.size == 0 or int(outside[-1]) < y.size - explicit_hold_samples)
    record_final = steady_value(y, dt, tail_samples=have) if long_enough and have > 0 else None
    final = tail.final_output_m if record_final is None else record_final
    final_off = abs(final - target)
    reason = ""
    if not settled:
        reason = f"the record ends outside the band (|y - target| = {abs(y[-1] - target) * 1e6:.3g} um)"
    elif final_off + level >= epsilon and record_final is None:
        reason = (f"the model puts the final value at {tail.final_output_m * 1e6:.6g} um, "
                  f"{final_off * 1e6:.3g} um from the target: the stage creeps out of the band after the record")
    elif final_off + level >= epsilon:
        reason = (f"the record ends steady at {record_final * 1e6:.6g} um, {final_off * 1e6:.3g} um from the "
                  f"target: too close to the band's edge for what the model says is still to decay "
                  f"({level * 1e6:.3g} um)")
    elif explicit and not in_hold:
        reason = (f"the output left the band during the {explicit_hold_samples * dt * 1e3:.4g} ms hold check")
    elif not explicit and not long_enough:
        reason = (f"the record ends {have * dt * 1e3:.4g} ms after the command rests; the model's slowest "
                  f"modes need {need * dt * 1e3:.4g} ms to decay below {level * 1e6:.3g} um")
    holds = not reason
    return HoldCheck(holds=holds, settled=settled, long_enough=long_enough, explicit=explicit,
                     needed_tail_s=need * dt, record_tail_s=have * dt, final_output_m=tail.final_output_m,
                     reason=reason, record_final_m=record_final)


def steady_value(output, dt: float, *, window_s: float = STEADY_WINDOW_S, tail_samples: int | None = None) -> float:
    """Mean of the record's last `window_s` [s] (at most a tenth of `tail_samples`, at least one sample) [m]."""
    y = np.asarray(output, dtype=float)
    n = max(1, int(round(window_s / dt)))
    if tail_samples is not None:
        n = max(1, min(n, tail_samples // 10))
    return float(np.mean(y[-n:]))


def final_command(model: DiscreteModel, target: float, *, current_m: float | None = None,
                  steady_output_m: float | None = None) -> float:
    """The command's final value [m]: target / G(1), or corrected by a steady record's end.

    With `current_m` (the final value just played) and `steady_output_m` (where the
    record came to rest), u_f + (target - y_end) / G(1): the model's DC gain
    only scales the correction, so a DC gain error of the model does not
    leave the stage off target.

    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> g = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> round(final_command(g, 500e-6) * 1e6, 3)   # 500 um / 0.9665
    517.331
    """
    dc = model.dc_gain
    if not (math.isfinite(dc) and dc != 0.0):
        raise SimulationError(f"the model's DC gain is {dc!r}; a final value cannot be set from it")
    if current_m is None or steady_output_m is None:
        return float(target / dc)
    return float(current_m + (target - steady_output_m) / dc)
