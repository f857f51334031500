"""The plant engine in pure Python: the fallback without a C compiler, and the test oracle.

Every function does what its namesake in ``plant_engine.c`` does, operation by
operation and in the same order, in IEEE double arithmetic: products are rounded
before they are added (Python evaluates one float operation at a time, so nothing
is fused), sums over the modes run from the first mode on, complex arithmetic is
written out in real and imaginary parts, and exp, cos, sin and tanh are the
platform's libm through :mod:`math`. (Python complex numbers are not used: CPython's
own complex product may be compiled with fused multiply-adds.) The per-step state is
kept in Python lists, which for the stage's ten modes is faster than numpy's small
arrays. The
two backends therefore give the same doubles; ``tests/test_engine.py`` checks it bit
for bit. (The plant before the engine used numpy's complex ufuncs, BLAS dot
products and scipy's expm, whose rounding depends on the CPU's SIMD and BLAS kernels.)
"""

from __future__ import annotations

import math

import numpy as np

from ..friction import FRICTION_LAW
from .common import NONFINITE, OK, OUTPUT, TICKS, check_range

__all__ = ["OracleModel", "OracleState", "re_dot", "expm3", "measure"]


def re_dot(xr, xi, yr, yi) -> float:
    """Re(sum x_i y_i) over sequences of floats, the sum taken from the first mode on (C: ``re_dot``)."""
    terms = zip(xr, xi, yr, yi)
    first = next(terms, None)
    if first is None:
        return 0.0
    a, b, x, y = first
    acc = a * x - b * y
    for a, b, x, y in terms:
        acc = acc + (a * x - b * y)
    return acc


def expm3(a: list[list[float]]) -> list[list[float]]:
    """exp(a) of a 3x3 matrix: scaling and squaring with a Taylor series, entrywise converged (C: ``expm3``)."""
    def norm1(m):
        best = 0.0
        for j in range(3):
            s = 0.0
            for i in range(3):
                s = s + abs(m[i][j])
            if s > best:
                best = s
        return best

    def matmul(x, y):
        out = [[0.0] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s = s + x[i][k] * y[k][j]
                out[i][j] = s
        return out

    norm, scale, squarings = norm1(a), 1.0, 0
    while norm * scale > 0.5:
        scale = scale * 0.5
        squarings += 1
    scaled = [[a[i][j] * scale for j in range(3)] for i in range(3)]
    term = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    total = [row[:] for row in term]
    for k in range(1, 41):
        term = matmul(term, scaled)
        done = True
        for i in range(3):
            for j in range(3):
                term[i][j] = term[i][j] / float(k)
                total[i][j] = total[i][j] + term[i][j]
                done = done and abs(term[i][j]) <= 1e-18 * abs(total[i][j])
        if done:
            break
    for _ in range(squarings):
        total = matmul(total, total)
    return total


def _cdiv(ar, ai, br, bi):
    """Smith's complex division a / b, elementwise (C: ``cdiv``); IEEE results for b = 0."""
    with np.errstate(all="ignore"):
        rat1 = bi / br
        scl1 = 1.0 / (br + bi * rat1)
        rat2 = br / bi
        scl2 = 1.0 / (bi + br * rat2)
        first = np.abs(br) >= np.abs(bi)
        qr = np.where(first, (ar + ai * rat1) * scl1, (ar * rat2 + ai) * scl2)
        qi = np.where(first, (ai - ar * rat1) * scl1, (ai * rat2 - ar) * scl2)
    return qr, qi


class OracleModel:
    """The modal data and parameters plus what is derived from them (C: ``plant_model_init``).

    Parameters
    ----------
    lam, b, c : array of complex
        Modal poles [1/s], input and output vectors.
    d : float
        Feedthrough.
    params : PlantParams
    """

    def __init__(self, lam, b, c, d: float, params):
        lam, b, c = (np.asarray(x, dtype=complex) for x in (lam, b, c))
        self.n = lam.size
        self.lam_re, self.lam_im = lam.real.tolist(), lam.imag.tolist()
        self.b_re, self.b_im = b.real.tolist(), b.imag.tolist()
        self.c_re, self.c_im = c.real.tolist(), c.imag.tolist()
        self.cl_re = [cr * lr - ci * li for cr, ci, lr, li in zip(self.c_re, self.c_im, self.lam_re, self.lam_im)]
        self.cl_im = [cr * li + ci * lr for cr, ci, lr, li in zip(self.c_re, self.c_im, self.lam_re, self.lam_im)]
        self.d = float(d)
        self.cb = re_dot(self.c_re, self.c_im, self.b_re, self.b_im)
        self.params = p = params
        wn = 2 * math.pi * p.servo_bandwidth_hz
        self.mass_kg = p.servo_stiffness_n_m / (wn * wn)
        self.af = ((0.0, 1.0), (-(wn * wn), (-2.0 * p.servo_damping) * wn))
        self.bf = (0.0, -1.0 / self.mass_kg)
        self.force, self.slope, self.friction = FRICTION_LAW.bind(p)
        self.quantum = p.substep_s / float(TICKS)
        self.delay_ticks = round(p.input_delay_s / self.quantum)
        self._steps: dict[int, tuple] = {}

    @property
    def courant(self) -> float:
        """substep_s * slope / mass (C: ``plant_courant``); the explicit force hold needs <= 1."""
        return self.slope * self.params.substep_s / self.mass_kg

    def step(self, ticks: int) -> tuple:
        """Exact transition over `ticks` quanta: (e_re, e_im, g_re, g_im, phi, gam) (C: ``step_compute``)."""
        hit = self._steps.get(ticks)
        if hit is not None:
            return hit
        tau = float(ticks) * self.quantum
        lr, li, br, bi = (np.array(x) for x in (self.lam_re, self.lam_im, self.b_re, self.b_im))
        ex = np.array([math.exp(v * tau) for v in self.lam_re])
        e_re = ex * np.array([math.cos(v * tau) for v in self.lam_im])
        e_im = ex * np.array([math.sin(v * tau) for v in self.lam_im])
        qr, qi = _cdiv(e_re - 1.0, e_im, lr, li)
        g_re, g_im = (qr * br - qi * bi).tolist(), (qr * bi + qi * br).tolist()
        e_re, e_im = e_re.tolist(), e_im.tolist()
        if self.friction:
            af, bf = self.af, self.bf
            a = [[af[0][0] * tau, af[0][1] * tau, bf[0] * tau], [af[1][0] * tau, af[1][1] * tau, bf[1] * tau],
                 [0.0, 0.0, 0.0]]
            e = expm3(a)
            phi, gam = (e[0][0], e[0][1], e[1][0], e[1][1]), (e[0][2], e[1][2])
        else:
            phi, gam = (0.0, 0.0, 0.0, 0.0), (0.0, 0.0)
        hit = (e_re, e_im, g_re, g_im, phi, gam)
        if len(self._steps) < 4096:
            self._steps[ticks] = hit
        return hit

    def new_state(self) -> "OracleState":
        return OracleState(self)

    def run(self, u: np.ndarray, d: int, noise: np.ndarray | None):
        """A whole record from rest (C: ``plant_run``): (code, y, v, ym, n at the end)."""
        st = OracleState(self)
        y, v, ym = np.empty(u.size), np.empty(u.size), np.empty(u.size)
        std, q = self.params.noise_std_m, self.params.quantization_m
        code = OK
        for k in range(u.size):
            y[k], v[k] = st.position(), st.velocity()
            ym[k] = measure(y[k], 0.0 if noise is None else noise[k], std, q)
            code = st.advance(float(u[k]), d)
            if code != OK:
                break
        return code, y, v, ym, st.n


def measure(y: float, noise_m: float, std: float, q: float) -> float:
    """Encoder reading of true position y with noise sample `noise_m` [m], then quantization (C: ``plant_measure``)."""
    if std > 0:
        y = y + noise_m
    if q > 0:
        y = q * float(np.round(y / q))
    return y


class OracleState:
    """The plant's state, stepped as ``plant_advance`` steps it."""

    def __init__(self, model: OracleModel):
        self.m = model
        self.reset()

    def reset(self) -> None:
        self.n = 0
        self.j = 0
        self.z_re = [0.0] * self.m.n
        self.z_im = [0.0] * self.m.n
        self.xf = (0.0, 0.0)
        self.u_now = 0.0
        self.force = 0.0
        self.last_u: float | None = None
        self.update_due = True
        self.pending: list[tuple[int, float]] = []
        self._out: tuple[float, float] | None = None  # the outputs, once computed for this state

    def position(self) -> float:
        m = self.m
        return (re_dot(m.c_re, m.c_im, self.z_re, self.z_im) + m.d * self.u_now) + self.xf[0]

    def velocity(self) -> float:
        return self._lin_rate(self.u_now) + self.xf[1]

    def _lin_rate(self, u: float) -> float:
        m = self.m
        return re_dot(m.cl_re, m.cl_im, self.z_re, self.z_im) + m.cb * u

    def advance(self, u: float, d: int) -> int:
        """Hold `u` for `d` quanta; returns the C engine's code (OK, NONFINITE, RANGE)."""
        m = self.m
        code = check_range(self.n, d, m.delay_ticks)
        if code != OK:
            return code
        if self.last_u is None or u != self.last_u:
            if m.delay_ticks > 0:
                self.pending.append((self.n + m.delay_ticks, u))
            else:
                self.u_now = u
            self.last_u = u
        n_end = self.n + d
        friction = m.friction
        while True:
            while self.pending and self.pending[0][0] <= self.n:
                self.u_now = self.pending.pop(0)[1]
            if friction and self.update_due:
                # at a grid instant, with the input in force just after it
                self.force = m.force(self._lin_rate(self.u_now) + self.xf[1])
                self.update_due = False
            n_next, grid = n_end, 0
            if friction:
                grid = (self.j + 1) * TICKS
                if not n_end < grid:
                    n_next = grid
            if self.pending and self.pending[0][0] < n_next:
                n_next = self.pending[0][0]
            e_re, e_im, g_re, g_im, phi, gam = m.step(n_next - self.n)
            zr, zi, un = self.z_re, self.z_im, self.u_now
            self.z_re = [(a * x - b * y) + g * un for a, b, g, x, y in zip(e_re, e_im, g_re, zr, zi)]
            self.z_im = [(a * y + b * x) + g * un for a, b, g, x, y in zip(e_re, e_im, g_im, zr, zi)]
            if friction:
                x0, x1 = self.xf
                f = self.force
                self.xf = ((phi[0] * x0 + phi[1] * x1) + gam[0] * f, (phi[2] * x0 + phi[3] * x1) + gam[1] * f)
            self.n = n_next
            if friction and n_next == grid:
                self.j += 1
                self.update_due = True
            if self.n >= n_end:
                break
        self._out = None
        finite = (math.isfinite(self.xf[0]) and math.isfinite(self.xf[1]) and all(map(math.isfinite, self.z_re))
                  and all(map(math.isfinite, self.z_im)))
        return OK if finite else NONFINITE

    def step(self, u: float, d: int) -> int:
        """``plant_step``: :meth:`advance`, then the outputs; OUTPUT where the step succeeded but one is not
        finite."""
        code = self.advance(u, d)
        y, v = self.outputs()
        if code == OK and not (math.isfinite(y) and math.isfinite(v)):
            code = OUTPUT
        return code

    def outputs(self) -> tuple[float, float]:
        out = self._out
        if out is None:
            out = self._out = (self.position(), self.velocity())
        return out

    def snapshot(self) -> dict:
        return {"n": self.n, "j": self.j, "z_re": list(self.z_re), "z_im": list(self.z_im),
                "xf": list(self.xf), "u_now": self.u_now, "pending": [list(x) for x in self.pending],
                "force": self.force, "last_u": self.last_u, "update_due": self.update_due}

    def restore(self, snap: dict) -> int:
        self.n, self.j = int(snap["n"]), int(snap["j"])
        self.z_re = np.array(snap["z_re"], dtype=float).reshape(self.m.n).tolist()
        self.z_im = np.array(snap["z_im"], dtype=float).reshape(self.m.n).tolist()
        self.xf = (float(snap["xf"][0]), float(snap["xf"][1]))
        self.u_now = float(snap["u_now"])
        self.pending = [(int(a), float(b)) for a, b in snap["pending"]]
        self.force = float(snap["force"])
        self.last_u = None if snap["last_u"] is None else float(snap["last_u"])
        self.update_due = bool(snap["update_due"])
        self._out = None
        return OK

