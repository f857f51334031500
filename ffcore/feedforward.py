"""Feedforward commands for a profile, and their evaluation on the model.

:func:`design` turns a motion profile into the command input of one of the
four designs of Section II; :func:`evaluate` simulates it and measures the
paper's metrics. The settling time is measured from the first sample of the
command actually applied (the system at rest before it): pre-actuation and
preview count, and zero samples a command starts with do not (they are
trimmed, so every design's command starts with a non-zero sample).

Grid convention: a :class:`Feedforward` command lives on samples
k = -preview .. N-1, where the reference y_des occupies k = 0 .. N-1 and N
covers the move plus a tail long enough for the slowest mode of the chain
(F then G) to decay below epsilon. A causal design whose output is exactly
zero at k = 0 (y_des(0) = 0 through a filter with no feedthrough of it) has
a negative preview: its first applied sample is at k = -preview > 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from . import designs
from .discretize import DiscreteModel
from .errors import DesignError
from .filters import DigitalFilter
from .limits import DriveLimits, enforce
from .metrics import (
    SettlingResult,
    TrackingMetrics,
    first_applied,
    peak_rates,
    required_tail_samples,
    settling,
    tracking,
)
from .trajectory import Profile, check_sampling

__all__ = ["Feedforward", "Evaluation", "design", "evaluate", "reference_samples"]

_MIN_TAIL_S = 5e-3


@dataclass(frozen=True, eq=False)
class Feedforward:
    """A designed command.

    Attributes
    ----------
    method : str
    command : ndarray
        Command input [m]; command[0], its first applied (non-zero) sample, is
        applied at t = -preview * dt.
    preview : int
        Samples the command starts before the reference (pre-actuation);
        negative when it starts after the reference's first sample.
    reference : ndarray
        y_des on k = 0 .. N-1 [m].
    dt : float
    filter : DigitalFilter
    target : float
        Final position [m].
    info : dict
        Design diagnostics (gamma, rho, ... for model matching).
    horizon_ok : bool
        False when the tail is shorter than the slowest mode needs.
    warnings : tuple of str
        What the drive's limits did to the command (its projection).
    """

    method: str
    command: np.ndarray
    preview: int
    reference: np.ndarray
    dt: float
    filter: DigitalFilter
    target: float
    info: dict = field(default_factory=dict)
    horizon_ok: bool = True
    warnings: tuple = ()

    @property
    def preview_s(self) -> float:
        return self.preview * self.dt

    @property
    def time(self) -> np.ndarray:
        """Time of each command sample [s] (0 = start of the reference)."""
        return (np.arange(self.command.size) - self.preview) * self.dt

    def reference_on_grid(self) -> np.ndarray:
        """y_des on the command's grid (zero during pre-actuation)."""
        if self.preview < 0:
            return self.reference[-self.preview:]
        return np.concatenate([np.zeros(self.preview), self.reference])


@dataclass(frozen=True)
class Evaluation:
    """Metrics of a command applied to a system (on the command's grid)."""

    output: np.ndarray
    settling: SettlingResult
    tracking: TrackingMetrics
    peak_velocity_m_s: float
    peak_accel_m_s2: float
    max_abs_command_m: float


def reference_samples(profile: Profile, dt: float, tail_samples: int) -> np.ndarray:
    """y_des on k = 0 .. N-1 with N = samples to rest + `tail_samples`."""
    n = profile.samples_to_rest(dt) + 1 + int(tail_samples)
    return profile.sample(dt, n).position


def design(method: str, model: DiscreteModel, profile: Profile, *, epsilon: float,
           horizon_s: float | None = None, options: dict | None = None,
           limits: DriveLimits | None = None) -> Feedforward:
    """Command input of `method` for `profile` on `model`.

    Parameters
    ----------
    method : str
        A registered design (:func:`ffcore.designs.names`: "noncausal", "zpetc", "aci", "hinf", ...).
    model : DiscreteModel
    profile : Profile
    epsilon : float
        Settling band [m] (the noncausal design picks its pre-actuation with it).
    horizon_s : float, optional
        Time after the end of the move to simulate [s]; by default long enough
        for the slowest mode of F and G to decay (at least 5 ms).
    options : dict, optional
        Per-method options (:attr:`ffcore.designs.DesignMethod.options`): ``radius``
        (all but hinf), ``literal_delay`` (aci), ``pre`` (noncausal, a fixed
        pre-actuation in samples), ``cutoff_hz``, ``order``, ``rho``,
        ``suboptimality``, ``variant`` ("F" or "F/W") for hinf.
    limits : DriveLimits, optional
        The drive's limits: a command beyond them is refused
        (:class:`ffcore.limits.LimitError`) or projected onto them, its last
        sample kept (``limits.mode``); :attr:`Feedforward.warnings` says what
        the projection did.

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> from ffcore.spec import Spec
    >>> d = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> ff = design("aci", d, Spec().profile("trapezoid"), epsilon=1e-6)   # the paper's move
    >>> ff.preview, round(evaluate(ff, d, epsilon=1e-6).settling.time_s * 1e3, 3)   # starts at k = 1
    (-1, 0.86)
    """
    entry = designs.get(method)
    if not (epsilon > 0 and math.isfinite(epsilon)):
        raise DesignError(f"epsilon must be a positive finite number [m], got {epsilon!r}")
    opts = dict(options or {})
    unknown = sorted(set(opts) - set(entry.options))
    if unknown:
        raise DesignError(f"option(s) {unknown} do not apply to method {method!r}")
    check_sampling(profile.duration_s, 1.0 / model.dt)
    built = entry.build(model, opts)
    filt = built.filter

    radius = max(filt.pole_radius, float(np.max(np.abs(model.poles), initial=0.0)))
    need = required_tail_samples(radius, abs(profile.length_m), epsilon)
    if horizon_s is None:
        tail = max(need, int(math.ceil(_MIN_TAIL_S / model.dt)))
    else:
        if not (horizon_s > 0 and math.isfinite(horizon_s)):
            raise DesignError(f"horizon_s must be a positive finite number [s], got {horizon_s!r}")
        tail = int(math.ceil(horizon_s / model.dt))
    y_des = reference_samples(profile, model.dt, tail)
    target = float(profile.length_m)
    command, pre, extra = entry.lay_out(filt.apply(y_des), model, target, epsilon, opts)
    warnings = ()
    if limits is not None and limits.active:
        enf = enforce(command, model.dt, limits, what=f"the {method} design", fixed_from=command.size - 1,
                      fixed_value=float(command[-1]))
        command, warnings = enf.command, ((enf.warning,) if enf.warning else ())
    return Feedforward(method=method, command=command, preview=pre, reference=y_des, dt=model.dt,
                       filter=filt, target=target, info={**built.info, **extra}, horizon_ok=tail >= need,
                       warnings=warnings)


def evaluate(ff: Feedforward, model: DiscreteModel, *, epsilon: float, output: np.ndarray | None = None) -> Evaluation:
    """Simulate `ff.command` on `model` (or take a measured `output`) and measure it."""
    y = model.simulate(ff.command) if output is None else np.asarray(output, dtype=float)
    if y.shape != ff.command.shape:
        raise DesignError(f"output has shape {y.shape}; expected the command's shape {ff.command.shape}")
    st = settling(y, ff.target, epsilon, ff.dt, start=first_applied(ff.command))
    if not ff.horizon_ok:
        st = replace(st, horizon_ok=False)
    vmax, amax = peak_rates(y, ff.dt)
    return Evaluation(output=y, settling=st, tracking=tracking(y, ff.reference_on_grid()),
                      peak_velocity_m_s=vmax, peak_accel_m_s2=amax,
                      max_abs_command_m=float(np.max(np.abs(ff.command))))
