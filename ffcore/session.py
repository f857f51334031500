"""A learning session: Algorithm 1 (or norm-optimal ILC) one trial at a time, with its state on disk.

The controller FMU plays one trial per co-simulation run; between runs its
state (trial number, current command, history) lives in a learning-state file.
:class:`LearningSession` holds that logic so that the FMU, the in-process
runs and the co-simulation master compute exactly the same thing:

* :class:`SessionConfig` fixes everything a trial depends on; its
  :meth:`~SessionConfig.fingerprint` is stored in the file, and a file with
  another fingerprint (another model, profile, design, step...) is refused.
* :meth:`LearningSession.finish_trial` takes the measured output of the trial
  just played, records its metrics and computes the next command by the
  session's update law: Algorithm 1, eq. (8) (``"gradient"``), or norm-optimal
  ILC (``"norm-optimal"``, :func:`ffcore.ilc_methods.norm_optimal_update`).
* :meth:`SessionConfig.from_fmu_parameters` maps the controller FMU's
  parameters (the pythonfmu ``ILCController`` and the native C
  ``ILCControllerNative``) onto a configuration, so both compute the same
  session, fingerprint included.
* :meth:`LearningSession.save` writes the file atomically (whole or not at all).

File format ``ffcore.learning/1`` (JSON): ``schema``, ``fingerprint``,
``trial`` (the trial to be played next), ``command_m`` (its command),
``history`` (one summary per finished trial).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import designs
from .atomic import write_text_atomic
from .discretize import zoh
from .errors import FFCoreError, LearningError
from .feedforward import design
from .ilc import gradient_update, safe_step
from .ilc_methods import norm_optimal_update
from .inverse import inverse_group_delay
from .metrics import first_applied, settling, tracking
from .model import ContinuousModel
from .modelfile import ModelData
from .spec import (
    A_MAX_M_S2,
    CONTROLLER_UPDATE_LAWS,
    CONTROLLER_VARIABLES,
    EPSILON_M,
    HOLD_AFTER_REST_S,
    ILC_WEIGHT,
    LENGTH_M,
    SAMPLE_RATE_HZ,
    TAIL_S,
    V_MAX_M_S,
)
from .trajectory import check_sampling, make_profile

__all__ = ["SessionConfig", "LearningSession", "LearningStateError", "TrialSummary", "SCHEMA", "FMU_PARAMETERS"]

SCHEMA = "ffcore.learning/1"

#: the controller FMU's parameters that :meth:`SessionConfig.from_fmu_parameters` reads: all of
#: ffcore.spec.CONTROLLER_VARIABLES' parameters but the two files (the model is passed loaded, the
#: learning-state file is the caller's)
FMU_PARAMETERS = tuple(v.name for v in CONTROLLER_VARIABLES
                       if v.causality == "parameter" and v.name not in ("model_file", "learning_state_file"))


class LearningStateError(FFCoreError, ValueError):
    """The learning-state file is corrupt or belongs to another session."""


@dataclass(frozen=True)
class SessionConfig:
    """Everything a learning trial depends on (SI units).

    Attributes
    ----------
    model : ModelData
    profile_kind, length_m, v_max_m_s, a_max_m_s2, j_max_m_s3, epsilon_m
        The move.
    initial : str
        Initial design (a name of :func:`ffcore.designs.names`) or "zero".
    reference : {"model", "shifted"}
        y* = G u*, or y_des delayed by `reference_shift` samples.
    reference_shift : int or None
        None: the model's low-frequency group delay (rounded).
    alpha : float or None
        None: :func:`ffcore.ilc.safe_step`.
    sample_rate_hz : float
    tail_s : float
        A trial lasts the move plus this long.
    hold_after_rest_s : float
        The correction is held constant from this long after the reference
        comes to rest (see :class:`ffcore.ilc.ILCOptions`).
    update_law : {"gradient", "norm-optimal"}
        Algorithm 1 (du = -alpha G* e), or du = argmin ||e + G du||^2 + w ||du||^2
        on the model (matrix-free conjugate gradients).
    weight : float
        w of the norm-optimal law [1] (m^2 of input change per m^2 of error).
    """

    model: ModelData
    profile_kind: str = "trapezoid"
    length_m: float = LENGTH_M
    v_max_m_s: float = V_MAX_M_S
    a_max_m_s2: float = A_MAX_M_S2
    j_max_m_s3: float | None = None
    epsilon_m: float = EPSILON_M
    initial: str = "aci"
    reference: str = "model"
    reference_shift: int | None = None
    alpha: float | None = None
    sample_rate_hz: float = SAMPLE_RATE_HZ
    tail_s: float = TAIL_S
    hold_after_rest_s: float = HOLD_AFTER_REST_S
    update_law: str = CONTROLLER_UPDATE_LAWS[0]
    weight: float = ILC_WEIGHT

    def __post_init__(self):
        if self.initial not in (*designs.names(), "zero"):
            raise LearningError(f"initial design {self.initial!r} is unknown; expected one of "
                                f"{(*designs.names(), 'zero')}")
        if self.reference not in ("model", "shifted"):
            raise LearningError(f"reference {self.reference!r} is unknown; expected 'model' or 'shifted'")
        if self.reference == "model" and self.initial == "zero":
            raise LearningError("reference 'model' (y* = G u*) needs an initial design, not 'zero'")
        for name in ("tail_s", "hold_after_rest_s", "sample_rate_hz", "epsilon_m"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise LearningError(f"{name} must be a positive finite number, got {v!r}")
        if self.alpha is not None and not (self.alpha > 0 and math.isfinite(self.alpha)):
            raise LearningError(f"alpha must be a positive finite number, got {self.alpha!r}")
        if self.update_law not in CONTROLLER_UPDATE_LAWS:
            raise LearningError(f"update_law {self.update_law!r} is unknown; expected one of {CONTROLLER_UPDATE_LAWS}")
        if not (self.weight > 0 and math.isfinite(self.weight)):
            raise LearningError(f"weight must be a positive finite number, got {self.weight!r}")

    @classmethod
    def from_fmu_parameters(cls, model: ModelData, values: Mapping[str, Any]) -> "SessionConfig":
        """The configuration of the controller FMU whose parameters have these values.

        Parameters
        ----------
        model : ModelData
        values : mapping
            Every name of :data:`FMU_PARAMETERS`, as the FMU declares them (SI
            units): ``sample_period_s`` [s] (the sample rate is its inverse),
            ``j_max_m_s3`` 0 = none, ``reference_shift`` -1 = the model's group
            delay, ``ilc_alpha`` 0 = :func:`ffcore.ilc.safe_step`, ``design``
            the initial design, ``ilc_weight`` the norm-optimal weight.

        Raises
        ------
        LearningError
            A missing name, a non-positive sample period, or a value the
            configuration refuses.
        """
        missing = [k for k in FMU_PARAMETERS if k not in values]
        if missing:
            raise LearningError(f"controller parameters {missing} are missing; expected all of {FMU_PARAMETERS}")
        v = values
        period = float(v["sample_period_s"])
        if not (period > 0 and math.isfinite(period)):
            raise LearningError(f"sample_period_s = {period!r} must be a positive number [s]")
        shift = int(v["reference_shift"])
        return cls(model=model, profile_kind=str(v["profile_kind"]), length_m=float(v["length_m"]),
                   v_max_m_s=float(v["v_max_m_s"]), a_max_m_s2=float(v["a_max_m_s2"]),
                   j_max_m_s3=float(v["j_max_m_s3"]) or None, epsilon_m=float(v["epsilon_m"]),
                   initial=str(v["design"]), reference=str(v["reference"]),
                   reference_shift=None if shift < 0 else shift,
                   alpha=float(v["ilc_alpha"]) or None, sample_rate_hz=1.0 / period, tail_s=float(v["tail_s"]),
                   hold_after_rest_s=float(v["hold_after_rest_s"]), update_law=str(v["update_law"]),
                   weight=float(v["ilc_weight"]))

    def fingerprint(self) -> dict:
        """What identifies the session: a hash of the model and the settings."""
        model_text = json.dumps({k: v for k, v in self.model.to_json().items()
                                 if k in ("poles_rad_s", "zeros_rad_s", "gain_rad_s")}, sort_keys=True)
        d = asdict(self)
        d["model"] = hashlib.sha256(model_text.encode()).hexdigest()[:16]
        d["model_name"] = self.model.name
        return d


@dataclass(frozen=True)
class TrialSummary:
    trial: int
    settle_s: float | None
    max_abs_error_m: float
    rms_error_m: float
    error_norm_m: float
    update_max_m: float


class LearningSession:
    """Algorithm 1 (or norm-optimal ILC, :attr:`SessionConfig.update_law`), one trial at a time.

    Attributes
    ----------
    config : SessionConfig
    dmodel : DiscreteModel
    reference : ndarray
        y* on the trial grid.
    initial_command : ndarray
    hold_from : int or None
    alpha : float
    trial : int
        The trial to be played next (0 = the initial command).
    command : ndarray
        Its command.
    history : list of TrialSummary

    Examples
    --------
    >>> from ffcore import load_model
    >>> s = LearningSession(SessionConfig(model=load_model()))   # the controller FMU's defaults
    >>> s.samples, s.trial, round(s.alpha, 4)
    (1083, 0, 0.8174)
    >>> summary = s.finish_trial(s.dmodel.simulate(s.command))    # the model itself plays the trial
    >>> summary.max_abs_error_m, s.trial
    (0.0, 1)
    """

    def __init__(self, config: SessionConfig):
        self.config = c = config
        self.dmodel = zoh(ContinuousModel.from_data(c.model), c.sample_rate_hz)
        dt = self.dmodel.dt
        profile = make_profile(c.profile_kind, c.length_m, c.v_max_m_s, c.a_max_m_s2, j_max=c.j_max_m_s3)
        check_sampling(profile.duration_s, c.sample_rate_hz)
        self.profile = profile
        n = profile.samples_to_rest(dt) + 1 + int(math.ceil(c.tail_s / dt))
        if c.initial == "zero":
            u0 = np.zeros(n)
        else:
            u0 = design(c.initial, self.dmodel, profile, epsilon=c.epsilon_m, horizon_s=c.tail_s).command
            n = u0.size
        if c.reference == "model":
            ref, self.reference_shift = self.dmodel.simulate(u0), 0
        else:
            shift = round(inverse_group_delay(self.dmodel)) if c.reference_shift is None else int(c.reference_shift)
            if not 0 <= shift < n:
                raise LearningError(f"reference_shift = {shift} samples must be in 0..{n - 1}")
            ref = np.concatenate([np.zeros(shift), profile.sample(dt, n).position])[:n]
            self.reference_shift = shift
        rest = int(np.flatnonzero(np.abs(ref - ref[-1]) > 1e-3 * c.epsilon_m)[-1]) + 1
        hold = rest + int(math.ceil(c.hold_after_rest_s / dt))
        self.hold_from = hold if hold < n else None
        self.reference = ref
        self.initial_command = u0
        self.alpha = safe_step(self.dmodel) if c.alpha is None else float(c.alpha)
        self.trial = 0
        self.command = u0.copy()
        self.history: list[TrialSummary] = []

    @property
    def samples(self) -> int:
        return self.reference.size

    @property
    def dt(self) -> float:
        return self.dmodel.dt

    def finish_trial(self, output) -> TrialSummary:
        """Record the trial just played (its measured output) and prepare the next command."""
        y = np.asarray(output, dtype=float)
        if y.shape != self.reference.shape:
            raise LearningError(f"trial output has {y.size} samples; expected {self.samples}")
        tr = tracking(y, self.reference)
        st = settling(y, self.config.length_m, self.config.epsilon_m, self.dt, start=first_applied(self.command))
        du = self.update(y - self.reference)
        summary = TrialSummary(self.trial, st.time_s, tr.max_abs_error_m, tr.rms_error_m,
                               float(np.linalg.norm(y - self.reference)), float(np.max(np.abs(du))))
        self.history.append(summary)
        self.command = self.command + du
        self.trial += 1
        return summary

    def update(self, error) -> np.ndarray:
        """The correction du [m] the session's update law computes from the error y - y* of a trial."""
        if self.config.update_law == "gradient":
            du, _ = gradient_update(self.dmodel, error, self.alpha, hold_from=self.hold_from)
            return du
        return norm_optimal_update(self.dmodel, error, weight=self.config.weight, hold_from=self.hold_from).du

    # ------------------------------------------------------------------ persistence
    def to_json(self) -> dict:
        return {"schema": SCHEMA, "fingerprint": self.config.fingerprint(), "trial": self.trial,
                "command_m": self.command.tolist(), "history": [asdict(h) for h in self.history]}

    def save(self, path) -> Path:
        return write_text_atomic(path, json.dumps(self.to_json()) + "\n")

    @classmethod
    def open(cls, config: SessionConfig, path) -> "LearningSession":
        """The session stored at `path`, or a new one when the file does not exist."""
        session = cls(config)
        path = Path(path)
        if not path.exists():
            return session
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise LearningStateError(f"learning-state file {str(path)!r} is corrupt: {exc}") from None
        if not isinstance(raw, dict) or raw.get("schema") != SCHEMA:
            raise LearningStateError(f"learning-state file {str(path)!r} is not a {SCHEMA} file")
        mine, theirs = config.fingerprint(), raw.get("fingerprint", {})
        diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        if diff:
            k = diff[0]
            raise LearningStateError(
                f"learning-state file {str(path)!r} belongs to another session: {k} is {theirs.get(k)!r} "
                f"there but {mine.get(k)!r} here (differences: {diff})")
        try:
            command = np.asarray(raw["command_m"], dtype=float)
            trial = int(raw["trial"])
            history = [TrialSummary(**h) for h in raw["history"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise LearningStateError(f"learning-state file {str(path)!r} is corrupt: {exc}") from None
        if command.shape != session.command.shape or not np.all(np.isfinite(command)):
            raise LearningStateError(f"learning-state file {str(path)!r} is corrupt: command has shape "
                                     f"{command.shape}, expected {session.command.shape} finite values")
        session.command, session.trial, session.history = command, trial, history
        return session
