"""Feedforward commands for a profile, and their evaluation on the model.

:func:`design` turns a motion profile into the command input of one of the
four designs of Section II; :func:`evaluate` simulates it and measures the
paper's metrics. The settling time is measured from the first sample of the
command actually applied (the system at rest before it): pre-actuation and
preview count.

Grid convention: a :class:`Feedforward` command lives on samples
k = -preview .. N-1, where the reference y_des occupies k = 0 .. N-1 and N
covers the move plus a tail long enough for the slowest mode of the chain
(F then G) to decay below epsilon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .discretize import DiscreteModel
from .errors import DesignError
from .filters import DigitalFilter
from .hinf import model_matching
from .inverse import aci_filter, noncausal_filter, zpetc_filter
from .metrics import SettlingResult, TrackingMetrics, peak_rates, required_tail_samples, settling, tracking
from .trajectory import Profile

__all__ = ["METHODS", "Feedforward", "Evaluation", "design", "evaluate", "reference_samples"]

METHODS = ("noncausal", "zpetc", "aci", "hinf")
_MIN_TAIL_S = 5e-3


@dataclass(frozen=True, eq=False)
class Feedforward:
    """A designed command.

    Attributes
    ----------
    method : str
    command : ndarray
        Command input [m]; command[0] is applied at t = -preview * dt.
    preview : int
        Samples the command starts before the reference (pre-actuation).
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

    @property
    def preview_s(self) -> float:
        return self.preview * self.dt

    @property
    def time(self) -> np.ndarray:
        """Time of each command sample [s] (0 = start of the reference)."""
        return (np.arange(self.command.size) - self.preview) * self.dt

    def reference_on_grid(self) -> np.ndarray:
        """y_des on the command's grid (zero during pre-actuation)."""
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
           horizon_s: float | None = None, options: dict | None = None) -> Feedforward:
    """Command input of `method` for `profile` on `model`.

    Parameters
    ----------
    method : {"noncausal", "zpetc", "aci", "hinf"}
    model : DiscreteModel
    profile : Profile
    epsilon : float
        Settling band [m] (the noncausal design picks its pre-actuation with it).
    horizon_s : float, optional
        Time after the end of the move to simulate [s]; by default long enough
        for the slowest mode of F and G to decay (at least 5 ms).
    options : dict, optional
        Per-method options: ``radius`` (all but hinf), ``literal_delay`` (aci),
        ``pre`` (noncausal, a fixed pre-actuation in samples),
        ``cutoff_hz``, ``order``, ``rho``, ``suboptimality``, ``variant``
        ("F" or "F/W") for hinf.
    """
    if method not in METHODS:
        raise DesignError(f"method {method!r} is unknown; expected one of {METHODS}")
    if not (epsilon > 0 and math.isfinite(epsilon)):
        raise DesignError(f"epsilon must be a positive finite number [m], got {epsilon!r}")
    opts = dict(options or {})
    info: dict = {}
    if method == "noncausal":
        filt = noncausal_filter(model, radius=opts.pop("radius", 1.0))
        fixed_pre = opts.pop("pre", None)
    elif method == "zpetc":
        filt = zpetc_filter(model, radius=opts.pop("radius", 1.0))
    elif method == "aci":
        filt = aci_filter(model, radius=opts.pop("radius", 1.0), literal_delay=opts.pop("literal_delay", False))
    else:
        variant = opts.pop("variant", "F")
        if variant not in ("F", "F/W"):
            raise DesignError(f"hinf variant {variant!r} is unknown; expected 'F' or 'F/W'")
        mm = model_matching(model, **{k: opts.pop(k) for k in list(opts)
                                      if k in ("cutoff_hz", "order", "rho", "suboptimality")})
        filt = mm.filter if variant == "F" else mm.inverse_target_filter
        info = {"variant": variant, "gamma_opt": mm.gamma_opt, "gamma": mm.gamma, "rho": mm.rho,
                "dc_before_correction": mm.dc_before_correction, "error_hinf": mm.error_hinf,
                "bound": mm.bound, "order": mm.order}
    if opts:
        raise DesignError(f"option(s) {sorted(opts)} do not apply to method {method!r}")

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

    if method == "noncausal":
        full = filt.apply(y_des)
        if fixed_pre is not None:
            pre = int(fixed_pre)
            if not 0 <= pre <= full.start:
                raise DesignError(f"pre = {fixed_pre!r} samples must be in 0..{full.start}")
        else:
            pre = _best_truncation(full.output, full.start, model, target, epsilon)
        command = full.output[full.start - pre:]
        info = {"full_preview_samples": full.start}
    else:
        out = filt.apply(y_des)
        command, pre = _trim_leading_zeros(out.output, out.start)
    return Feedforward(method=method, command=command, preview=pre, reference=y_des, dt=model.dt,
                       filter=filt, target=target, info=info, horizon_ok=tail >= need)


def evaluate(ff: Feedforward, model: DiscreteModel, *, epsilon: float, output: np.ndarray | None = None) -> Evaluation:
    """Simulate `ff.command` on `model` (or take a measured `output`) and measure it."""
    y = model.simulate(ff.command) if output is None else np.asarray(output, dtype=float)
    if y.shape != ff.command.shape:
        raise DesignError(f"output has shape {y.shape}; expected the command's shape {ff.command.shape}")
    st = settling(y, ff.target, epsilon, ff.dt)
    if not ff.horizon_ok:
        st = replace(st, horizon_ok=False)
    vmax, amax = peak_rates(y, ff.dt)
    return Evaluation(output=y, settling=st, tracking=tracking(y, ff.reference_on_grid()),
                      peak_velocity_m_s=vmax, peak_accel_m_s2=amax,
                      max_abs_command_m=float(np.max(np.abs(ff.command))))


def _trim_leading_zeros(u: np.ndarray, start: int) -> tuple[np.ndarray, int]:
    """Drop numerically zero samples before the reference starts (they are not applied)."""
    scale = float(np.max(np.abs(u))) if u.size else 0.0
    nz = np.flatnonzero(np.abs(u[:start]) > 1e-15 * scale)
    first = int(nz[0]) if nz.size else start
    return u[first:], start - first


def _best_truncation(u_full: np.ndarray, full_pre: int, model: DiscreteModel, target: float, epsilon: float) -> int:
    """Pre-actuation length P that minimises the settling time counted from -P.

    Truncating the exact inverse's pre-actuation at -P leaves an error that
    shrinks with P, while the settling time counted from the first applied
    sample grows by P: a coarse logarithmic scan, then nested linear scans.
    """
    G = model.as_filter()

    def total(P: int) -> float:
        y = G.apply(u_full[full_pre - P:], pre=0).output
        s = settling(y, target, epsilon, model.dt)
        return math.inf if s.index is None else float(s.index)

    grid = np.unique(np.concatenate([[0], np.round(np.geomspace(1, max(full_pre, 1), 48)).astype(int)]))
    grid = grid[grid <= full_pre]
    values = [total(int(P)) for P in grid]
    i = int(np.argmin(values))
    lo, hi = int(grid[max(i - 1, 0)]), int(grid[min(i + 1, grid.size - 1)])
    best_P, best_v = int(grid[i]), values[i]
    while hi - lo > 2:
        cand = np.unique(np.linspace(lo, hi, 25).round().astype(int))
        vals = [total(int(P)) for P in cand]
        j = int(np.argmin(vals))
        if vals[j] <= best_v:
            best_P, best_v = int(cand[j]), vals[j]
        lo, hi = int(cand[max(j - 1, 0)]), int(cand[min(j + 1, cand.size - 1)])
    if not math.isfinite(best_v):
        return full_pre
    return best_P

