"""The sparse settling LP behind :mod:`ffcore.optimal` (private module).

For a candidate settling sample K and a horizon of N samples, the commands
that settle at K under the output's rate limits form a polyhedron:

* variables: states x_0..x_N, commands u_0..u_N (u_N is held for ever after),
  outputs y_0..y_N, their first differences w and second differences s, and
  the command increments split into positive and negative parts p, q, and
  (with an acceleration limit on the command) their differences a;
* equalities: x_{k+1} = Ad x_k + Bd u_k, y_k = Cd x_k + Dd u_k,
  w_k = y_k - y_{k-1}, s_k = w_k - w_{k-1} (rest before sample 0),
  p_k - q_k = u_k - u_{k-1}, a_k = (p_k - q_k) - (p_{k-1} - q_{k-1}) (and
  a_{N+1} = -(p_N - q_N): the step into the held command), and the terminal condition
  (Ad - I) x_N + Bd u_N = 0: the state at the horizon is an equilibrium of the
  held input, so y_k = y_N and w_k = 0 for every k > N (the last second
  difference is s_{N+1} = -w_N). For a stable model x_N = (I - Ad)^-1 Bd u_N;
  for a double integrator, zero velocity and u_N = 0;
* bounds: x_0 = 0 (rest), the band on y_K..y_N, |w| <= v_max dt,
  |s| <= a_max dt^2, |u| <= u_max, p, q <= du_max dt, |a| <= d2u_max dt^2.

Without the terminal condition the blocks stop at N - 1: a relaxation of the
problem for every command of any length. The kinematic layout (no plant)
keeps y, w and s only: a relaxation for every model.

Every row touches a bounded number of variables: O(N) non-zeros, no dense
N x N (lifted Markov-parameter) matrix, and K changes variable bounds only.
The plant is taken in real modal coordinates (2 x 2 blocks [[a, b], [-b, a]]
per pole pair a + j b, scaled so that each block's input column has unit
norm) when its eigenvectors are well conditioned, in the model's own
coordinates otherwise (a Jordan block, such as the double integrator's). The
input-output map, and so the feasible set in (u, y), does not depend on the
coordinates; HiGHS's interior-point solver is about four times faster on the
block-diagonal form than on the balanced cascade (measured at N = 1000).

Units: positions, states and commands in units of epsilon, so the band is
+-1 and HiGHS's absolute tolerances are relative to the band.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from .discretize import DiscreteModel
from .errors import FFCoreError

__all__ = ["Certificate", "OptimalSolverError", "Spec", "Plant", "Layout", "Solver"]

#: HiGHS primal/dual feasibility tolerance, in units of epsilon.
TOLERANCE = 1e-9
#: Tried in turn until HiGHS gives a verdict: (method, presolve). The dual simplex
#: often stops with status "unknown" on the infeasible LPs of this family; IPX does not.
SOLVERS = (("highs-ipm", True), ("highs-ipm", False), ("highs-ds", True))
OPTIMAL, INFEASIBLE = 0, 2


class OptimalSolverError(FFCoreError, RuntimeError):
    """HiGHS gave no verdict (time limit, numerical trouble), its verdicts
    contradict each other, or the LP's command failed its verification."""


@dataclass(frozen=True)
class Certificate:
    """HiGHS's verdict on one LP of the search.

    Attributes
    ----------
    settle_index : int
        The candidate settling sample K of that LP.
    horizon_samples : int
        N of that LP.
    terminal : bool
        True: the LP has the terminal condition (state at equilibrium at N).
        False: band and limits on samples 0..N-1 only (a relaxation of every
        command of any length).
    kinematic : bool
        True when the LP constrains the output alone (no model): a relaxation
        of every model.
    relaxed_by : float
        Band and limits were widened by this relative margin (0: tightened).
    method : str
        scipy ``linprog`` method that gave the verdict.
    status : int
        scipy ``linprog`` status (0 optimal, 2 infeasible).
    message : str
        scipy/HiGHS message, with the HiGHS model status.
    infeasible : bool
        ``status == 2``: HiGHS proved the LP infeasible.
    """

    settle_index: int
    horizon_samples: int
    terminal: bool
    kinematic: bool
    relaxed_by: float
    method: str
    status: int
    message: str
    infeasible: bool


@dataclass(frozen=True)
class Spec:
    """Band centre and limits in LP units (epsilon; per sample)."""

    target: float
    w: float   # |y_k - y_{k-1}| bound
    s: float   # |second difference| bound
    u: float   # |u| bound
    du: float  # |u_k - u_{k-1}| bound
    d2u: float = float("inf")   # |u_k - 2 u_{k-1} + u_{k-2}| bound


@dataclass(frozen=True, eq=False)
class Plant:
    """State space used by the LP (modal coordinates when well conditioned)."""

    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: float
    modal: bool

    @property
    def n(self) -> int:
        return self.Bd.size

    @classmethod
    def of(cls, model: DiscreteModel) -> "Plant":
        """Real modal form: 2 x 2 blocks [[a, b], [-b, a]] for lambda = a + j b, scaled per block."""
        Ad, Bd, Cd, Dd = (np.asarray(model.Ad, float), np.asarray(model.Bd, float),
                          np.asarray(model.Cd, float), float(model.Dd))
        lam, V = np.linalg.eig(Ad)
        n = lam.size
        gaps = np.abs(lam[:, None] - lam[None, :]) + np.eye(n)
        if n < 2 or np.min(gaps) < 1e-8:
            return cls(Ad, Bd, Cd, Dd, False)
        cols, blocks = [], []
        for i in np.argsort(-np.abs(lam.imag)):  # conjugate pairs first, then real roots
            li = lam[i]
            if li.imag > 1e-12 * max(1.0, abs(li)):
                cols += [V[:, i].real, V[:, i].imag]
                blocks.append(np.array([[li.real, li.imag], [-li.imag, li.real]]))
            elif abs(li.imag) <= 1e-12 * max(1.0, abs(li)):
                cols.append(V[:, i].real)
                blocks.append(np.array([[li.real]]))
        if len(cols) != n:
            return cls(Ad, Bd, Cd, Dd, False)
        T = np.column_stack(cols)
        if not np.isfinite(np.linalg.cond(T)) or np.linalg.cond(T) > 1e8:
            return cls(Ad, Bd, Cd, Dd, False)
        Bm = np.linalg.solve(T, Bd)
        Cm = Cd @ T
        Am = np.zeros((n, n))
        i = 0
        for blk in blocks:
            m = blk.shape[0]
            Am[i:i + m, i:i + m] = blk
            norm = float(np.linalg.norm(Bm[i:i + m]))
            if norm > 0.0:
                Bm[i:i + m] /= norm
                Cm[i:i + m] *= norm
            i += m
        return cls(Am, Bm, Cm, Dd, True)


@dataclass(frozen=True, eq=False)
class Layout:
    """Variable offsets and the equality matrix of one horizon.

    Blocks, in order: x (nx states of size n), u (nu), y (ny), w (ny: first
    differences), s (ns: second differences), p and q (nu each: positive and
    negative command increments), and with `accel` a (na: the increments'
    differences, one more with the terminal condition). With the terminal condition every block
    runs to sample N (s to N + 1: the last second difference is -w_N);
    without it, to N - 1. The kinematic layout (no plant) has y, w and s only.
    """

    N: int
    n: int
    terminal: bool
    nu: int
    ny: int
    ns: int
    ox: int
    ou: int
    oy: int
    ow: int
    os: int
    op: int
    nvar: int
    A: sp.csc_array = field(repr=False)
    oa: int = 0
    na: int = 0

    def describe(self) -> str:
        """What this LP is, for the progress log: kinematics alone, or the model with or without rest at N."""
        if self.n == 0:
            return "output kinematics alone (no model: a lower bound for every model)"
        if self.terminal:
            return "model, state at rest at the horizon's end"
        return "model, no terminal condition (covers commands of any length)"

    @classmethod
    def build(cls, plant: Plant | None, N: int, *, terminal: bool, accel: bool = False) -> "Layout":
        n = 0 if plant is None else plant.n
        ny = N + 1 if terminal else N
        nx = nu = 0 if plant is None else ny
        ns = ny + 1 if terminal else ny
        ox = 0
        ou = ox + nx * n
        oy = ou + nu
        ow = oy + ny
        os_ = ow + ny
        op = os_ + ns
        oq = op + nu
        oa = oq + nu
        na = (nu + 1 if terminal else nu) if (accel and plant is not None) else 0
        nvar = oa + na
        rows, cols, vals = [], [], []

        def add(r, c, v):
            r, c = np.broadcast_arrays(np.asarray(r), np.asarray(c))
            rows.append(r.ravel())
            cols.append(c.ravel())
            vals.append(np.broadcast_to(np.asarray(v, dtype=float), r.shape).ravel())

        r0 = 0
        ks = np.arange(ny)
        if plant is not None:
            Ad, Bd, Cd, Dd = plant.Ad, plant.Bd, plant.Cd, plant.Dd
            ia, ja = np.nonzero(Ad)
            ib, ic = np.flatnonzero(Bd), np.flatnonzero(Cd)
            kd = np.arange(nx - 1)[:, None]  # x_{k+1} - Ad x_k - Bd u_k = 0
            add(r0 + kd * n + np.arange(n), ox + (kd + 1) * n + np.arange(n), 1.0)
            add(r0 + kd * n + ia, ox + kd * n + ja, -Ad[ia, ja])
            add(r0 + kd * n + ib, ou + kd + 0 * ib, -Bd[ib])
            r0 += (nx - 1) * n
            if terminal:  # (Ad - I) x_N + Bd u_N = 0
                M = Ad - np.eye(n)
                im, jm = np.nonzero(M)
                add(r0 + im, ox + N * n + jm, M[im, jm])
                add(r0 + ib, ou + N + 0 * ib, Bd[ib])
                r0 += n
            add(r0 + ks, oy + ks, 1.0)  # y_k - Cd x_k - Dd u_k = 0
            add(r0 + ks[:, None], ox + ks[:, None] * n + ic, -Cd[ic])
            if Dd != 0.0:
                add(r0 + ks, ou + ks, -Dd)
            r0 += ny
        add(r0 + ks, ow + ks, 1.0)  # w_k - y_k + y_{k-1} = 0 (y_{-1} = 0)
        add(r0 + ks, oy + ks, -1.0)
        add(r0 + ks[1:], oy + ks[:-1], 1.0)
        r0 += ny
        add(r0 + ks, os_ + ks, 1.0)  # s_k - w_k + w_{k-1} = 0 (w_{-1} = 0)
        add(r0 + ks, ow + ks, -1.0)
        add(r0 + ks[1:], ow + ks[:-1], 1.0)
        r0 += ny
        if terminal:  # s_{N+1} = w_{N+1} - w_N with w_{N+1} = 0 (output held)
            add(r0, os_ + ny, 1.0)
            add(r0, ow + ny - 1, 1.0)
            r0 += 1
        if plant is not None:  # p_k - q_k - u_k + u_{k-1} = 0 (u_{-1} = 0)
            add(r0 + ks, op + ks, 1.0)
            add(r0 + ks, oq + ks, -1.0)
            add(r0 + ks, ou + ks, -1.0)
            add(r0 + ks[1:], ou + ks[:-1], 1.0)
            r0 += nu
        if na:  # a_k - (p_k - q_k) + (p_{k-1} - q_{k-1}) = 0; a_{N+1} + p_N - q_N = 0
            add(r0 + ks, oa + ks, 1.0)
            add(r0 + ks, op + ks, -1.0)
            add(r0 + ks, oq + ks, 1.0)
            add(r0 + ks[1:], op + ks[:-1], 1.0)
            add(r0 + ks[1:], oq + ks[:-1], -1.0)
            r0 += nu
            if terminal:
                add(r0, oa + nu, 1.0)
                add(r0, op + nu - 1, 1.0)
                add(r0, oq + nu - 1, -1.0)
                r0 += 1
        A = sp.csc_array((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(r0, nvar))
        return cls(N=N, n=n, terminal=terminal, nu=nu, ny=ny, ns=ns, ox=ox, ou=ou, oy=oy, ow=ow,
                   os=os_, op=op, nvar=nvar, A=A, oa=oa, na=na)

    def bounds(self, K: int, spec: Spec, factor: float, *, band: bool = True) -> np.ndarray:
        """(nvar, 2) bounds for settling index K, band and limits scaled by `factor`."""
        lb = np.full(self.nvar, -np.inf)
        ub = np.full(self.nvar, np.inf)
        lb[self.ox:self.ox + self.n] = ub[self.ox:self.ox + self.n] = 0.0  # x_0 = 0: at rest
        lb[self.ou:self.ou + self.nu] = -spec.u * factor
        ub[self.ou:self.ou + self.nu] = spec.u * factor
        if band:
            lb[self.oy + K:self.oy + self.ny] = spec.target - factor
            ub[self.oy + K:self.oy + self.ny] = spec.target + factor
        lb[self.ow:self.ow + self.ny] = -spec.w * factor
        ub[self.ow:self.ow + self.ny] = spec.w * factor
        lb[self.os:self.os + self.ns] = -spec.s * factor
        ub[self.os:self.os + self.ns] = spec.s * factor
        lb[self.op:self.oa] = 0.0
        ub[self.op:self.oa] = spec.du * factor
        lb[self.oa:self.oa + self.na] = -spec.d2u * factor
        ub[self.oa:self.oa + self.na] = spec.d2u * factor
        return np.column_stack([lb, ub])


@dataclass
class Solver:
    """Runs HiGHS through ``scipy.optimize.linprog`` and counts the solves."""

    @property
    def accel(self) -> bool:
        """Whether the layouts need the command-acceleration block."""
        return bool(np.isfinite(self.spec.d2u))

    spec: Spec
    time_limit_s: float
    margin: float
    n: int = 0
    seen: dict = field(default_factory=dict)
    progress: object = None  # callable(str) told about every solve, or None
    polish: bool = True      # the command's LP minimises total variation (else objective 0: any feasible point)

    def verdict(self, lp: Layout, K: int, *, relaxed: bool, kinematic: bool = False) -> Certificate:
        """Feasibility of settling at K (limits relaxed or tightened by the margin), memoised."""
        key = (lp.N, lp.n, lp.terminal, lp.na, int(K), relaxed)
        if key not in self.seen:
            self.seen[key] = self.solve(lp, K, relaxed=relaxed, kinematic=kinematic)[0]
        return self.seen[key]

    def solve(self, lp: Layout, K: int, *, relaxed: bool, kinematic: bool = False,
              objective: bool = False) -> tuple[Certificate, np.ndarray | None]:
        factor = 1.0 + self.margin if relaxed else 1.0 - self.margin
        c = np.zeros(lp.nvar)
        if objective:
            c[lp.op:lp.oa] = 1.0
        limits = f"limits {'relaxed' if relaxed else 'tightened'} by {self.margin:g}"
        res, method = self._linprog(c, lp.A, lp.bounds(K, self.spec, factor), None, None,
                                    f"K = {K}, horizon {lp.N} samples, {lp.describe()}, {limits}")
        cert = Certificate(settle_index=int(K), horizon_samples=lp.N, terminal=lp.terminal,
                           kinematic=kinematic, relaxed_by=self.margin if relaxed else 0.0, method=method,
                           status=int(res.status), message=str(res.message),
                           infeasible=res.status == INFEASIBLE)
        return cert, (None if cert.infeasible else np.asarray(res.x))

    def min_band(self, lp: Layout, K: int) -> float:
        """Smallest band half-width [epsilon] for settling at K (relaxed limits); feasible by construction.

        One band variable per banded sample, chained by equalities
        (b_k = b_{k+1}) rather than a single variable in every row: a dense
        column would fill the interior-point factorisation.
        """
        nb = lp.ny - K
        k = np.arange(nb)
        A_eq = sp.block_array([[lp.A, None],
                               [None, sp.eye_array(nb - 1, nb, format="csr") - sp.eye_array(nb - 1, nb, k=1)]],
                              format="csc")
        ycol = lp.oy + K + k
        bcol = lp.nvar + k
        A_ub = sp.csc_array((np.concatenate([np.ones(nb), -np.ones(nb), -np.ones(2 * nb)]),
                             (np.concatenate([k, nb + k, k, nb + k]), np.concatenate([ycol, ycol, bcol, bcol]))),
                            shape=(2 * nb, lp.nvar + nb))
        b_ub = np.concatenate([np.full(nb, self.spec.target), np.full(nb, -self.spec.target)])
        bounds = np.vstack([lp.bounds(K, self.spec, 1.0 + self.margin, band=False), np.tile([0.0, np.inf], (nb, 1))])
        c = np.zeros(lp.nvar + nb)
        c[lp.nvar] = 1.0
        res, _ = self._linprog(c, A_eq, bounds, A_ub, b_ub, f"the band needed at K = {K}")
        if res.status != OPTIMAL:
            raise OptimalSolverError(f"the band LP at K = {K} (feasible by construction: u = 0) returned "
                                     f"{res.message}; expected optimal")
        return float(res.x[lp.nvar])

    def _linprog(self, c, A_eq, bounds, A_ub, b_ub, what: str):
        b_eq = np.zeros(A_eq.shape[0])
        messages = []
        for method, presolve in SOLVERS:
            t0 = time.perf_counter()
            res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method,
                          options={"presolve": presolve, "time_limit": self.time_limit_s,
                                   "primal_feasibility_tolerance": TOLERANCE,
                                   "dual_feasibility_tolerance": TOLERANCE})
            self.n += 1
            if self.progress is not None:
                verdict = {OPTIMAL: "feasible", INFEASIBLE: "infeasible"}.get(res.status, f"status {res.status}")
                self.progress(f"LP {self.n}: {what}: {verdict} ({method}, {time.perf_counter() - t0:.1f} s)")
            if res.status in (OPTIMAL, INFEASIBLE):
                return res, method
            messages.append(f"{method} (presolve {'on' if presolve else 'off'}): status {res.status}, "
                            f"{res.message}")
        raise OptimalSolverError(f"HiGHS gave no verdict for {what}: " + "; ".join(messages)
                                 + "; expected optimal (0) or infeasible (2). A larger time_limit_s or a "
                                 "shorter horizon_s may help")
