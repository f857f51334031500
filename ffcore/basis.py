"""Basis functions of the reference: the corrective filter du = sum_i theta_i phi_i.

The paper ends by proposing "an FIR filter with adaptive coefficients to
generate the corrective input". This module defines the functions such a
filter is built from; :mod:`ffcore.basis_ilc` learns their coefficients theta
from trials and :mod:`ffcore.lms` adapts them sample by sample. Because theta
multiplies functions of the *reference* rather than a record of one move, a
filter learned on one move applies to another (another length, another
profile) without new trials.

Every function is evaluated on the trial grid from the learning reference y*
(the output the session asks for: G u* for the default reference "model", the
delayed y_des for "shifted") or from the feedforward command u*. Families
(:data:`ffcore.spec.BASIS_FAMILIES`):

``"derivatives"``
    The feedforward terms of a motion-control practitioner, each with its
    unit of theta:

    * ``position`` y* [1]: a gain error (the stage's DC gain is not the model's);
    * ``velocity`` [s]: a delay or viscous friction (lag proportional to speed);
    * ``acceleration`` [s^2], ``jerk`` [s^3], ``snap`` [s^4]: the mass, the
      servo's lag and the low-frequency terms of the inverse dynamics;
    * ``coulomb`` [m]: tanh(v*/band), the sign of the reference velocity
      (regularised over :data:`~ffcore.spec.COULOMB_BAND_M_S`), the Coulomb
      friction force's direction;
    * ``coulomb_<tau>`` [m]: the same through first-order low-passes of time
      constants :data:`~ffcore.spec.COULOMB_TIME_CONSTANTS_S`. A friction force
      acts on the carriage *inside* the position loop, so what it does to the
      position is the sign filtered by the loop's disturbance response (here a
      300 Hz path); a position command must reproduce that, and these
      low-passes span it without knowing it.

    Derivatives are central differences on the sampled y* (the record held
    constant beyond its ends, where the move is at rest):
    v = (y[k+1] - y[k-1]) / 2 dt, a = (y[k+1] - 2 y[k] + y[k-1]) / dt^2,
    j = (y[k+2] - 2 y[k+1] + 2 y[k-1] - y[k-2]) / 2 dt^3,
    s = (y[k+2] - 4 y[k+1] + 6 y[k] - 4 y[k-1] + y[k-2]) / dt^4,
    exact discrete LTI filters (they commute with the model, which the
    instrumental-variable estimator uses).
``"fir"``
    FIR taps on y*: ``fir[+j]`` is y*[k + j], j from ``preview`` down to
    ``preview - taps + 1`` (positive j: future samples, the preview a
    non-minimum-phase inverse needs). theta in [1].
``"command-fir"``
    FIR taps on the feedforward command u*: ``command-fir[+j]`` is u*[k + j].
    A delay or an advance of the stage is a shift of the whole command, which
    taps on a smooth y* cannot express (u* = G^-1 y* carries the inverse's
    lightly damped dynamics); taps on u* can. Needs an initial design.

``"modes"``
    The command that corrects the model's modes: for each pole pair of the
    model, D_i(s) = s^2 + 2 zeta_i w_i s + w_i^2, the functions
    ``mode_<f>kHz_w`` = (w_i^2 / D_i) u* and ``mode_<f>kHz_z`` = (2 w_i s / D_i) u*
    (zero-order hold, exact on the piecewise-constant u*). Why: a stage whose
    mode i has D_i + dD instead of D_i is G_p = G D_i / (D_i + dD), and the
    command that makes it follow G u* is, to first order in dD,
    u* + (dD / D_i) u*; dD = d(w_i^2) + 2 d(zeta_i w_i) s is spanned by these two
    functions, whatever the move. theta in [1]: d(w_i^2) / w_i^2 and
    d(zeta_i w_i) / w_i. Every pole pair of the model gets its two (no choice:
    :func:`model_modes`); needs an initial design, like ``command-fir``.

The functions of the derivatives family come first, then the modes, then the FIR
families (which the learning law may weigh): the order of :attr:`Basis.names`.

**Rest window** (``window``, :func:`rest_window`): the functions of y* come to
rest with the move. From the hold sample on, the derivatives and the Coulomb
terms are zero (the derivatives of a resting reference, the sign of a zero
velocity) and the position and the taps on y* are y*'s end value; between the
reference's rest and the hold each such column is blended to that rest value by
a raised cosine. Why: y* = G u* is at rest only to the design's residue (on the
paper's stage 0.03 um peak to peak after the move, the approximate causal
inverse's ringing through the model), which the snap stencil amplifies to
+-1 um and whose velocity flips the Coulomb sign; without the window
u* + Phi theta still moved 2 um per sample at the trial's end and the stage,
the command held on, left the band after the trial. The taps on u* need none
when u* itself rests (:func:`ffcore.trial_update.held_command`); the modes'
functions do (their lightly damped poles ring on after u* rests: the 11.46 kHz
pair for 4 ms), blended to their rest values (u*'s end for ``_w``, 0 for ``_z``).

Examples
--------
>>> import numpy as np
>>> y = np.r_[np.zeros(5), np.linspace(0, 1e-6, 11), np.full(5, 1e-6)]
>>> b = BasisSpec(families=("derivatives", "fir"), taps=3).build(y, 1e-5)
>>> b.names[:6], b.names[-3:]
(('position', 'velocity', 'acceleration', 'jerk', 'snap', 'coulomb'), ('fir[+1]', 'fir[+0]', 'fir[-1]'))
>>> round(float(b.column("velocity")[10]), 12)    # 1e-7 m per sample at 100 kHz [m/s]
0.01
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import FFCoreError
from .lazy import signal as sig
from .spec import (
    BASIS_DEFAULT,
    BASIS_FAMILIES,
    BASIS_TAPS,
    COULOMB_BAND_M_S,
    COULOMB_TIME_CONSTANTS_S,
)

__all__ = ["BasisError", "BasisSpec", "Basis", "DERIVATIVES", "coulomb_name", "tap_name", "mode_names", "shifted",
           "central_differences", "lowpass_coefficients", "rest_window", "model_modes", "mode_responses"]

#: the linear terms of the derivatives family, with the unit of their coefficient
DERIVATIVES = (("position", "1"), ("velocity", "s"), ("acceleration", "s^2"), ("jerk", "s^3"), ("snap", "s^4"))


class BasisError(FFCoreError, ValueError):
    """A basis cannot be built or learned on this trial: an unknown family, more taps than samples,
    functions that are zero or linearly dependent on the trial's data."""


def coulomb_name(tau_s: float | None) -> str:
    """``"coulomb"``, or ``"coulomb_<tau>ms"`` for the low-passed term of time constant `tau_s` [s]."""
    return "coulomb" if tau_s is None else f"coulomb_{tau_s * 1e3:g}ms"


def tap_name(family: str, lag: int) -> str:
    """``"fir[+1]"``: the tap on the sample `lag` samples ahead (negative: behind)."""
    return f"{family}[{lag:+d}]"


def mode_names(frequency_hz: float) -> tuple[str, str]:
    """``("mode_6.94kHz_w", "mode_6.94kHz_z")``: the two functions of the pole pair at `frequency_hz` [Hz]."""
    stem = f"mode_{frequency_hz / 1e3:.3g}kHz"
    return stem + "_w", stem + "_z"


def model_modes(poles) -> tuple[tuple[float, float], ...]:
    """(natural frequency [Hz], damping ratio) of every stable pole pair of continuous `poles` [rad/s].

    Real poles have no mode (their shift is a gain and lag that the derivative terms express).

    >>> [(round(f, 1), round(z, 4)) for f, z in model_modes([-1e3 + 1e4j, -1e3 - 1e4j, -5.0])]
    [(1599.5, 0.0995)]
    """
    p = np.asarray(poles, dtype=complex).ravel()
    out = []
    for z in sorted((z for z in p if z.imag > 0 and z.real < 0), key=abs):
        w = abs(z)
        out.append((float(w / (2 * math.pi)), float(-z.real / w)))
    return tuple(out)


def mode_responses(command: np.ndarray, dt: float, frequency_hz: float, damping: float) -> tuple[np.ndarray, ...]:
    """(w^2 / D) u and (2 w s / D) u, D = s^2 + 2 zeta w s + w^2, by zero-order hold [m] (the module docstring).

    Discretised in the time scale s' = s / w (the unit-frequency section at dt' = w dt), which keeps the
    coefficients of order one at any frequency.
    """
    return tuple(sig.lfilter(b, a, command) for b, a in _mode_sections(2.0 * math.pi * frequency_hz * dt, damping))


@functools.lru_cache(maxsize=256)
def _mode_sections(w_dt: float, damping: float) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """The ZOH (b, a) of 1 / D' and 2 s' / D', D' = s'^2 + 2 zeta s' + 1, at the step `w_dt` [1].

    Once per mode and sample period: a basis is built for every move, law and stage of a campaign on the same
    modes (``ffc reproduce`` asked 280 times for 10 of them; one ``cont2discrete`` costs milliseconds).
    """
    den = [1.0, 2.0 * damping, 1.0]
    out = []
    for num in ([1.0], [2.0, 0.0]):
        b, a, _ = sig.cont2discrete((num, den), w_dt, method="zoh")
        b, a = np.ravel(b), np.asarray(a)
        b.flags.writeable = a.flags.writeable = False   # shared by every caller
        out.append((b, a))
    return tuple(out)


def shifted(x: np.ndarray, lag: int) -> np.ndarray:
    """x[k + lag] for every k, the record held at its first and last value beyond its ends."""
    n = x.size
    return x[np.clip(np.arange(n) + lag, 0, n - 1)]


def central_differences(y: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """Velocity, acceleration, jerk and snap of the sampled `y` [m/s^k] (the module docstring's stencils).

    Evaluated in the order the native controller evaluates them (``ilc_basis.c``), so the two agree
    to the last bit.
    """
    c = {j: shifted(y, j) for j in (-2, -1, 0, 1, 2)}
    dt2 = dt * dt
    return {
        "velocity": (c[1] - c[-1]) / (2.0 * dt),
        "acceleration": (c[1] - 2.0 * c[0] + c[-1]) / dt2,
        "jerk": (c[2] - 2.0 * c[1] + 2.0 * c[-1] - c[-2]) / (2.0 * dt2 * dt),
        "snap": (c[2] - 4.0 * c[1] + 6.0 * c[0] - 4.0 * c[-1] + c[-2]) / (dt2 * dt2),
    }


def lowpass_coefficients(tau_s: float, dt: float) -> tuple[float, float]:
    """(b0, a) of y[k] = b0 x[k] + a y[k-1], the first-order low-pass of time constant `tau_s` (unit DC gain)."""
    a = math.exp(-dt / tau_s)
    return 1.0 - a, a


def rest_window(samples: int, *, rest: int, hold: int) -> np.ndarray:
    """1 before `rest`, a raised cosine from `rest` down to 0 at `hold`, 0 from `hold` on (the module docstring).

    w[k] = (1 + cos(pi (k - rest + 1/2) / (hold - rest))) / 2 for rest <= k < hold.

    >>> rest_window(6, rest=2, hold=4).round(3).tolist()
    [1.0, 1.0, 0.854, 0.146, 0.0, 0.0]
    """
    if not 0 <= rest <= hold <= samples:
        raise BasisError(f"the rest window needs 0 <= rest <= hold <= samples; got rest {rest}, hold {hold}, "
                         f"samples {samples}")
    w = np.ones(samples)
    m = hold - rest
    if m:
        w[rest:hold] = 0.5 * (1.0 + np.cos(np.pi * (np.arange(m) + 0.5) / m))
    w[hold:] = 0.0
    return w


def _rest_value(name: str, reference: np.ndarray, command: np.ndarray | None = None) -> float:
    """What a function is once the move rests: y*'s end for position and its taps, u*'s for a mode's ``_w``,
    else 0."""
    if name.startswith("mode_"):
        return float(command[-1]) if name.endswith("_w") else 0.0
    return float(reference[-1]) if name == "position" or name.startswith("fir[") else 0.0


def _windowed(cols: list, names, kinds, window: np.ndarray | None, reference: np.ndarray,
              command: np.ndarray | None = None) -> list:
    if window is None:
        return cols
    return [c if kind == "command" else window * c + (1.0 - window) * _rest_value(name, reference, command)
            for c, name, kind in zip(cols, names, kinds)]


@dataclass(frozen=True)
class BasisSpec:
    """Which functions make up the basis (keyword options).

    Attributes
    ----------
    families : tuple of str
        Some of :data:`ffcore.spec.BASIS_FAMILIES`, each at most once (the
        functions come in the canonical order whatever the order given).
    taps : int
        Taps of each FIR family, >= 1.
    preview : int or None
        Taps on future samples of each FIR family, 0 <= preview < taps
        (None: (taps - 1) // 2, centred; set to that number on construction).
    coulomb_band_m_s : float
        Velocity band of the Coulomb terms' tanh [m/s], > 0.
    coulomb_time_constants_s : tuple of float
        Time constants of the low-passed Coulomb terms [s], each > 0.
    modes : tuple of (float, float)
        The model's pole pairs as (natural frequency [Hz], damping ratio) for the ``"modes"`` family
        (:meth:`for_model` fills them from the model; empty without that family).
    """

    families: tuple[str, ...] = BASIS_DEFAULT
    taps: int = BASIS_TAPS
    preview: int | None = None
    coulomb_band_m_s: float = COULOMB_BAND_M_S
    coulomb_time_constants_s: tuple[float, ...] = COULOMB_TIME_CONSTANTS_S
    modes: tuple[tuple[float, float], ...] = ()

    def __post_init__(self):
        fams = tuple(self.families) if not isinstance(self.families, str) else (self.families,)
        if not fams:
            raise BasisError(f"the basis needs at least one family; expected some of {BASIS_FAMILIES}")
        for f in fams:
            if f not in BASIS_FAMILIES:
                raise BasisError(f"basis family {f!r} is unknown; expected some of {BASIS_FAMILIES}")
        if len(set(fams)) != len(fams):
            raise BasisError(f"basis families {fams} name a family twice")
        object.__setattr__(self, "families", tuple(f for f in BASIS_FAMILIES if f in fams))
        if isinstance(self.taps, bool) or not isinstance(self.taps, (int, np.integer)) or self.taps < 1:
            raise BasisError(f"taps must be an integer >= 1, got {self.taps!r}")
        object.__setattr__(self, "taps", int(self.taps))
        if self.preview is None:
            object.__setattr__(self, "preview", (self.taps - 1) // 2)
        if isinstance(self.preview, bool) or not isinstance(self.preview, (int, np.integer)) \
                or not 0 <= self.preview < self.taps:
            raise BasisError(f"preview must be an integer in 0..{self.taps - 1} (taps - 1), got {self.preview!r}")
        object.__setattr__(self, "preview", int(self.preview))
        if not (self.coulomb_band_m_s > 0 and math.isfinite(self.coulomb_band_m_s)):
            raise BasisError(f"coulomb_band_m_s must be a positive finite velocity [m/s], got {self.coulomb_band_m_s!r}")
        taus = tuple(float(t) for t in self.coulomb_time_constants_s)
        if any(not (t > 0 and math.isfinite(t)) for t in taus):
            raise BasisError(f"coulomb_time_constants_s must be positive finite times [s], got {taus!r}")
        object.__setattr__(self, "coulomb_time_constants_s", taus)
        try:
            modes = tuple((float(f), float(z)) for f, z in self.modes)
        except (TypeError, ValueError):
            raise BasisError(f"modes must be (frequency [Hz], damping ratio) pairs, got {self.modes!r}") from None
        if any(not (f > 0 and math.isfinite(f) and 0 < z < 1) for f, z in modes):
            raise BasisError(f"modes must be positive finite frequencies [Hz] with damping ratios in (0, 1), "
                             f"got {modes!r}")
        if modes and "modes" not in fams:
            raise BasisError(f"modes {modes!r} are given but the basis has no 'modes' family ({fams})")
        object.__setattr__(self, "modes", modes)

    def for_model(self, poles) -> "BasisSpec":
        """This basis with the ``"modes"`` family's pole pairs taken from continuous `poles` [rad/s]
        (:func:`model_modes`); unchanged without that family or with modes already given."""
        if "modes" not in self.families or self.modes:
            return self
        return replace(self, modes=model_modes(poles))

    @classmethod
    def parse(cls, text: str, **options) -> "BasisSpec":
        """From comma-separated family names (``"derivatives,fir"``), the FMU's ``basis`` parameter."""
        fams = tuple(f.strip() for f in str(text).split(",") if f.strip())
        return cls(families=fams, **options)

    @property
    def text(self) -> str:
        """The families, comma-separated (the inverse of :meth:`parse`)."""
        return ",".join(self.families)

    @property
    def lead(self) -> int:
        """The preview (taps on future samples)."""
        return self.preview

    @property
    def lags(self) -> tuple[int, ...]:
        """The FIR taps' lags, preview first: (lead, lead - 1, ..., lead - taps + 1)."""
        return tuple(range(self.lead, self.lead - self.taps, -1))

    @property
    def names(self) -> tuple[str, ...]:
        """The functions, in the order of :attr:`Basis.names`."""
        out: list[str] = []
        if "derivatives" in self.families:
            out += [n for n, _ in DERIVATIVES]
            out += [coulomb_name(None)] + [coulomb_name(t) for t in self.coulomb_time_constants_s]
        if "modes" in self.families:
            out += [n for f, _ in self.modes for n in mode_names(f)]
        for fam in ("fir", "command-fir"):
            if fam in self.families:
                out += [tap_name(fam, j) for j in self.lags]
        return tuple(out)

    def to_json(self) -> dict:
        return {"families": list(self.families), "taps": self.taps, "preview": self.lead,
                "coulomb_band_m_s": self.coulomb_band_m_s,
                "coulomb_time_constants_s": list(self.coulomb_time_constants_s),
                **({"modes": [list(m) for m in self.modes]} if self.modes else {})}

    @classmethod
    def from_json(cls, d: dict) -> "BasisSpec":
        try:
            return cls(families=tuple(d["families"]), taps=int(d["taps"]), preview=int(d["preview"]),
                       coulomb_band_m_s=float(d["coulomb_band_m_s"]),
                       coulomb_time_constants_s=tuple(float(t) for t in d["coulomb_time_constants_s"]),
                       modes=tuple((float(f), float(z)) for f, z in d.get("modes", ())))
        except (KeyError, TypeError, ValueError) as exc:
            raise BasisError(f"basis specification {d!r} is malformed: {exc}") from None

    def build(self, reference, dt: float, *, command=None, window=None) -> "Basis":
        """The functions on the trial grid of `reference` (y* [m], sample period `dt` [s]).

        Parameters
        ----------
        reference : ndarray
            y* on the trial grid [m].
        dt : float
            Sample period [s].
        command : ndarray, optional
            u* on the same grid [m]; needed by ``"command-fir"``.
        window : ndarray, optional
            The rest window (:func:`rest_window`) on the same grid; None: the functions as they are.

        Raises
        ------
        BasisError
            A record that is not finite or 1-D, more taps than samples, no
            command for ``"command-fir"``.
        """
        r = _record("reference", reference)
        if not (dt > 0 and math.isfinite(dt)):
            raise BasisError(f"dt must be a positive finite sample period [s], got {dt!r}")
        n = r.size
        if any(f != "derivatives" for f in self.families) and self.taps > n:
            raise BasisError(f"taps = {self.taps} is more than the {n} samples of the trial; at most {n}")
        u = None
        if "modes" in self.families and not self.modes:
            raise BasisError("the modes family needs the model's pole pairs: BasisSpec.for_model(poles)")
        if "command-fir" in self.families or "modes" in self.families:
            if command is None:
                fam = "command-fir" if "command-fir" in self.families else "modes"
                raise BasisError(f"the {fam} family needs the feedforward command u* (an initial design)")
            u = _record("command", command)
            if u.shape != r.shape:
                raise BasisError(f"command has {u.size} samples and the reference {n}; expected equal lengths")
        cols: list[np.ndarray] = []
        kinds: list[str] = []
        if "derivatives" in self.families:
            d = central_differences(r, dt)
            cols += [r, d["velocity"], d["acceleration"], d["jerk"], d["snap"]]
            kinds += ["reference"] * 5
            sign = np.tanh(d["velocity"] / self.coulomb_band_m_s)
            cols.append(sign)
            for tau in self.coulomb_time_constants_s:
                b0, a = lowpass_coefficients(tau, dt)
                cols.append(sig.lfilter([b0], [1.0, -a], sign))
            kinds += ["nonlinear"] * (1 + len(self.coulomb_time_constants_s))
        if "modes" in self.families:
            for f, z in self.modes:
                cols += list(mode_responses(u, dt, f, z))
                kinds += ["mode", "mode"]
        for fam, x, kind in (("fir", r, "reference"), ("command-fir", u, "command")):
            if fam in self.families:
                cols += [shifted(x, j) for j in self.lags]
                kinds += [kind] * self.taps
        names = self.names
        if window is not None:
            window = _record("window", window)
            if window.shape != r.shape or np.any((window < 0) | (window > 1)):
                raise BasisError(f"window must be {n} values in [0, 1], got shape {window.shape}")
        cols = _windowed(cols, names, kinds, window, r, u)
        penalised = np.array([n_.startswith(("fir[", "command-fir[")) for n_ in names])
        return Basis(spec=self, names=names, matrix=np.column_stack(cols), kinds=tuple(kinds),
                     penalised=penalised, dt=float(dt), window=window, reference_end=float(r[-1]))


def _record(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1 or a.size < 1:
        raise BasisError(f"{name} must be a 1-D record of at least one sample, got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise BasisError(f"{name} has a non-finite value {float(a[bad[0]])!r} at sample {int(bad[0])}")
    return a


@dataclass(frozen=True, eq=False)
class Basis:
    """The basis functions on one trial grid (:meth:`BasisSpec.build`).

    Attributes
    ----------
    spec : BasisSpec
    names : tuple of str
    matrix : ndarray, shape (N, p)
        Phi: column i is phi_i on the trial grid; du = Phi theta [m].
    kinds : tuple of str
        Per function: ``"reference"`` (a linear filter of y*), ``"command"``
        (a linear filter of u*, the taps), ``"mode"`` (a linear filter of u*,
        windowed to rest) or ``"nonlinear"`` (the Coulomb terms).
    penalised : ndarray of bool
        The FIR families' functions (the ones the learning law's weight acts on).
    dt : float
        Sample period [s].
    window : ndarray or None
        The rest window the functions of y* were blended with (None: none).
    reference_end : float
        y*'s last sample [m] (the rest value of position and the taps on y*).
    """

    spec: BasisSpec
    names: tuple[str, ...]
    matrix: np.ndarray = field(repr=False)
    kinds: tuple[str, ...]
    penalised: np.ndarray = field(repr=False)
    dt: float
    window: np.ndarray | None = field(default=None, repr=False)
    reference_end: float = 0.0

    @property
    def size(self) -> int:
        """Number of functions p."""
        return len(self.names)

    @property
    def samples(self) -> int:
        return self.matrix.shape[0]

    def column(self, name: str) -> np.ndarray:
        """phi_name on the trial grid."""
        try:
            return self.matrix[:, self.names.index(name)]
        except ValueError:
            raise BasisError(f"basis function {name!r} is not in this basis; it has {self.names}") from None

    def correction(self, theta) -> np.ndarray:
        """du = Phi theta [m] (theta in the functions' units)."""
        th = np.asarray(theta, dtype=float)
        if th.shape != (self.size,):
            raise BasisError(f"theta has shape {th.shape}; expected ({self.size},) for the functions {self.names}")
        return self.matrix @ th

    def filtered(self, model_filter) -> np.ndarray:
        """Z = G Phi: the model's response to each function [m] (N, p); O(N p)."""
        return np.column_stack([model_filter.apply_causal(self.matrix[:, i]) for i in range(self.size)])

    def measured_response(self, output, model_filter, filtered: np.ndarray) -> np.ndarray:
        """X: the plant's response to each function, estimated from a trial's measured output y [m].

        LTI functions commute with the plant and the model: for a function of y*,
        G phi(y) = G phi(G_p u) = G_p phi(G u), and G u is y* up to the model
        output of the learned correction, so X_i = G phi_i(y) estimates G_p phi_i(y*)
        from the data (the model only as a commuting filter); for a function of
        u*, X_i = phi_i(y) estimates G_p phi_i(u*). The nonlinear Coulomb terms
        have no such identity: their column is the model's (`filtered`).
        """
        y = _record("output", output)
        if y.size != self.samples:
            raise BasisError(f"output has {y.size} samples; expected {self.samples}")
        spec = self.spec
        X = np.array(filtered, dtype=float, copy=True)
        cols: dict[str, np.ndarray] = {}
        if "derivatives" in spec.families:
            cols["position"] = y
            cols.update(central_differences(y, self.dt))
        for j in spec.lags:
            cols[tap_name("fir", j)] = shifted(y, j)
            cols[tap_name("command-fir", j)] = cols[tap_name("fir", j)]
        w = self.window
        for i, (name, kind) in enumerate(zip(self.names, self.kinds)):
            if kind == "reference":
                c = cols[name] if w is None else w * cols[name] + (1.0 - w) * _rest_value(name, y)
                X[:, i] = model_filter.apply_causal(c)
            elif kind == "command":
                X[:, i] = cols[name]
        return X
