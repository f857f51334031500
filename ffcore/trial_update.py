"""The update between two trials: the law, the final value, the drive's limits, the hold check.

One object, :class:`CommandUpdate`, turns the command just played and its
record into the next command, the same way wherever trials are played: the
in-process learning loop (``ffc learn``, the sweep), the learning session
(the controller FMU, ``ffc trial``). In order:

1. **Hold check** (:func:`ffcore.holds.hold_check`): does the record's
   settling time hold, and is its end steady?
2. **Final value** (:func:`ffcore.holds.final_command`): the tail from the
   hold sample is fixed where the target is reached (the samples before it
   changed by the same amount times y*/y*_end, the move rescaled, so the law
   meets no edge at the hold): by the model's DC gain
   (``final_value="model"``), or corrected by the record's steady end when
   the record is long enough (``"record"``, the default, falling back to the
   model otherwise). ``"free"`` learns the tail like every other sample (the
   behaviour before the hold rule; it can leave the stage creeping).
3. **The law** (:func:`ffcore.ilc_methods.make_update`) learns the samples
   before the hold from the error the model predicts after the final-value
   change: e' = e + G du_tail. The basis law (:mod:`ffcore.basis_ilc`) is
   the exception: its command is u* + Phi theta whole, so its final value is
   theta's (the derivative terms vanish at rest, the FIR families add their
   DC gain): nothing is fixed apart from theta (``final_source`` "basis"), and
   limits can be checked ("refuse") but not projected (a projected command
   leaves u* + Phi theta). Its base command u* is given the model's final value
   once, before the first trial (:func:`held_command`), unless ``final_value``
   is "free": every command it plays then rests at the trial's end.
4. **Limits** (:func:`ffcore.limits.enforce`): the new command is refused or
   projected onto the drive's limits, the fixed tail kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import math
from dataclasses import replace
from typing import Callable

from .basis import BasisError
from .discretize import DiscreteModel
from .errors import FFCoreError, LearningError
from .holds import HoldCheck, final_command, hold_check, modal_tail, steady_value
from .ilc import ILCOptions, ILCResult, learn
from .ilc_methods import LearningLaw, make_update, norm_optimal_update
from .limits import NO_LIMITS, CommandPeaks, DriveLimits, enforce
from .metrics import first_applied, settling
from .spec import FINAL_VALUE_MODES, HELD_COMMAND_WEIGHT, HOLD_FRACTION

__all__ = ["CommandUpdate", "UpdateOutcome", "FINAL_VALUE_MODES", "PlantRun", "learn_on_plant", "extended",
           "tail_change", "HeldCommand", "held_command"]


@dataclass(frozen=True, eq=False)
class UpdateOutcome:
    """One update.

    Attributes
    ----------
    command : ndarray
        The next command, within the limits [m].
    du : ndarray
        command - the command played [m].
    step : float
        The law's step (alpha, or 1 for least squares).
    hold : HoldCheck
        Of the record just played.
    final_value_m : float
        The next command's final value [m].
    final_source : {"record", "model", "free", "basis"}
        Where it came from.
    peaks : CommandPeaks
        Of the next command.
    warnings : tuple of str
    """

    command: np.ndarray
    du: np.ndarray
    step: float
    hold: HoldCheck
    final_value_m: float
    final_source: str
    peaks: CommandPeaks
    warnings: tuple = ()


def tail_change(command, shape, hold_from: int, final_value: float) -> np.ndarray:
    """The change that sets `command`'s tail from `hold_from` to `final_value` [m] (step 2 of the module docstring).

    The samples before the hold move by the same amount as the tail's mean, times `shape` (the reference over
    its end value: 0 at the start, 1 at rest, the move rescaled), so that no edge is left for a law to fight.
    """
    u = np.asarray(command, dtype=float)
    du = (final_value - float(np.mean(u[hold_from:]))) * np.asarray(shape, dtype=float)
    du[hold_from:] = final_value - u[hold_from:]
    return du


@dataclass(frozen=True, eq=False)
class HeldCommand:
    """A feedforward command given its held tail (:func:`held_command`).

    Attributes
    ----------
    command : ndarray
        The command, constant at `final_value_m` from the hold sample [m].
    final_value_m : float
        target / G(1) [m] (:func:`ffcore.holds.final_command`, the model's rule).
    output_change_m : float
        max |G (command - the design's command)| on the model: what the change costs the model's output [m].
    """

    command: np.ndarray
    final_value_m: float
    output_change_m: float


def held_command(model: DiscreteModel, command, reference, *, hold_from: int, target: float,
                 weight: float = HELD_COMMAND_WEIGHT) -> HeldCommand:
    """The design's command with the model's final value from `hold_from` on, its output kept on the model.

    What the other laws' first update does to a trial's command (:func:`tail_change` to the model's final
    value, then the law on the model's predicted error), done once on the model itself, before any trial:
    the change d = tail_change(u*) + dv, dv = argmin ||G (tail_change(u*) + dv)||^2 + w ||dv||^2 with dv = 0
    from the hold (:func:`ffcore.ilc_methods.norm_optimal_update`). Why the second part: a design that inverts
    lightly damped zeros (the approximate causal inverse on the paper's stage: 14 um peak to peak at 11.42 kHz
    after the move) rings in its command while its output rests; cutting the ringing at the hold excites the
    model's neighbouring pole pair (0.98 um on the paper's move), which the samples before the hold cancel
    (0.027 um left with w = 1e-6; 0.22 um with the norm-optimal law's w = 0.01). The basis law's command
    u* + Phi theta is built on this command, so that it rests at the trial's end and holds after it.

    Parameters
    ----------
    model : DiscreteModel
    command : ndarray
        The design's command u* on the trial grid [m].
    reference : ndarray
        y* [m] (its shape rescales the samples before the hold; :func:`tail_change`).
    hold_from : int
        First sample of the held tail, 0 < hold_from < N.
    target : float
        The move's end [m].
    weight : float
        w [1], > 0.
    """
    u = np.asarray(command, dtype=float)
    ref = np.asarray(reference, dtype=float)
    n = u.size
    if ref.shape != u.shape:
        raise LearningError(f"reference has shape {ref.shape}; expected {u.shape}, the command's")
    if not 0 < hold_from < n:
        raise LearningError(f"hold_from = {hold_from} must be in 1..{n - 1} to give a command a held tail")
    c = final_command(model, target)
    end = float(ref[-1])
    d = tail_change(u, ref / end if end != 0.0 else np.ones(n), hold_from, c)
    G = model.as_filter()
    d = d + norm_optimal_update(model, G.apply_causal(d), weight=weight, hold_from=hold_from, fixed_tail=True).du
    out = u + d
    out[hold_from:] = c
    return HeldCommand(command=out, final_value_m=c, output_change_m=float(np.max(np.abs(G.apply_causal(out - u)))))


class CommandUpdate:
    """The update pipeline of the module docstring, for one learning run.

    Parameters
    ----------
    model : DiscreteModel
    reference : ndarray
        y* on the trial grid [m].
    hold_from : int or None
        First sample of the held tail (None: no hold, nothing fixed).
    target, epsilon : float
        Band centre and half-width [m].
    law : LearningLaw, optional
        Default: Algorithm 1 with step `alpha`.
    alpha : float, optional
        Algorithm 1's step when `law` is None (None: :func:`ffcore.ilc.safe_step`).
    limits : DriveLimits
    final_value : {"record", "model", "free"}
        Not used by the basis law (see the module docstring).
    command : ndarray, optional
        u*, the basis law's base command (its functions' input; required by it).
    theta : ndarray, optional
        The basis law's starting coefficients (default zeros): the first command is :attr:`start`.
    basis_window : ndarray, optional
        The basis law's rest window (:func:`ffcore.basis.rest_window`).
    """

    def __init__(self, model: DiscreteModel, reference, *, hold_from: int | None, target: float, epsilon: float,
                 law: LearningLaw | None = None, alpha: float | None = None, limits: DriveLimits = NO_LIMITS,
                 final_value: str = "record", command=None, theta=None, basis_window=None):
        if final_value not in FINAL_VALUE_MODES:
            raise LearningError(f"final_value {final_value!r} is unknown; expected one of {FINAL_VALUE_MODES}")
        self.model = model
        self.reference = np.asarray(reference, dtype=float)
        n = self.reference.size
        self.hold_from = hold_from if hold_from is not None and hold_from < n else None
        self.target, self.epsilon = float(target), float(epsilon)
        self.law = law if law is not None else LearningLaw(method="gradient", alpha=alpha)
        self.limits = limits
        self.final_value = final_value
        basis = self.law.method == "basis"
        self.fixed = final_value != "free" and self.hold_from is not None and not basis
        end = float(self.reference[-1])
        self.shape = self.reference / end if end != 0.0 else np.ones(n)
        if basis and limits.active and limits.mode != "refuse":
            raise LearningError(f"limits {limits.mode!r}: a projected command leaves the basis law's u* + Phi theta; "
                                "use limits refuse with the basis law")
        self._raw = make_update(model, self.law, samples=n, hold_from=self.hold_from, fixed_tail=self.fixed,
                                reference=self.reference, command=command, theta=theta, basis_window=basis_window)
        #: the basis law's update (its theta and functions), None for the other laws
        self.basis_law = self._raw if basis else None
        self.base = None if command is None else np.asarray(command, dtype=float)

    @property
    def start(self) -> np.ndarray | None:
        """The basis law's first command u* + Phi theta (None for the other laws)."""
        return None if self.basis_law is None else self.base + self.basis_law.basis.correction(self.basis_law.theta)

    @property
    def samples(self) -> int:
        return self.reference.size

    def __call__(self, command, output, *, explicit_hold_samples: int = 0, what: str = "the update") -> UpdateOutcome:
        """The next command from the command played and its record.

        `output` holds at least :attr:`samples` samples; a longer record is the
        final command held on (its first `samples` are the trial window the law
        learns from; the whole record decides the hold check and the steady end).
        """
        u = np.asarray(command, dtype=float)
        y = np.asarray(output, dtype=float)
        n = self.samples
        if u.shape != (n,):
            raise LearningError(f"command has shape {u.shape}; expected ({n},)")
        if y.ndim != 1 or y.size < n:
            raise LearningError(f"the record has shape {y.shape}; expected at least {n} samples")
        if not np.all(np.isfinite(y)):
            k = int(np.flatnonzero(~np.isfinite(y))[0])
            raise LearningError(f"the record has a non-finite value {float(y[k])!r} at sample {k}")
        dt = self.model.dt
        hold = hold_check(self.model, u, y, target=self.target, epsilon=self.epsilon,
                          explicit_hold_samples=explicit_hold_samples)
        warnings = []
        if not hold.long_enough and not hold.explicit:
            warnings.append(f"the record is too short to tell whether the move holds: it needs a tail of "
                            f"{hold.needed_tail_s * 1e3:.4g} ms after the command rests, it has "
                            f"{hold.record_tail_s * 1e3:.4g} ms")
        e = y[:n] - self.reference
        if self.fixed:
            k = self.hold_from
            if self.final_value == "record" and hold.long_enough:
                steady = steady_value(y, dt, tail_samples=y.size - k)
                c, source = final_command(self.model, self.target, current_m=float(u[-1]), steady_output_m=steady), \
                    "record"
            else:
                c, source = final_command(self.model, self.target), "model"
            du_tail = tail_change(u, self.shape, k, c)
            predicted = e + self.model.as_filter().apply_causal(du_tail)
            du_free, step = self._raw(predicted)
            du = np.asarray(du_free, dtype=float) + du_tail
        elif self.basis_law is not None:   # u* + Phi theta exactly, not a sum of corrections
            try:
                _, step = self._raw(e, y[:n])
            except BasisError as exc:
                raise LearningError(str(exc)) from None
            du = self.start - u
            c, source = float(u[-1] + du[-1]), "basis"
        else:
            du, step = self._raw(e)
            du = np.asarray(du, dtype=float)
            c, source = float(u[-1] + du[-1]), "free"
        if du.shape != (n,) or not np.all(np.isfinite(du)):
            raise LearningError(f"the update law returned shape {du.shape} or non-finite values; expected ({n},) "
                                "finite values")
        try:
            enf = enforce(u + du, dt, self.limits, what=what, fixed_from=self.hold_from if self.fixed else None,
                          fixed_value=c)
        except FFCoreError:
            if self.basis_law is not None:   # the refused update leaves theta as it was
                self.basis_law.history.pop()
                self.basis_law.theta = self.basis_law.history[-1].copy()
            raise
        if enf.warning:
            warnings.append(enf.warning)
        return UpdateOutcome(command=enf.command, du=enf.command - u, step=float(step), hold=hold, final_value_m=c,
                             final_source=source, peaks=enf.peaks, warnings=tuple(warnings))


@dataclass(frozen=True, eq=False)
class PlantRun:
    """A learning run on a plant through :func:`learn_on_plant`.

    Attributes
    ----------
    result : ILCResult
        The iterations; their ``settle_s`` is read on the whole record (the held
        extension included), None when the record does not settle.
    holds : list of HoldCheck
        One per iteration.
    warnings : list of str
        What the limits and the hold checks said, in order.
    basis : BasisUpdate or None
        The basis law's update (theta per trial: its ``history``); None for the other laws.
    """

    result: ILCResult
    holds: list
    warnings: list
    basis: object = None


def extended(model: DiscreteModel, u: np.ndarray, epsilon: float) -> np.ndarray:
    """`u` with its final value held on until the model's tail has decayed below a tenth of epsilon (10 % margin).

    What a simulated plant plays so that every settling time it reports is known to hold.
    """
    tail = modal_tail(model, u)
    need = tail.rest + int(math.ceil(1.1 * tail.samples_below(HOLD_FRACTION * epsilon)))
    return u if need <= u.size else np.concatenate([u, np.full(need - u.size, u[-1])])


def learn_on_plant(simulate: Callable[[np.ndarray, int], np.ndarray], model: DiscreteModel, u0, reference, *,
                   hold_from: int | None, target: float, epsilon: float, options: ILCOptions = ILCOptions(),
                   law: LearningLaw | None = None, alpha: float | None = None, limits: DriveLimits = NO_LIMITS,
                   final_value: str = "record", theta=None, basis_window=None, progress=None) -> PlantRun:
    """:func:`ffcore.ilc.learn` with every update through :class:`CommandUpdate`, on a simulated plant.

    `simulate(command, trial)` plays a command (held at its last value when
    longer than the trial: :func:`extended` makes every record long enough for
    the hold rule) and returns the measured output. The loop, the stopping
    rules and the divergence guard are :func:`ffcore.ilc.learn`'s;
    `progress(iteration, hold_check)` is told about every trial. With the
    basis law `u0` is u* and the first command u* + Phi `theta` (default zeros), Phi with `basis_window`.
    """
    ref = np.asarray(reference, dtype=float)
    updater = CommandUpdate(model, ref, hold_from=hold_from, target=target, epsilon=epsilon, law=law, alpha=alpha,
                            limits=limits, final_value=final_value, command=u0, theta=theta, basis_window=basis_window)
    if updater.basis_law is not None:
        u0 = updater.start
    elif theta is not None:
        raise LearningError("theta belongs to the basis law")
    played: list[tuple[np.ndarray, np.ndarray, float | None]] = []
    holds: list[HoldCheck] = []
    warnings: list[str] = []

    def trial(u, k):
        y = np.asarray(simulate(extended(model, u, epsilon), k), dtype=float)
        st = settling(y, target, epsilon, model.dt, start=first_applied(u))  # the one rule of ffcore.metrics
        hc = hold_check(model, u, y, target=target, epsilon=epsilon)
        played.append((u.copy(), y, st.time_s))
        holds.append(hc)
        return y[:u.size]

    def update(_e):
        u, y, _ = played[-1]
        out = updater(u, y, what=f"the trial {len(played)} command")
        warnings.extend(out.warnings)
        return out.du, out.step

    def report(it):
        if progress is not None:
            progress(replace(it, settle_s=played[it.iteration][2]), holds[it.iteration])

    res = learn(trial, model, u0, ref, target=target, epsilon=epsilon, options=replace(options, hold_from=hold_from),
                progress=report, update=update)
    its = [replace(it, settle_s=played[it.iteration][2]) for it in res.iterations]
    return PlantRun(result=replace(res, iterations=its), holds=holds[:len(its)], warnings=warnings,
                    basis=updater.basis_law)
