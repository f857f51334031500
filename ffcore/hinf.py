"""H-infinity model matching feedforward, Section II-D, eq. (6)-(7).

    F = argmin_{F in RH_inf} || G F - W ||_inf,   W(s) = (w_c / (s + w_c))^4, w_c = 2 pi 7 kHz.

How it is solved here, and why:

* **In discrete time, exactly.** The ZOH model G_d is mapped to the w-plane by
  the bilinear map z = (1 + w) / (1 - w). The map preserves H-infinity norms
  and stability, so the continuous synthesis there solves the discrete
  problem; the controller is mapped back with the inverse map. (Designing F
  for the continuous G and discretizing F afterwards would warp the
  11.46 kHz near pole-zero cancellation by about 4 % at 100 kHz.)
  W is discretized as four exact ZOH first-order sections, DC gain 1.
* **Regularized.** G is strictly proper, so the model-matching plant violates
  the rank condition on D12; a penalty output z2 = rho * u (default
  rho = 1e-3) makes it regular. The peak gain of F grows roughly as 1/rho.
* **Suboptimal.** SLICOT's SB10AD (through slycot) gives the optimal gamma
  by bisection (``job=3``, started from gamma = 1e100 exactly as
  python-control's ``hinfsyn`` calls it; python-control itself is not imported
  here because importing it imports matplotlib). The controller used is the
  suboptimal one at ``suboptimality * gamma_opt`` (default 1.1, ``job=4``):
  at the optimum the controller has a pole practically on the unit circle
  (|p| = 0.9999997), which turns into a slow creep of the output.
* **DC corrected.** For any stable F, (G F - W)(z_i) = -W(z_i) at every
  unstable zero z_i of G, so gamma >= max |W(z_i)| (0.398 for the discrete
  problem on the paper's stage at 100 kHz, 0.401 in continuous time, from the
  lightly damped zero pair near 5 kHz; the optimal gamma of the regularized
  problem is 0.450). The optimum is then far from G F = 1 at DC (|G F(1)| =
  0.550 at gamma_opt, 0.657 for the controller used, at 1.1 gamma_opt), which
  would leave the output hundreds of micrometres off; F is scaled so
  G F(1) = 1 exactly. gamma_opt, gamma, |G F(1)| before the correction (at
  gamma_opt and for the controller used) and the corrected || G F - W ||_inf
  are all reported.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from .discretize import DiscreteModel
from .errors import DesignError
from .filters import DigitalFilter
from .model import clean_conjugates, transmission_zeros

__all__ = ["MatchingResult", "model_matching", "target_filter", "bilinear_d2w", "bilinear_w2d"]


@dataclass(frozen=True, eq=False)
class MatchingResult:
    """Outcome of the model-matching synthesis.

    Attributes
    ----------
    filter : DigitalFilter
        F (causal, DC corrected so that G_d F(1) = 1).
    inverse_target_filter : DigitalFilter
        F W^-1 (noncausal by 4 samples), the paper's variant.
    target : DigitalFilter
        W_d.
    gamma_opt, gamma : float
        Optimal gamma of the regularized problem and the gamma of the
        suboptimal controller used.
    rho : float
        Penalty on F's output.
    dc_before_correction : float
        G_d F(1) of the controller used (at `gamma`) before the DC correction.
    dc_at_optimum : float
        G_d F(1) of the controller at `gamma_opt` itself (NaN if SLICOT cannot
        form it there).
    error_hinf : float
        || G_d F - W_d ||_inf after the correction (frequency grid).
    bound : float
        max |W_d(z_i)| over the unstable zeros: no stable F does better.
    order : int
        Order of F.
    """

    filter: DigitalFilter
    inverse_target_filter: DigitalFilter
    target: DigitalFilter
    gamma_opt: float
    gamma: float
    rho: float
    dc_before_correction: float
    dc_at_optimum: float
    error_hinf: float
    bound: float
    order: int


def target_filter(dt: float, cutoff_hz: float = 7000.0, order: int = 4) -> tuple[DigitalFilter, tuple]:
    """W_d: `order` exact ZOH sections of w_c / (s + w_c), as a filter and a state space."""
    if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
        raise DesignError(f"cutoff_hz must be a positive finite number, got {cutoff_hz!r}")
    if cutoff_hz >= 0.5 / dt:
        raise DesignError(f"cutoff_hz = {cutoff_hz} Hz is at or above the Nyquist frequency {0.5 / dt} Hz")
    if not (isinstance(order, int) and order >= 1):
        raise DesignError(f"order must be a positive integer, got {order!r}")
    b = math.exp(-2 * math.pi * cutoff_hz * dt)
    filt = DigitalFilter.from_zpk([], [b] * order, (1 - b) ** order)
    A = np.zeros((order, order))
    Bm = np.zeros((order, 1))
    Cm = np.zeros((1, order))
    for i in range(order):
        A[i, i] = b
        if i:
            A[i, i - 1] = 1 - b
    Bm[0, 0] = 1 - b
    Cm[0, -1] = 1.0
    return filt, (A, Bm, Cm, np.zeros((1, 1)))


def bilinear_d2w(A, B, C, D):
    """Discrete (A, B, C, D) -> w-plane system with G_w(w) = G_d((1 + w) / (1 - w))."""
    n = A.shape[0]
    M = np.linalg.inv(A + np.eye(n))
    return M @ (A - np.eye(n)), math.sqrt(2) * M @ B, math.sqrt(2) * C @ M, D - C @ M @ B


def bilinear_w2d(A, B, C, D):
    """Inverse of :func:`bilinear_d2w`."""
    n = A.shape[0]
    M = np.linalg.inv(np.eye(n) - A)
    return (np.eye(n) + A) @ M, math.sqrt(2) * M @ B, math.sqrt(2) * C @ M, D + C @ M @ B


def _matching_plant(Gw, Ww, rho: float):
    """State space of P: [r, u] -> [z1 = G u - W r, z2 = rho u, y = r]."""
    Ag, Bg, Cg, Dg = Gw
    Aw, Bw, Cw, Dw = Ww
    ng, nw = Ag.shape[0], Aw.shape[0]
    A = np.zeros((ng + nw, ng + nw))
    A[:ng, :ng] = Ag
    A[ng:, ng:] = Aw
    B = np.zeros((ng + nw, 2))
    B[ng:, 0:1] = Bw
    B[:ng, 1:2] = Bg
    C = np.zeros((3, ng + nw))
    C[0, :ng] = Cg[0]
    C[0, ng:] = -Cw[0]
    D = np.array([[-Dw[0, 0], Dg[0, 0]], [0.0, rho], [1.0, 0.0]])
    return A, B, C, D


def _sb10ad():
    """SLICOT's SB10AD, imported only when a synthesis runs.

    slycot brings its own copy of libgfortran (beside scipy's); importing it at module level loaded that
    library into every FMU and master that imports ffcore, and a process holding it could abort at exit
    (docs/design/c_hosts.md). Only this function needs it.
    """
    from slycot import sb10ad

    return sb10ad


#: model -> {options: result}: the synthesis (three SLICOT calls, about 0.5 s) depends on the model and the
#: options only, so a second design on the same model object (another a_max, the F/W variant) reuses it;
#: entries go with their model (weak keys)
_SYNTHESES: "weakref.WeakKeyDictionary[DiscreteModel, dict]" = weakref.WeakKeyDictionary()


def model_matching(model: DiscreteModel, *, cutoff_hz: float = 7000.0, order: int = 4, rho: float = 1e-3,
                   suboptimality: float = 1.1, n_grid: int = 20001) -> MatchingResult:
    """Solve eq. (6) for the discrete model; see the module docstring.

    The result is computed once per model object and options (a deterministic function of them) and
    returned again for the same ones.

    Parameters
    ----------
    model : DiscreteModel
    cutoff_hz, order : float, int
        W of eq. (7): `order` poles at `cutoff_hz` [Hz].
    rho : float
        Penalty on F's output (regularization of the strictly proper G).
    suboptimality : float
        gamma used = suboptimality * gamma_opt, >= 1.

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> mm = model_matching(zoh(ContinuousModel.from_data(load_model()), 100e3))
    >>> round(mm.bound, 3), round(mm.gamma_opt, 3), round(mm.gamma, 3)   # the bound max|W(z_i)|, gamma
    (0.398, 0.45, 0.495)
    >>> round(mm.dc_at_optimum, 3), round(mm.dc_before_correction, 3)   # |G F(1)|: at gamma_opt, at gamma
    (0.55, 0.657)
    """
    if not (rho > 0 and math.isfinite(rho)):
        raise DesignError(f"rho must be a positive finite number, got {rho!r}")
    if not (suboptimality >= 1.0 and math.isfinite(suboptimality)):
        raise DesignError(f"suboptimality must be >= 1, got {suboptimality!r}")
    key = (cutoff_hz, order, rho, suboptimality, n_grid)
    done = _SYNTHESES.setdefault(model, {})
    if key not in done:
        done[key] = _model_matching(model, cutoff_hz=cutoff_hz, order=order, rho=rho, suboptimality=suboptimality,
                                    n_grid=n_grid)
    return done[key]


def _model_matching(model: DiscreteModel, *, cutoff_hz: float, order: int, rho: float, suboptimality: float,
                    n_grid: int) -> MatchingResult:
    Wf, Wss = target_filter(model.dt, cutoff_hz, order)
    Gss = (model.Ad, model.Bd[:, None], model.Cd[None, :], np.array([[model.Dd]]))
    A, B, C, D = _matching_plant(bilinear_d2w(*Gss), bilinear_d2w(*Wss), rho)
    sb10ad = _sb10ad()
    try:
        gamma_opt = float(sb10ad(A.shape[0], 2, 3, 1, 1, 1e100, A, B, C, D)[0])
        gamma = suboptimality * gamma_opt
        out = sb10ad(A.shape[0], 2, 3, 1, 1, gamma, A, B, C, D, job=4)
    except Exception as exc:  # slycot reports failure through exceptions carrying an info code
        raise DesignError(f"H-infinity synthesis failed (rho={rho}, suboptimality={suboptimality}): {exc}") from exc
    Fd = bilinear_w2d(*out[1:5])
    F = _ss_to_filter(*Fd)
    dc_opt = _dc_at(model, A, B, C, D, gamma_opt) if suboptimality > 1.0 else None
    if F.pole_radius >= 1.0:
        raise DesignError(f"the synthesized F is unstable (pole radius {F.pole_radius:.9f})")
    GF = model.as_filter().then(F)
    dc_before = GF.dc_gain()
    dc_opt = dc_before if dc_opt is None else dc_opt
    if abs(dc_before) < 1e-6:
        raise DesignError(f"G F(1) = {dc_before:.3g}: the synthesized F cannot be DC corrected")
    F = F.scaled(1.0 / dc_before)
    f = np.linspace(0.0, 0.5 / model.dt, n_grid)
    err = float(np.max(np.abs(model.as_filter().then(F).freqresp(f, model.dt) - Wf.freqresp(f, model.dt))))
    zu = model.unstable_zeros()
    b = math.exp(-2 * math.pi * cutoff_hz * model.dt)
    bound = float(np.max(np.abs(((1 - b) / (zu - b)) ** order))) if zu.size else 0.0
    w_inv = DigitalFilter.from_factors(zeros=[b] * order, gain=(1 - b) ** -order, shift=-order)
    return MatchingResult(filter=F, inverse_target_filter=F.then(w_inv), target=Wf,
                          gamma_opt=float(gamma_opt), gamma=float(out[0]) if out[0] > 0 else gamma,
                          rho=float(rho), dc_before_correction=float(dc_before), dc_at_optimum=float(dc_opt),
                          error_hinf=err,
                          bound=bound, order=int(Fd[0].shape[0]))


def _dc_at(model: DiscreteModel, A, B, C, D, gamma: float) -> float:
    """G_d F(1) of the controller SB10AD forms at `gamma` (NaN where it cannot)."""
    try:
        out = _sb10ad()(A.shape[0], 2, 3, 1, 1, gamma, A, B, C, D, job=4)
        return float(model.as_filter().then(_ss_to_filter(*bilinear_w2d(*out[1:5]))).dc_gain())
    except Exception:  # slycot signals failure by exceptions; the value is a diagnostic only
        return math.nan


def _ss_to_filter(A, B, C, D) -> DigitalFilter:
    """SISO discrete state space -> SOS filter via eigenvalues and transmission zeros."""
    n = A.shape[0]
    poles = np.linalg.eigvals(A)
    zeros = transmission_zeros(A, B[:, 0], C[0], D[0, 0])
    dc = float((C @ np.linalg.solve(np.eye(n) - A, B) + D)[0, 0])
    ratio = np.prod(1.0 - zeros) / np.prod(1.0 - poles)
    return DigitalFilter.from_zpk(zeros, clean_conjugates(poles), float((dc / ratio).real))
