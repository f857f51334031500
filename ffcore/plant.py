"""The built-in "physical" stage: the identified model plus friction and mismatch.

The paper's hardware lags its model near the end of the move, where the
velocity is small, and the paper blames Coulomb friction (Section II-E). This
plant stands in for that hardware:

    y(t) = G_p u(t - tau)  +  x_f(t)
    m x_f'' + c x_f' + k x_f = -F_fric(v),    v = y'

* **G_p** is the identified model with mismatch: the 6.9 kHz pole pair moved
  by ``mode_frequency_shift`` (relative) and its damping scaled by
  ``mode_damping_scale``, the gain corrected so that the DC gain is the
  model's times ``1 + dc_gain_error``, and an input delay ``input_delay_s``.
* **Where friction enters, and why.** The identified G is the closed loop from
  position command to encoder position; friction is a force on the moving
  mass inside that loop. The servo loop rejects it through its process
  sensitivity, modelled here as a mass ``m`` under the loop's stiffness ``k``
  and damping ``c`` (``servo_stiffness_n_m``, ``servo_bandwidth_hz``,
  ``servo_damping``; m = k / w_n^2). At low velocity the friction force is a
  sizeable fraction of the net force, so the stage lags by about F_c / k and
  can stick short of the target: Fig. 11's lag near 490 um.
* **Friction law**: F = (F_c + F_s exp(-(v / v_s)^2)) tanh(v / v_c) + b v:
  Coulomb ``coulomb_n``; stiction as a static excess ``stribeck_n`` at zero
  velocity decaying over ``stribeck_velocity_m_s`` (breakaway F_c + F_s);
  viscous ``viscous_n_s_m``; the sign regularised over ``stick_velocity_m_s``,
  inside which friction acts as a stiff damper that all but stops the stage.
  Not a hard (Karnopp) stick state: the identified model has relative degree
  one, its velocity jumps at every sample, and holding the stage exactly at
  rest would inject velocity impulses into the friction path.
* **Measurement**: encoder quantization ``quantization_m`` and seeded white
  noise ``noise_std_m`` (both off by default; the noise of trial t is drawn
  from ``numpy.random.default_rng([noise_seed, t])``, deterministic).

Integration: the linear part is advanced exactly (complex modal coordinates,
exp(lambda tau) for any step tau); the friction path is advanced exactly with
the friction force held over fixed sub-steps of ``substep_s`` on an absolute
time grid (t = j * substep_s). The clock is an integer count of quanta
(substep_s / 2^30, about 1 fs), so a caller may split time arbitrarily (a
co-simulation master's steps) and the result does not change, for the same
input signal, however long the run (no round-off drift of the time).

The stepping is :mod:`ffcore.engine`: one C source (compiled on this machine at
first use and cached; the native FMU compiles the same file) with a pure-Python
twin that gives the same doubles, used where no C compiler is present
(``FFCORE_ENGINE`` chooses; docs/plant.md). :meth:`PhysicalPlant.simulate` runs a
whole record in one call, :meth:`PlantState.advance` one step of any length.

Units: SI throughout (m, s, N, kg).
"""


from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from .engine.binding import CompiledModel
from .engine.build import load_engine
from .engine.common import OUTPUT, TICKS, check_range, raise_for
from .engine.oracle import OracleModel
from .errors import ModelError, SimulationError
from .model import ContinuousModel
from .spec import PLANT_MEASUREMENT_PARAMETERS, PLANT_PARAMETERS

__all__ = ["PlantParams", "PARAM_INFO", "HARDWARE_LIKE", "LINEAR", "PhysicalPlant", "PlantState", "ModalForm",
           "PlantRecord", "ENGINES"]

#: the plant's backends: the compiled engine and its pure-Python twin (same numbers)
ENGINES = ("c", "python")

#: unit and description of every parameter (the table lives in :mod:`ffcore.spec`)
PARAM_INFO = PLANT_PARAMETERS


@dataclass(frozen=True)
class PlantParams:
    """Parameters of :class:`PhysicalPlant` (SI units).

    Attributes
    ----------
    coulomb_n : float
        Coulomb friction force F_c [N], >= 0.
    stribeck_n : float
        Extra static friction at zero velocity F_s [N], >= 0 (breakaway F_c + F_s).
    stribeck_velocity_m_s : float
        Stribeck velocity v_s [m/s], > 0.
    viscous_n_s_m : float
        Viscous coefficient b [N s/m], >= 0.
    stick_velocity_m_s : float
        Velocity band of the regularised sign v_c [m/s], > 0.
    servo_stiffness_n_m : float
        Position-loop stiffness k seen by a force on the stage [N/m], > 0.
    servo_bandwidth_hz : float
        Natural frequency of the force-to-position path [Hz], > 0.
    servo_damping : float
        Damping ratio of that path, > 0.
    mode_frequency_shift : float
        Relative shift of the 6.9 kHz mode's natural frequency (0.02 = +2 %), > -1.
    mode_damping_scale : float
        Factor on that mode's damping ratio, > 0.
    dc_gain_error : float
        Relative DC gain error (0.001 = +0.1 %), > -1.
    input_delay_s : float
        Input delay [s], >= 0.
    quantization_m : float
        Encoder resolution [m], 0 = off.
    noise_std_m : float
        Measurement noise standard deviation [m], 0 = off.
    noise_seed : int
        Seed of the measurement noise.
    substep_s : float
        Friction sub-step [s], > 0.
    """

    coulomb_n: float = 0.0
    stribeck_n: float = 0.0
    stribeck_velocity_m_s: float = 2e-3
    viscous_n_s_m: float = 0.0
    stick_velocity_m_s: float = 1e-4
    servo_stiffness_n_m: float = 2.0e6
    servo_bandwidth_hz: float = 300.0
    servo_damping: float = 0.7
    mode_frequency_shift: float = 0.0
    mode_damping_scale: float = 1.0
    dc_gain_error: float = 0.0
    input_delay_s: float = 0.0
    quantization_m: float = 0.0
    noise_std_m: float = 0.0
    noise_seed: int = 0
    substep_s: float = 1.25e-6

    def __post_init__(self):
        bounds = (("coulomb_n", ">= 0"), ("stribeck_n", ">= 0"), ("stribeck_velocity_m_s", "> 0"),
                  ("viscous_n_s_m", ">= 0"), ("stick_velocity_m_s", "> 0"), ("servo_stiffness_n_m", "> 0"),
                  ("servo_bandwidth_hz", "> 0"), ("servo_damping", "> 0"), ("mode_frequency_shift", "> -1"),
                  ("mode_damping_scale", "> 0"), ("dc_gain_error", "> -1"), ("input_delay_s", ">= 0"),
                  ("quantization_m", ">= 0"), ("noise_std_m", ">= 0"), ("substep_s", "> 0"))
        for name, expected in bounds:   # the type first: a string from a JSON file is named, not compared
            value = getattr(self, name)
            op, limit = expected.split()
            number = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
            if not number or not (value >= float(limit) if op == ">=" else value > float(limit)):
                raise ModelError(f"plant parameter {name} = {value!r} is invalid; expected a finite number {expected}")
        if not isinstance(self.noise_seed, int) or isinstance(self.noise_seed, bool) or self.noise_seed < 0:
            raise ModelError(f"plant parameter noise_seed = {self.noise_seed!r} is invalid; expected an integer >= 0")

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def identified_model(self) -> "PlantParams":
        """The identified model itself, measured as this plant is: friction, mismatch and input delay off
        (:data:`LINEAR`), the measurement (:data:`ffcore.spec.PLANT_MEASUREMENT_PARAMETERS`) kept.

        What the plant FMU's ``linear`` parameter selects.

        >>> HARDWARE_LIKE.with_values(noise_std_m=1e-8).identified_model() == LINEAR.with_values(noise_std_m=1e-8)
        True
        """
        return LINEAR.with_values(**{n: getattr(self, n) for n in PLANT_MEASUREMENT_PARAMETERS})

    def with_values(self, **values) -> "PlantParams":
        """A copy with some parameters changed (unknown names are refused)."""
        unknown = sorted(set(values) - set(self.names()))
        if unknown:
            raise ModelError(f"unknown plant parameter(s) {unknown}; valid names: {list(self.names())}")
        return replace(self, **values)


#: the linear identified model: no friction, no mismatch, no noise
LINEAR = PlantParams()

#: hardware-like defaults (see the module docstring and docs/design/plant.md)
HARDWARE_LIKE = PlantParams(
    coulomb_n=6.0,
    stribeck_n=2.0,
    stribeck_velocity_m_s=2e-3,
    viscous_n_s_m=0.0,
    stick_velocity_m_s=1e-4,
    servo_stiffness_n_m=2.0e6,
    servo_bandwidth_hz=300.0,
    servo_damping=0.7,
    mode_frequency_shift=0.02,
    mode_damping_scale=1.5,
    dc_gain_error=0.001,
    input_delay_s=2e-6,
)


class PhysicalPlant:
    """The stand-in stage. Build once, simulate many trials.

    Parameters
    ----------
    model : ContinuousModel
        The identified model (the nominal linear part).
    params : PlantParams
    mode_hz : float
        Natural frequency of the mode that ``mode_frequency_shift`` moves
        (the pole pair nearest to it is chosen; default 6.944 kHz, the paper's
        weakly damped 7 kHz mode).
    engine : {None, "c", "python"}
        The backend: None lets ``FFCORE_ENGINE`` decide (compiled where a C compiler
        works, else pure Python with one warning); "c" insists on the compiled engine
        (:class:`~ffcore.errors.CompilerError` where it cannot be built); "python"
        takes the pure-Python one. Both give the same numbers.
    """

    def __init__(self, model: ContinuousModel, params: PlantParams = HARDWARE_LIKE, *, mode_hz: float = 6944.0,
                 engine: str | None = None):
        if engine not in (None, *ENGINES):
            raise ValueError(f"engine {engine!r} is unknown; expected None or one of {ENGINES}")
        model.require_rational("the built-in physical plant")
        self.model = model
        self.params = params
        self.mismatched = _mismatched_model(model, params, mode_hz)
        A, B, C = self.mismatched.A, self.mismatched.B, self.mismatched.C
        w0 = self.mismatched.time_scale
        lam, V = np.linalg.eig(A)
        self._lam = lam * w0                     # modal poles [1/s]
        self._b = w0 * np.linalg.solve(V, B.astype(complex))  # dz/dt = lam z + b u in seconds
        self._c = C @ V
        self._d = float(self.mismatched.D)
        self._oracle = oracle = OracleModel(self._lam, self._b, self._c, self._d, params)
        p = params
        self.mass_kg = oracle.mass_kg
        if oracle.courant > 1.0:
            raise ModelError(
                f"substep_s = {p.substep_s!r} s is too long for the friction slope {oracle.slope:.3g} N s/m on a "
                f"{self.mass_kg:.3g} kg stage (needs substep_s * slope / mass <= 1, here {oracle.courant:.3g}); "
                "shorten substep_s or widen stick_velocity_m_s")
        self._quantum = oracle.quantum               # [s]
        lib = None if engine == "python" else load_engine("c" if engine == "c" else None)
        self._engine = oracle if lib is None else CompiledModel(lib, self._lam, self._b, self._c, self._d, params)

    @property
    def engine(self) -> str:
        """The backend this plant runs on: "c" or "python"."""
        return "python" if self._engine is self._oracle else "c"

    @property
    def dc_gain(self) -> float:
        return self.mismatched.dc_gain

    @property
    def modal_form(self) -> "ModalForm":
        """The linear part exactly as the engine integrates it (copies).

        Code generators (the native FMU) bake these numbers, so that the FMU
        starts from the very doubles this plant steps.
        """
        return ModalForm(lam=self._lam.copy(), b=self._b.copy(), c=self._c.copy(), d=self._d)

    @property
    def has_friction(self) -> bool:
        return self._oracle.friction

    def start(self) -> "PlantState":
        """A state at rest at t = 0."""
        return PlantState(self)

    def simulate(self, u, dt: float, *, trial: int = 0) -> "PlantRecord":
        """Apply the sampled command `u` (held over each period `dt`) from rest, in one call.

        Returns the measured position at the sampling instants t_k = k dt
        (before the command u[k] acts), the true position and the velocity.

        Examples
        --------
        >>> import numpy as np
        >>> from ffcore import ContinuousModel, load_model, zoh
        >>> m = ContinuousModel.from_data(load_model())
        >>> u = np.full(300, 100e-6)                      # a 100 um step, 3 ms at 100 kHz
        >>> y = PhysicalPlant(m, LINEAR).simulate(u, 1e-5).position
        >>> bool(np.max(np.abs(y - zoh(m, 100e3).simulate(u))) < 1e-15)   # LINEAR is the identified model
        True
        >>> y_hw = PhysicalPlant(m, HARDWARE_LIKE).simulate(u, 1e-5).position
        >>> round(float(y_hw[-1]) * 1e6, 2)               # friction: the stage stops short [um]
        96.61
        """
        u = np.asarray(u, dtype=float)
        if u.ndim != 1:
            raise SimulationError(f"command must be 1-D, got shape {u.shape}")
        if not np.all(np.isfinite(u)):
            k = int(np.flatnonzero(~np.isfinite(u))[0])
            raise SimulationError(f"command has a non-finite value {float(u[k])!r} at sample {k}")
        if u.size == 0:
            return PlantRecord(position=np.empty(0), true_position=np.empty(0), velocity=np.empty(0))
        d = self._quanta(dt)
        code = check_range(0, d * u.size, 0)
        if code == 0:
            std = self.params.noise_std_m
            noise = self.noise_generator(trial).normal(0.0, std, u.size) if std > 0 else None
            code, y, v, ym, n = self._engine.run(u, d, noise)
        else:
            n = 0
        raise_for(code, n=n, quantum=self._quantum)
        bad = ~(np.isfinite(y) & np.isfinite(v))   # a finite state can still give an output past the float range
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise _output_error(float(y[k]), float(v[k]), f"{k * dt!r} s (sample {k})",
                               f"a command of up to {float(np.max(np.abs(u))):.3g} m")
        return PlantRecord(position=ym, true_position=y, velocity=v)

    def noise_generator(self, trial: int = 0) -> np.random.Generator:
        """The measurement noise stream of `trial`: ``default_rng([noise_seed, trial])``."""
        return np.random.default_rng([self.params.noise_seed, int(trial)])

    def measure(self, y, trial: int = 0, *, rng: np.random.Generator | None = None) -> np.ndarray:
        """Encoder reading of true positions `y`: noise, then quantization.

        The noise comes from `trial`'s stream, or from `rng` (a stream drawn sample by
        sample, as the StagePlant FMU does). The engine's ``plant_measure``, vectorised.
        """
        p = self.params
        out = np.array(y, dtype=float, copy=True, ndmin=1)
        if p.noise_std_m > 0:
            out += (self.noise_generator(trial) if rng is None else rng).normal(0.0, p.noise_std_m, out.size)
        if p.quantization_m > 0:
            out = p.quantization_m * np.round(out / p.quantization_m)
        return out

    def _quanta(self, duration: float) -> int:
        """`duration` [s] in quanta of the plant's clock (checked)."""
        if not (duration > 0 and math.isfinite(duration)):
            raise SimulationError(f"duration must be a positive finite number [s], got {duration!r}")
        d = int(round(duration / self._quantum))
        if d < 1:
            raise SimulationError(f"duration {duration!r} s is shorter than the plant's time quantum "
                                  f"{self._quantum!r} s (substep_s / {TICKS})")
        return d


@dataclass(frozen=True, eq=False)
class ModalForm:
    """G_p in complex modal coordinates, time in seconds.

    dz/dt = lam z + b u,  y_lin = Re(c . z) + d u. The exact step over tau is
    z <- exp(lam tau) z + (exp(lam tau) - 1) / lam * b u.

    Attributes
    ----------
    lam : ndarray of complex
        Modal poles [1/s].
    b, c : ndarray of complex
        Input and output vectors (b [1/s per input unit]).
    d : float
        Direct feedthrough [output/input].
    """

    lam: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: float


@dataclass(frozen=True)
class PlantRecord:
    """One trial on the plant, sampled at t_k = k dt [m], [m/s]."""

    position: np.ndarray
    true_position: np.ndarray
    velocity: np.ndarray


class PlantState:
    """The plant's complete state, advanced by :meth:`advance` over any durations.

    The state is plain data (:meth:`snapshot` / :meth:`restore`, the same dict on
    both backends), so an FMU can save and restore it whole.
    """

    def __init__(self, plant: PhysicalPlant):
        self.plant = plant
        self._impl = plant._engine.new_state()
        self._duration, self._d = None, 0  # the last duration and its quanta (a master's steps repeat)

    @property
    def t(self) -> float:
        """Time since the start [s]."""
        return self._impl.n * self.plant._quantum

    @property
    def position(self) -> float:
        """True position y = G_p u + x_f [m]."""
        return self._impl.outputs()[0]

    @property
    def velocity(self) -> float:
        """dy/dt [m/s] (the linear part's derivative plus the friction path's)."""
        return self._impl.outputs()[1]

    def outputs(self) -> tuple[float, float]:
        """(position [m], velocity [m/s]) in one call."""
        return self._impl.outputs()

    def advance(self, u: float, duration: float) -> None:
        """Hold command `u` for `duration` seconds (any positive duration).

        Raises
        ------
        SimulationError
            A non-finite command or duration, a duration shorter than one quantum or past the clock's range
            (refused, nothing changes); a state that became non-finite, or a finite state whose position or
            velocity is not (a large gain times a large command), naming the time, the command and the values
            (the state has moved: restore a snapshot taken before).
        """
        pl = self.plant
        if duration == self._duration:
            d = self._d
        elif not (duration > 0 and math.isfinite(duration)):
            raise SimulationError(f"duration must be a positive finite number [s], got {duration!r}")
        else:
            d = None
        if not math.isfinite(u):
            raise SimulationError(f"command must be finite, got {u!r}")
        impl = self._impl
        if d is None:
            d = pl._quanta(duration)
            raise_for(check_range(impl.n, d, pl._oracle.delay_ticks), n=impl.n, quantum=pl._quantum)
            self._duration, self._d = duration, d
        code = impl.step(float(u), d)  # the engine checks the clock's range, the state and the outputs
        if code:
            if code == OUTPUT:  # a finite state whose output is past the float range
                y, v = impl.outputs()
                raise _output_error(y, v, f"{impl.n * pl._quantum!r} s", f"the command {float(u)!r} m")
            raise_for(code, n=impl.n, quantum=pl._quantum)

    def snapshot(self) -> dict:
        """Everything that determines the future, as plain Python data."""
        return self._impl.snapshot()

    def restore(self, snap: dict) -> None:
        raise_for(self._impl.restore(snap), n=self._impl.n, quantum=self.plant._quantum)


def _output_error(y: float, v: float, when: str, command: str) -> SimulationError:
    """The error of a finite state whose output is not (position `y` [m] or velocity `v` [m/s] past the float
    range) at `when` (the time, in words) under `command` (in words): one message for
    :meth:`PhysicalPlant.simulate` and :meth:`PlantState.advance` on both engines (the native FMU's
    ``fmi2DoStep`` logs the same words)."""
    return SimulationError(f"the plant's output became non-finite (position {y!r}, velocity {v!r}) at t = {when} "
                           f"while its state stayed finite: {command} is beyond what this model's output can represent")


def _mismatched_model(model: ContinuousModel, p: PlantParams, mode_hz: float) -> ContinuousModel:
    """The identified model with the chosen mode moved and the DC gain error applied."""
    poles = model.poles.copy()
    if p.mode_frequency_shift != 0.0 or p.mode_damping_scale != 1.0:
        upper = np.flatnonzero(poles.imag > 0)
        if upper.size == 0:
            raise ModelError(f"mode_frequency_shift = {p.mode_frequency_shift!r} and mode_damping_scale = "
                             f"{p.mode_damping_scale!r} act on a complex pole pair, but the model has none; "
                             "set them to 0 and 1")
        i = upper[np.argmin(np.abs(np.abs(poles[upper]) / (2 * np.pi) - mode_hz))]
        wn = abs(poles[i]) * (1 + p.mode_frequency_shift)
        zeta = -poles[i].real / abs(poles[i]) * p.mode_damping_scale
        if zeta >= 1.0:
            raise ModelError(f"mode_damping_scale = {p.mode_damping_scale!r} makes the mode's damping ratio "
                             f"{zeta:.3g} >= 1; expected an underdamped mode")
        new = complex(-zeta * wn, wn * math.sqrt(1 - zeta**2))
        j = np.flatnonzero(np.isclose(poles, poles[i].conjugate()))[0]
        poles[i], poles[j] = new, new.conjugate()
    shifted = ContinuousModel.from_zpk(poles, model.zeros, 1.0, name=model.name)
    gain = model.dc_gain * (1 + p.dc_gain_error) / shifted.dc_gain
    return ContinuousModel.from_zpk(poles, model.zeros, gain, name=model.name + " (plant)")
