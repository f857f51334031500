"""Minimum-settling-time feedforward by linear programming.

The paper's problem statement (Section I, eq. (1)), on the sample grid of a
discrete model: find the command u that minimises the settling index K such
that |y_k - y_d| < epsilon for every k >= K, subject to

    |y_k - y_{k-1}| / dt               <= v_max     (output velocity)
    |y_k - 2 y_{k-1} + y_{k-2}| / dt^2 <= a_max     (output acceleration)

(finite differences, the record preceded by rest, as
:func:`ffcore.metrics.peak_rates` measures them), and optionally
|u_k| <= u_max, |u_k - u_{k-1}| / dt <= du_max and
|u_k - 2 u_{k-1} + u_{k-2}| / dt^2 <= d2u_max (from rest: the drive's limits,
:mod:`ffcore.limits`).

**The LP.** For a fixed K and a horizon of N samples the feasible commands
form a polyhedron: states, commands and outputs are variables, the dynamics
are sparse equalities, and the terminal condition (Ad - I) x_N + Bd u_N = 0
puts the state at the horizon at the equilibrium of the held command, so the
output stays where it is for ever after. O(N) non-zeros; see
:mod:`ffcore._settling_lp`.

**The search.** Feasibility is monotone in K (a command that settles at K
settles at K + 1) and in N (a command for N extends to N + 1 by holding it).
A lower bound comes from kinematics alone: the LP on the output only (rate
limits and band, no model, no terminal condition) relaxes every model's LP
for every horizon, so K below its optimum is infeasible for the model (its
smallest feasible K is found by galloping from a continuous-time braking
estimate, then bisection). The search then works on a short horizon n1
(K_kin + 1 ms, or N if shorter): the answer holds on the full horizon N by
monotonicity, and is certified there. A candidate K comes first from cheap
LPs: the certificate's LP (no terminal condition, limits relaxed) on a
horizon 0.2 ms past where the search starts, smallest feasible K by
galloping and bisection, a relaxation of the search LPs (nothing settles
below it). The candidate is the optimum when, on n1, the search LP (terminal
condition, limits tightened) is feasible at K -- solved at once with the
objective below, which gives the returned command -- and the certificate's
LP at K - 1 is infeasible: the two LPs the search needs anyway. Otherwise
(the short horizon's relaxation is not tight, the terminal condition binds)
a galloping search (from the candidate or from a `guess`, steps 1, 2, 4, ...)
and a bisection on the search LPs find the smallest feasible K on n1, and
on N if n1 was not enough. The answer, the certificate and the command do
not depend on the path: only the number of LPs does.

**Rigour at the boundary.** The search solves each LP with the band and every
limit tightened by the relative `margin`, so the command it returns satisfies
the strict ``|y - y_d| < epsilon`` of :func:`ffcore.metrics.settling` with room
for solver tolerances. Then:

* the command is simulated with :meth:`DiscreteModel.simulate` (the SOS
  cascade, not the LP's state space) and must settle exactly at K, within the
  rate limits;
* K - 1 is solved with the band and the limits *relaxed* by `margin`, and
  HiGHS must report it infeasible (scipy status 2). First without the
  terminal condition (band and limits on the short horizon only): a
  relaxation of the infinite-horizon problem, so if it is infeasible no
  command of any length settles at K - 1. If it is feasible, with the
  terminal condition on the full horizon: then no command settles at K - 1
  with the state at rest by N;
* the smallest band half-width with which the certificate's LP would be
  feasible (an LP that is always feasible, solved to optimality) must exceed
  epsilon (1 + margin): an independent check of the infeasibility verdict.

**Objective.** The search solves feasibility problems (objective 0). The
command returned is re-solved at the optimal K with the objective
sum_k |u_k - u_{k-1}| (its total variation [m]), which removes the arbitrary
chatter a feasible point may carry without changing K. With ``polish=False``
that LP keeps objective 0 (half its cost): for callers that need the time alone.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ._settling_lp import Certificate, Layout, OptimalSolverError, Plant, Solver, Spec
from .discretize import DEFAULT_SAMPLE_RATE_HZ, DiscreteModel
from .errors import DesignError
from .metrics import first_applied, peak_rates, settling
from .trajectory import check_sampling, make_profile

__all__ = [
    "OptimalResult",
    "SettlingSearch",
    "Certificate",
    "OptimalSolverError",
    "minimum_settling",
    "search_settling",
    "double_integrator",
    "DEFAULT_TAILS_S",
    "DEFAULT_MARGIN",
    "MAX_HORIZON_SAMPLES",
]

#: Horizons tried when none is given: the rest-to-rest kinematic time plus each tail [s].
DEFAULT_TAILS_S = (2e-3, 10e-3)
#: Longest horizon [samples] a search accepts (an LP with 10 states takes about 1 s per 1000 samples here).
MAX_HORIZON_SAMPLES = 50_000
#: Relative tightening (search) and relaxation (certificates) of the band and the limits.
DEFAULT_MARGIN = 1e-6
#: The search runs first on a horizon this much longer than the kinematic bound [s].
_SEARCH_TAIL_S = 1e-3
#: The proposal's LPs (:func:`_propose`) run on a horizon this much longer than where it starts [s].
_PROPOSAL_TAIL_S = 0.2e-3
#: Held-command time appended to the returned command for the verification [s].
_VERIFY_TAIL_S = 5e-3


@dataclass(frozen=True, eq=False)
class OptimalResult:
    """Minimum-settling-time command on a discrete model.

    Attributes
    ----------
    feasible : bool
        False when no command settles within the horizon (see `message`).
    message : str
        What was found, or why nothing was.
    settle_s : float or None
        Settling time settle_index * dt [s], counted from the first command
        sample (rest before it), as :func:`ffcore.metrics.settling` does.
    settle_index : int or None
        K: y_k is inside the band for every k >= K (verified by simulation).
    infeasible_below_s : float or None
        (K - 1) * dt [s]: the settling time one sample earlier, certified
        infeasible by `certificate`. For an infeasible result N * dt: nothing
        settles within the horizon.
    certificate : Certificate or None
        HiGHS's verdict on K - 1 with relaxed limits, ``infeasible`` checked
        True. ``certificate.terminal`` False: the LP without the terminal
        condition, so no command of any length settles at K - 1
        (:attr:`certified_any_input`); True: the LP with the terminal condition
        on the full horizon (tried when the first is feasible), so none does
        within this horizon. For an infeasible result, the verdict on K = N.
        None when K = 0.
    min_epsilon_below_m : float or None
        Smallest band half-width [m] with which the certificate's LP would be
        feasible (always > epsilon (1 + margin); checked): how far K - 1 is.
    command : ndarray or None
        u [model input units; m for the stage], time-major, starting at
        sample 0; constant from `active_samples` on, with at least 5 ms of the
        held value after the horizon.
    output : ndarray or None
        model.simulate(command) [m].
    horizon_samples : int
        N of the (last) horizon tried; the certificates hold within it.
    horizon_s : float
        N * dt [s].
    active_samples : int or None
        Samples of the command before it is held (the search horizon, <= N).
    dt : float
        Sample period [s].
    kinematic_lower_index : int or None
        Smallest K feasible for the output's kinematics alone (relaxed limits).
    solve_time_s : float
        Wall time of the whole search: LP builds, solves, verification [s].
    n_lp_solves : int
        LPs solved (kinematic, search, final and certificates).
    peak_velocity_m_s, peak_accel_m_s2 : float or None
        Of `output`, by finite differences [m/s], [m/s^2].
    max_abs_command_m : float or None
        max |command| [m].
    terminal_command_m : float or None
        The held command [m].
    """

    feasible: bool
    message: str
    settle_s: float | None
    settle_index: int | None
    infeasible_below_s: float | None
    certificate: Certificate | None
    min_epsilon_below_m: float | None
    command: np.ndarray | None
    output: np.ndarray | None
    horizon_samples: int
    horizon_s: float
    active_samples: int | None
    dt: float
    kinematic_lower_index: int | None
    solve_time_s: float
    n_lp_solves: int
    peak_velocity_m_s: float | None
    peak_accel_m_s2: float | None
    max_abs_command_m: float | None
    terminal_command_m: float | None

    @property
    def certified_any_input(self) -> bool:
        """True when no command of any length settles at K - 1 (not only within the horizon)."""
        c = self.certificate
        return bool(self.feasible and c is not None and c.infeasible and not c.terminal)


def double_integrator(sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ) -> DiscreteModel:
    """ZOH double integrator y'' = a: the kinematic reference for :func:`minimum_settling`.

    ``ContinuousModel`` requires strictly stable poles, so the discrete fields
    are written directly. State (position [m], velocity * dt [m]); input
    a * dt^2 [m] (acceleration held over each sample, scaled so that the
    matrices are of order one): Ad = [[1, 1], [0, 1]], Bd = [1/2, 1],
    Cd = [1, 0], G_d(z) = (z + 1) / (2 (z - 1)^2).

    Parameters
    ----------
    sample_rate_hz : float
        [Hz].

    Returns
    -------
    DiscreteModel
        With a double pole at 1: it has no DC gain (do not call ``dc_gain``),
        and its ``simulate`` (SOS, stable poles only) refuses it;
        ``simulate_ss`` works.

    Examples
    --------
    >>> from ffcore.spec import A_MAX_M_S2
    >>> r = minimum_settling(double_integrator(100e3), 500e-6, epsilon=1e-6,
    ...                      v_max=2.0, a_max=A_MAX_M_S2)
    >>> round(r.settle_s * 1e3, 2)
    0.79
    """
    if not (_is_number(sample_rate_hz) and sample_rate_hz > 0):
        raise DesignError(f"sample_rate_hz must be a positive finite number [Hz], got {sample_rate_hz!r}")
    return DiscreteModel(dt=1.0 / float(sample_rate_hz), Ad=np.array([[1.0, 1.0], [0.0, 1.0]]),
                         Bd=np.array([0.5, 1.0]), Cd=np.array([1.0, 0.0]), Dd=0.0,
                         poles=np.array([1.0, 1.0], dtype=complex), zeros=np.array([-1.0], dtype=complex),
                         gain=0.5, continuous=None)


def minimum_settling(model: DiscreteModel, length_m: float, *, epsilon: float, v_max: float, a_max: float,
                     horizon_s: float | None = None, u_max: float | None = None, du_max: float | None = None,
                     d2u_max: float | None = None, margin: float = DEFAULT_MARGIN, time_limit_s: float = 120.0,
                     progress=None, guess_s: float | None = None, polish: bool = True) -> OptimalResult:
    """Command with the smallest settling time on `model`, by a sparse LP search.

    Implements the paper's problem (eq. (1)) exactly on the sample grid; the
    module docstring gives the formulation, the search and the certificates.

    Parameters
    ----------
    model : DiscreteModel
        SISO discrete model at rest before sample 0: stable, or with poles on
        the unit circle at 1 (such as :func:`double_integrator`).
    length_m : float
        Move length y_d [m], non-zero (negative moves backwards).
    epsilon : float
        Settling band half-width [m].
    v_max, a_max : float
        Output velocity [m/s] and acceleration [m/s^2] limits (finite differences).
    horizon_s : float, optional
        Horizon N * dt [s] by which the command must bring the state to the
        equilibrium of its held value. Default: the rest-to-rest kinematic
        time (trapezoid under v_max, a_max) plus 2 ms, and, if nothing settles
        within that, plus 10 ms (:data:`DEFAULT_TAILS_S`). The optimum stops
        depending on it a few samples after K (8 samples on the paper's model
        at 100 kHz).
    u_max : float, optional
        Bound on |u| [input units; m].
    du_max : float, optional
        Bound on |u_k - u_{k-1}| / dt [input units / s], from rest.
    d2u_max : float, optional
        Bound on |u_k - 2 u_{k-1} + u_{k-2}| / dt^2 [input units / s^2], from rest
        (and into the held command after the horizon).
    margin : float
        Relative tightening of band and limits in the search, relaxation in
        the certificates (default 1e-6).
    time_limit_s : float
        HiGHS time limit per LP [s].
    progress : callable(str), optional
        Told about every LP solved (long horizons take seconds per LP).
    guess_s : float, optional
        A guess of the minimum settling time [s] (the optimum at another sample
        rate, or with another band): the answer does not depend on it (the
        search tries it first); a close guess saves LPs.
    polish : bool
        True (default): the command returned minimises its total variation at
        the optimal K (the module's objective). False: it is the search LP's
        feasible point at K (objective 0), verified by simulation in the same
        way; K, the certificate and `min_epsilon_below_m` are the same. For
        callers that need the optimum's time alone: that last LP costs about
        half as much (measured at 200 kHz on the paper's stage: 0.54 s against
        1.23 s CPU).

    Returns
    -------
    OptimalResult
        ``feasible=False``, with a message naming the horizon, when no command
        settles within it (the limits cannot cover the distance, or u_max,
        du_max forbid it): an infeasible request is a result, not an exception.

    Raises
    ------
    DesignError
        Invalid arguments (non-positive limits, zero length, bad horizon,
        unstable model).
    OptimalSolverError
        HiGHS stopped without a verdict (time limit, numerical difficulty),
        its verdicts contradict each other, or the command failed its
        verification by simulation.

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> g = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> from ffcore.spec import A_MAX_M_S2
    >>> r = minimum_settling(g, 500e-6, epsilon=1e-6, v_max=2.0, a_max=A_MAX_M_S2)
    >>> r.settle_index, r.certificate.infeasible
    (84, True)
    """
    return search_settling(model, length_m, epsilon=epsilon, v_max=v_max, a_max=a_max, horizon_s=horizon_s,
                           u_max=u_max, du_max=du_max, d2u_max=d2u_max, margin=margin, time_limit_s=time_limit_s,
                           progress=progress, guess_s=guess_s, polish=polish).result()


def search_settling(model: DiscreteModel, length_m: float, *, epsilon: float, v_max: float, a_max: float,
                    horizon_s: float | None = None, u_max: float | None = None, du_max: float | None = None,
                    d2u_max: float | None = None, margin: float = DEFAULT_MARGIN, time_limit_s: float = 120.0,
                    progress=None, guess_s: float | None = None, polish: bool = True) -> "SettlingSearch":
    """The LPs of :func:`minimum_settling` (same parameters and errors), without its verification by simulation.

    ``search_settling(...).result()`` is ``minimum_settling(...)``. The search needs HiGHS alone; the
    verification filters the command through the model (scipy.signal, whose import costs about a second):
    ``ffc reproduce`` searches on its other core while this one imports, and verifies here.
    """
    t0 = time.perf_counter()
    _check_model(model)
    if not (_is_number(length_m) and length_m != 0.0):
        raise DesignError(f"length_m must be a finite non-zero number [m], got {length_m!r}")
    for name, value in (("epsilon", epsilon), ("v_max", v_max), ("a_max", a_max), ("time_limit_s", time_limit_s)):
        _check_positive(name, value)
    for name, value in (("u_max", u_max), ("du_max", du_max), ("d2u_max", d2u_max), ("horizon_s", horizon_s)):
        if value is not None:
            _check_positive(name, value)
    if not (_is_number(margin) and 0.0 < margin < 1e-2):
        raise DesignError(f"margin must be a number in (0, 0.01), got {margin!r}")

    dt = model.dt
    t_kin = make_profile("trapezoid", abs(float(length_m)), float(v_max), float(a_max)).duration_s
    check_sampling(t_kin, 1.0 / dt)
    if horizon_s is None:
        horizons = [int(math.ceil((t_kin + tail) / dt - 1e-9)) for tail in DEFAULT_TAILS_S]
    else:
        horizons = [int(math.ceil(horizon_s / dt - 1e-9))]
        if horizons[0] < 2:
            raise DesignError(f"horizon_s = {horizon_s!r} s is shorter than 2 samples of {dt!r} s; "
                              "expected at least 2 * dt")

    if max(horizons) > MAX_HORIZON_SAMPLES:
        raise DesignError(
            f"the horizon of {max(horizons)} samples ({max(horizons) * dt:.6g} s at {1 / dt:g} Hz) is beyond the "
            f"{MAX_HORIZON_SAMPLES} samples one LP search can take here; expected a move whose kinematic time "
            f"(v_max = {float(v_max)!r} m/s, a_max = {float(a_max)!r} m/s^2) and horizon_s fit that: check the "
            "limits and the sample rate, or give a shorter horizon_s")
    spec = Spec(target=float(length_m) / epsilon, w=v_max * dt / epsilon, s=a_max * dt * dt / epsilon,
                 u=math.inf if u_max is None else u_max / epsilon,
                 du=math.inf if du_max is None else du_max * dt / epsilon,
                 d2u=math.inf if d2u_max is None else d2u_max * dt * dt / epsilon)
    solver = Solver(spec, float(time_limit_s), float(margin), progress=progress, polish=bool(polish))
    plant = Plant.of(model)
    guess = None if guess_s is None else int(round(guess_s / dt))
    found, lp_command, certificate, min_eps = None, None, None, None
    for N in horizons:
        found = _search(plant, N, solver, dt, guess)
        if found.feasible:
            lp_command, certificate, min_eps = _command(plant, found, solver, float(epsilon))
            break
    return SettlingSearch(model=model, length_m=float(length_m), epsilon=float(epsilon), v_max=float(v_max),
                          a_max=float(a_max), margin=solver.margin, found=found, lp_command=lp_command,
                          certificate=found.certificate if lp_command is None else certificate,
                          min_epsilon_below_m=min_eps, n_lp_solves=solver.n, search_time_s=time.perf_counter() - t0)


@dataclass(frozen=True, eq=False)
class SettlingSearch:
    """What :func:`search_settling`'s LPs found; :meth:`result` verifies it (:func:`minimum_settling`'s result).

    Attributes
    ----------
    model : DiscreteModel
    length_m, epsilon, v_max, a_max, margin : float
        The request (SI units; `margin` relative).
    found : object
        The search's verdict (private).
    lp_command : ndarray or None
        The optimal LP's command u_0..u_n1 [m] (None: nothing settles within the horizons).
    certificate : Certificate or None
        The verdict on K - 1 (or on K = N when nothing settles).
    min_epsilon_below_m : float or None
        The band the certificate's LP would need [m].
    n_lp_solves : int
    search_time_s : float
        Wall time of the LPs [s].
    """

    model: DiscreteModel
    length_m: float
    epsilon: float
    v_max: float
    a_max: float
    margin: float
    found: _Found
    lp_command: np.ndarray | None
    certificate: Certificate | None
    min_epsilon_below_m: float | None
    n_lp_solves: int
    search_time_s: float

    @property
    def feasible(self) -> bool:
        return self.lp_command is not None

    def result(self) -> OptimalResult:
        """The command simulated on the model and checked (settles exactly at K, within the limits).

        Raises
        ------
        OptimalSolverError
            The command fails the check (the margin below the solver's tolerance).
        """
        t0 = time.perf_counter()
        if self.lp_command is None:
            f, dt = self.found, self.model.dt
            return OptimalResult(
                feasible=False, message=f.message, settle_s=None, settle_index=None,
                infeasible_below_s=f.N * dt, certificate=f.certificate,
                min_epsilon_below_m=None, command=None, output=None, horizon_samples=f.N, horizon_s=f.N * dt,
                active_samples=None, dt=dt, kinematic_lower_index=f.k_kin,
                solve_time_s=self.search_time_s + time.perf_counter() - t0, n_lp_solves=self.n_lp_solves,
                peak_velocity_m_s=None, peak_accel_m_s2=None, max_abs_command_m=None, terminal_command_m=None)
        return _verified(self, t0)


# --------------------------------------------------------------------------- search


@dataclass(frozen=True)
class _Found:
    feasible: bool
    N: int                 # full horizon
    K: int | None
    N_used: int | None     # horizon of the LP that found K
    k_kin: int | None
    certificate: Certificate | None
    message: str = ""
    polished: tuple | None = None   # (Certificate, x): the search LP at K with the objective, when solved


def _search(plant: Plant, N: int, solver: Solver, dt: float, guess: int | None = None) -> _Found:
    """Smallest K feasible (tightened limits) within horizon N, or why there is none (`guess`: see _smallest)."""
    cert = solver.verdict(Layout.build(None, N, terminal=True), N, relaxed=True, kinematic=True)
    if cert.infeasible:
        return _Found(False, N, None, None, None, cert,
                      f"infeasible within the horizon of {N * dt * 1e3:.6g} ms ({N} samples): the output "
                      f"cannot cover {abs(solver.spec.target):.6g} epsilon under the velocity and acceleration "
                      f"limits (kinematics alone); a longer horizon_s or looser limits are needed")
    k_kin = _kinematic_bound(N, solver, dt)
    n1 = min(N, k_kin + int(math.ceil(_SEARCH_TAIL_S / dt)))
    k_lo = k_kin
    short = Layout.build(plant, n1, terminal=True, accel=solver.accel)
    proposed = _propose(plant, n1, k_kin, solver, dt, guess)
    if proposed is not None:
        cert = solver.verdict(Layout.build(plant, n1, terminal=False, accel=solver.accel), proposed - 1,
                              relaxed=True)
        if cert.infeasible:
            polished = solver.solve(short, proposed, relaxed=False, objective=solver.polish)
            if not polished[0].infeasible:
                return _Found(True, N, proposed, n1, k_kin, cert, polished=polished)
        k_lo = proposed  # the proposal's relaxation: below it nothing settles, on any horizon >= its own
    full = short if n1 == N else Layout.build(plant, N, terminal=True, accel=solver.accel)
    K, N_used, cert = None, N, None
    if n1 < N:
        K = _smallest(short, k_lo, None, solver, guess)
        if K is not None:
            N_used = n1
            if K > 0:
                cert = _certify(plant, K, n1, N, solver)
                if not cert.infeasible:  # the short horizon was not enough: search the full one
                    K, N_used, cert = _smallest(full, k_lo, K, solver), N, None
    if K is None and (n1 == N or not solver.verdict(full, N, relaxed=False).infeasible):
        K = _smallest(full, k_lo, None, solver, guess)
    if K is None:  # not even K = N is feasible (feasibility is monotone in K)
        cert = solver.verdict(full, N, relaxed=True)
        boundary = "" if cert.infeasible else (" (with the limits relaxed by the margin it is feasible: the "
                                               "request is on the boundary)")
        limits = ("limits" if math.isinf(solver.spec.u) and math.isinf(solver.spec.du) and math.isinf(solver.spec.d2u)
                  else "limits and the command limits")
        return _Found(False, N, None, None, k_kin, cert,
                      f"infeasible within the horizon of {N * dt * 1e3:.6g} ms ({N} samples): no command brings "
                      f"the output into the band and the state to rest under the velocity and acceleration "
                      f"{limits}{boundary}; a longer horizon_s or looser limits may help")
    return _Found(True, N, K, N_used, k_kin, cert)


def _propose(plant: Plant, n1: int, k_kin: int, solver: Solver, dt: float, guess: int | None) -> int | None:
    """A candidate K for the search, from cheap LPs; :func:`_search` verifies it (None: no candidate).

    The smallest K >= k_kin whose certificate LP (no terminal condition,
    limits relaxed) is feasible on a short horizon n0 (:data:`_PROPOSAL_TAIL_S`
    past where the search starts: `guess`, else k_kin), by galloping and
    bisection (feasibility is monotone in K). That LP relaxes the search LPs
    on every horizon >= n0, so nothing settles below the candidate; it is
    the optimum when the search LP (terminal condition, tightened) is
    feasible at it on n1 and the certificate LP on n1 is infeasible one
    sample earlier -- two LPs the search solves anyway (the command and the
    certificate). The LPs here are several times cheaper than the search's:
    the horizon is shorter, and the cost grows faster than the horizon.
    """
    if k_kin < 1:
        return None
    start = k_kin if guess is None else max(guess, k_kin)
    lp = Layout.build(plant, min(n1, start + int(math.ceil(_PROPOSAL_TAIL_S / dt))), terminal=False,
                      accel=solver.accel)
    # the band covers y_K..y_{ny - 1}; K_kin - 1 is not tried (below the kinematic bound)
    return _first_feasible(lambda K: not solver.verdict(lp, K, relaxed=True).infeasible, k_kin - 1, lp.ny - 1,
                           start)


def _kinematic_bound(N: int, solver: Solver, dt: float) -> int:
    """K below which the output's kinematics alone (relaxed limits) cannot settle.

    The LP on y alone without the terminal condition, on a horizon
    N_k = min(N, K_up + 1 ms) with K_up the sampled exact-stop trapezoid's
    end: every command of every model that settles at K satisfies it, so
    its infeasible K are infeasible for the model on every horizon. The
    smallest feasible K in [0, K_up] is found by galloping from
    :func:`_braking_estimate` and bisection: the estimate saves LPs, the
    answer does not depend on it.
    """
    spec = solver.spec
    t_up = make_profile("trapezoid", abs(spec.target), spec.w, spec.s).duration_s  # in samples
    k_up = min(N, int(math.ceil(t_up)) + 1)
    kin = Layout.build(None, min(N, k_up + int(math.ceil(_SEARCH_TAIL_S / dt))), terminal=False)

    # K = -1 settles nowhere; the sampled trapezoid settles by K_up
    return _first_feasible(lambda K: not solver.verdict(kin, K, relaxed=True, kinematic=True).infeasible, -1,
                           min(k_up, kin.N), int(_braking_estimate(spec)), hi_feasible=True)


def _braking_estimate(spec: Spec) -> float:
    """Continuous-time estimate of the kinematic settling time [samples]: the fastest output that
    reaches the near band edge moving just slowly enough to stop (at s) before the far edge."""
    dist = abs(spec.target) - 1.0
    if dist <= 0.0:
        return 0.0
    v_in = math.sqrt(4.0 * spec.s)                               # stops within the band's width of 2
    v_peak = min(spec.w, math.sqrt(spec.s * dist + 0.5 * v_in * v_in))
    v_in = min(v_in, v_peak)
    ramps = v_peak / spec.s + (v_peak - v_in) / spec.s
    cruise = max(dist - (v_peak * v_peak - 0.5 * v_in * v_in) / spec.s, 0.0) / spec.w
    return ramps + cruise


def _certify(plant: Plant, K: int, n1: int, N: int, solver: Solver) -> Certificate:
    """Verdict on K - 1 (relaxed): without the terminal condition on n1 samples, else with it on N."""
    cert = solver.verdict(Layout.build(plant, n1, terminal=False, accel=solver.accel), K - 1, relaxed=True)
    if cert.infeasible:
        return cert
    return solver.verdict(Layout.build(plant, N, terminal=True, accel=solver.accel), K - 1, relaxed=True)


def _smallest(lp: Layout, k_min: int, k_feasible: int | None, solver: Solver, guess: int | None = None) -> int | None:
    """Smallest K in [k_min, N] feasible for `lp` (tightened), given K < k_min is infeasible.

    `k_feasible`, when given, is known feasible. Galloping then bisection;
    None when even K = N is infeasible. A `guess` (feasibility is monotone in K)
    is tried first and the galloping starts from it, downwards when it is
    feasible: the same K, in fewer LPs when the guess is close.
    """
    def feasible(K: int) -> bool:
        return not solver.verdict(lp, K, relaxed=False).infeasible

    if k_feasible is not None:
        return _first_feasible(feasible, k_min - 1, k_feasible, k_feasible, hi_feasible=True)
    seed = guess if guess is not None and k_min <= guess <= lp.N else None
    return _first_feasible(feasible, k_min - 1, lp.N, seed)


def _first_feasible(feasible, lo: int, hi: int, seed: int | None = None, *, hi_feasible: bool = False) -> int | None:
    """Smallest K in (lo, hi] with ``feasible(K)``, a predicate monotone in K that is False at `lo`.

    Gallops from `seed` (default lo + 1; clipped to (lo, hi]), downwards when it is feasible and
    upwards otherwise, in steps of 1, 2, 4, ..., then bisects: the answer does not depend on the
    seed, the number of calls does. `hi_feasible`: `hi` is known feasible (never called there).
    None when `hi` is infeasible.
    """
    if hi <= lo:
        return None
    seed = lo + 1 if seed is None else min(max(seed, lo + 1), hi)

    def ok(K: int) -> bool:
        return (K == hi and hi_feasible) or feasible(K)

    step = 1
    if ok(seed):
        hi = seed
        while hi - lo > 1:
            cand = max(hi - step, lo + 1)
            if not ok(cand):
                lo = cand
                break
            hi, step = cand, step * 2
    else:
        lo = seed
        while True:
            if lo == hi:
                return None
            cand = min(lo + step, hi)
            if ok(cand):
                hi = cand
                break
            lo, step = cand, step * 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


def _command(plant: Plant, found: _Found, solver: Solver, epsilon: float) -> tuple:
    """(u_0..u_n1 [m], certificate, min_epsilon_below_m [m]): the command at the optimal K (polished unless
    ``polish=False``) and K - 1 certified, with the band it would need."""
    N, K, n1 = found.N, found.K, found.N_used
    cert, x = found.polished or solver.solve(Layout.build(plant, n1, terminal=True, accel=solver.accel), K,
                                             relaxed=False, objective=solver.polish)
    if cert.infeasible:
        objective = "with the total-variation objective" if solver.polish else "when solved again"
        raise OptimalSolverError(f"the LP at K = {K} was feasible in the search but HiGHS finds it infeasible "
                                 f"{objective}: {cert.message}")
    certificate, min_eps = found.certificate, None
    if K > 0:
        if certificate is None:
            certificate = _certify(plant, K, n1, N, solver)
        if certificate.infeasible:
            lp = Layout.build(plant, certificate.horizon_samples, terminal=certificate.terminal, accel=solver.accel)
            min_eps = solver.min_band(lp, K - 1) * epsilon
            if min_eps <= epsilon * (1.0 + solver.margin):
                raise OptimalSolverError(f"HiGHS reports K - 1 = {K - 1} infeasible but finds it feasible with "
                                         f"a band of {min_eps!r} m <= epsilon = {epsilon!r} m: contradictory "
                                         "verdicts")

    lay = Layout.build(plant, n1, terminal=True, accel=solver.accel)
    return x[lay.ou:lay.ou + n1 + 1] * epsilon, certificate, min_eps


def _verified(search: SettlingSearch, t0: float) -> OptimalResult:
    """The command held after the horizon, simulated on the model and checked; the result."""
    model, found, u, certificate, min_eps = (search.model, search.found, search.lp_command, search.certificate,
                                             search.min_epsilon_below_m)
    length_m, epsilon, v_max, a_max = search.length_m, search.epsilon, search.v_max, search.a_max
    dt, N, K, n1 = model.dt, found.N, found.K, found.N_used
    tail = (N - n1) + int(math.ceil(_VERIFY_TAIL_S / dt))
    command = np.concatenate([u[:n1], np.full(tail, u[n1])])
    output = _simulate(model, command)
    st = settling(output, length_m, epsilon, dt, start=first_applied(command))
    vpk, apk = peak_rates(output, dt)
    if st.index != K or st.time_s != K * dt:
        raise OptimalSolverError(f"the LP's command settles at sample {st.index} ({st.time_s!r} s from its first "
                                 f"applied sample) on simulation; expected the LP's K = {K} (is the margin "
                                 f"{search.margin!r} below the solver tolerance?)")
    if vpk > v_max or apk > a_max:
        raise OptimalSolverError(f"the LP's command gives peak |v| = {vpk!r} m/s, |a| = {apk!r} m/s^2 on "
                                 f"simulation; expected at most v_max = {v_max!r}, a_max = {a_max!r}")
    head = f"settles at sample {K} ({K * dt * 1e3:.6g} ms)"
    if certificate is None:
        message = f"{head}: the target is within the band of the start"
    elif certificate.infeasible:
        scope = ("for any command of any length (LP without the terminal condition)"
                 if not certificate.terminal else
                 f"within the horizon of {N * dt * 1e3:.6g} ms with the state at rest at its end (without "
                 "that terminal condition the LP is feasible up to the horizon)")
        message = (f"{head}; sample {K - 1} is infeasible {scope}: HiGHS "
                   f"'{certificate.message.split(' (')[0].rstrip('. ')}', and it would need epsilon >= "
                   f"{min_eps * 1e6:.6g} um")
    else:
        message = (f"{head}, but with the limits relaxed by {search.margin!r} sample {K - 1} is feasible: "
                   f"the optimum lies within the margin of the boundary")
    return OptimalResult(
        feasible=True, message=message, settle_s=K * dt, settle_index=K,
        infeasible_below_s=(K - 1) * dt if K > 0 else None, certificate=certificate,
        min_epsilon_below_m=min_eps, command=command, output=output,
        horizon_samples=N, horizon_s=N * dt, active_samples=n1, dt=dt, kinematic_lower_index=found.k_kin,
        solve_time_s=search.search_time_s + time.perf_counter() - t0, n_lp_solves=search.n_lp_solves,
        peak_velocity_m_s=vpk, peak_accel_m_s2=apk, max_abs_command_m=float(np.max(np.abs(command))),
        terminal_command_m=float(u[n1]))


# --------------------------------------------------------------------------- helpers


def _simulate(model: DiscreteModel, u: np.ndarray) -> np.ndarray:
    """model.simulate (O(N) SOS) for stable models; the state recursion otherwise."""
    if np.max(np.abs(model.poles)) < 1.0:
        return model.simulate(u)
    return model.simulate_ss(u)


def _check_model(model) -> None:
    if not isinstance(model, DiscreteModel):
        raise DesignError(f"model must be a DiscreteModel, got {type(model).__name__}")
    n = model.order
    if model.Ad.shape != (n, n) or model.Bd.shape != (n,) or model.Cd.shape != (n,):
        raise DesignError(f"model state space has shapes Ad {model.Ad.shape}, Bd {model.Bd.shape}, "
                          f"Cd {model.Cd.shape}; expected ({n}, {n}), ({n},), ({n},)")
    if np.max(np.abs(model.poles)) > 1.0 + 1e-12:
        raise DesignError(f"model has a pole of modulus {float(np.max(np.abs(model.poles)))!r} > 1: an unstable model "
                          "has no equilibrium to settle at")


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool) \
        and math.isfinite(value)


def _check_positive(name: str, value) -> None:
    if not (_is_number(value) and value > 0):
        raise DesignError(f"{name} must be a positive finite number, got {value!r}")
