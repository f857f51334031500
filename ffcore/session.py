"""A learning session: Algorithm 1 (or norm-optimal ILC) one trial at a time, with its state on disk.

The controller FMU plays one trial per co-simulation run; between runs its
state (trial number, current command, history) lives in a learning-state file.
:class:`LearningSession` holds that logic so that the FMU, the in-process
runs and the co-simulation master compute exactly the same thing:

* :class:`SessionConfig` fixes everything a trial depends on; its
  :meth:`~SessionConfig.fingerprint` is stored in the file, and a file with
  another fingerprint (another model, profile, design, step...) is refused.
* :meth:`LearningSession.finish_trial` takes the measured output of the trial
  just played, records its metrics (with whether its settling holds) and
  computes the next command by the session's update law: Algorithm 1, eq. (8)
  (``"gradient"``), norm-optimal ILC (``"norm-optimal"``), or the corrective
  filter u = u* + Phi theta on a basis of functions of the reference
  (``"basis"``, :mod:`ffcore.basis_ilc`), its final value fixed where the
  target is reached (not the basis law's: its tail is theta's) and the
  drive's limits enforced (:class:`ffcore.trial_update.CommandUpdate`).
* :meth:`SessionConfig.from_fmu_parameters` maps the controller FMU's
  parameters (the pythonfmu ``ILCController`` and the native C
  ``ILCControllerNative``) onto a configuration, so both compute the same
  session, fingerprint included.
* :meth:`LearningSession.save` writes the file atomically (whole or not at all).

File format ``ffcore.learning/1`` (JSON): ``schema``, ``fingerprint``,
``trial`` (the trial to be played next), ``command_m`` (its command),
``history`` (one summary per finished trial), and with the basis law
``theta`` (the coefficients of that command: command = u* + Phi theta, checked
when the file is read), so that the Python and the native controller can
take a campaign over from each other at any trial.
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
from .basis import BasisError, BasisSpec, rest_window
from .basis_ilc import BasisUpdate
from .discretize import zoh
from .errors import FFCoreError, LearningError
from .feedforward import design
from .holds import modal_tail
from .ilc import safe_step
from .ilc_methods import LearningLaw
from .inverse import inverse_group_delay
from .limits import DriveLimits
from .metrics import first_applied, settling, tracking
from .model import ContinuousModel
from .modelfile import ModelData
from .spec import (
    A_MAX_M_S2,
    BASIS_DEFAULT,
    BASIS_ESTIMATORS,
    BASIS_TAPS,
    BASIS_WEIGHT,
    CONTROLLER_UPDATE_LAWS,
    CONTROLLER_VARIABLES,
    EPSILON_M,
    HOLD_AFTER_REST_S,
    HOLD_FRACTION,
    ILC_WEIGHT,
    LENGTH_M,
    SAMPLE_RATE_HZ,
    TAIL_S,
    V_MAX_M_S,
)
from .trajectory import check_sampling, make_profile
from .trial_update import FINAL_VALUE_MODES, CommandUpdate, held_command

__all__ = ["SessionConfig", "LearningSession", "LearningStateError", "TrialSummary", "SCHEMA", "FMU_PARAMETERS",
           "THETA_RTOL", "model_hash"]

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
    update_law : {"gradient", "norm-optimal", "basis"}
        Algorithm 1 (du = -alpha G* e), du = argmin ||e + G du||^2 + w ||du||^2
        on the model (matrix-free conjugate gradients), or the corrective filter
        u = u* + Phi theta learned on a basis (:mod:`ffcore.basis_ilc`).
    weight : float
        w of the norm-optimal law [1] (m^2 of input change per m^2 of error).
    basis : str
        The basis law's families, comma-separated (:class:`ffcore.basis.BasisSpec`).
    basis_taps : int
        Taps of each FIR family.
    basis_preview : int or None
        Taps on future samples of each FIR family (None: (taps - 1) // 2).
    basis_estimator : {"ls", "iv"}
        Least squares through the model, or instrumental variables.
    basis_weight : float
        Weight on the FIR families' scaled coefficient change [1], >= 0.
    u_max_m, du_max_m_s, d2u_max_m_s2 : float or None
        The drive's limits (:class:`ffcore.limits.DriveLimits`; None: none).
    limits : {"refuse", "project"}
        What a design or an update beyond them does (the basis law: refuse only).
    final_value : {"record", "model", "free"}
        Where the learned command's final value comes from (:mod:`ffcore.trial_update`; not
        used by the basis law, whose final value is theta's).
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
    basis: str = ",".join(BASIS_DEFAULT)
    basis_taps: int = BASIS_TAPS
    basis_preview: int | None = None
    basis_estimator: str = BASIS_ESTIMATORS[0]
    basis_weight: float = BASIS_WEIGHT
    u_max_m: float | None = None
    du_max_m_s: float | None = None
    d2u_max_m_s2: float | None = None
    limits: str = "refuse"
    final_value: str = "record"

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
        self.basis_spec()           # the basis options are checked whatever the law
        if self.basis_estimator not in BASIS_ESTIMATORS:
            raise LearningError(f"basis_estimator {self.basis_estimator!r} is unknown; expected one of "
                                f"{BASIS_ESTIMATORS}")
        if not (self.basis_weight >= 0 and math.isfinite(self.basis_weight)):
            raise LearningError(f"basis_weight must be a finite number >= 0, got {self.basis_weight!r}")

    def basis_spec(self) -> BasisSpec:
        """The basis of the ``"basis"`` law."""
        return BasisSpec.parse(self.basis, taps=self.basis_taps, preview=self.basis_preview).for_model(self.model.poles)
        if self.final_value not in FINAL_VALUE_MODES:
            raise LearningError(f"final_value {self.final_value!r} is unknown; expected one of {FINAL_VALUE_MODES}")
        self.drive_limits  # checks the limits

    @property
    def drive_limits(self) -> DriveLimits:
        """The drive's limits (:class:`ffcore.limits.DriveLimits`)."""
        return DriveLimits(self.u_max_m, self.du_max_m_s, self.d2u_max_m_s2, self.limits)

    @property
    def law(self) -> LearningLaw:
        """The update law (:class:`ffcore.ilc_methods.LearningLaw`)."""
        if self.update_law == "basis":
            return LearningLaw(method="basis", weight=self.basis_weight, basis=self.basis_spec(),
                               estimator=self.basis_estimator)
        return LearningLaw(method=self.update_law, weight=self.weight, alpha=self.alpha)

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
            the initial design, ``ilc_weight`` the norm-optimal weight, ``basis``,
            ``basis_taps``, ``basis_preview`` (-1 = centred), ``basis_estimator`` and
            ``basis_weight`` the basis law's, the drive's limits ``u_max_m``,
            ``du_max_m_s``, ``d2u_max_m_s2`` (0 = none) and ``limits``, ``final_value``.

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
        preview = int(v["basis_preview"])
        return cls(model=model, profile_kind=str(v["profile_kind"]), length_m=float(v["length_m"]),
                   v_max_m_s=float(v["v_max_m_s"]), a_max_m_s2=float(v["a_max_m_s2"]),
                   j_max_m_s3=float(v["j_max_m_s3"]) or None, epsilon_m=float(v["epsilon_m"]),
                   initial=str(v["design"]), reference=str(v["reference"]),
                   reference_shift=None if shift < 0 else shift,
                   alpha=float(v["ilc_alpha"]) or None, sample_rate_hz=1.0 / period, tail_s=float(v["tail_s"]),
                   hold_after_rest_s=float(v["hold_after_rest_s"]), update_law=str(v["update_law"]),
                   weight=float(v["ilc_weight"]), basis=str(v["basis"]), basis_taps=int(v["basis_taps"]),
                   basis_preview=None if preview < 0 else preview, basis_estimator=str(v["basis_estimator"]),
                   basis_weight=float(v["basis_weight"]), u_max_m=float(v["u_max_m"]) or None,
                   du_max_m_s=float(v["du_max_m_s"]) or None, d2u_max_m_s2=float(v["d2u_max_m_s2"]) or None,
                   limits=str(v["limits"]), final_value=str(v["final_value"]))

    def fingerprint(self) -> dict:
        """What identifies the session: a hash of the model and the settings.

        The drive's limits when none is set, and ``final_value`` when "free"
        (the learning before it existed), are left out: a file written before
        they existed still opens as the session it was.
        """
        d = asdict(self)
        d["model"] = model_hash(self.model)
        d["model_name"] = self.model.name
        for name in ("u_max_m", "du_max_m_s", "d2u_max_m_s2"):
            if d[name] is None:
                del d[name]
        if not self.drive_limits.active:
            del d["limits"]
        if self.final_value == "free":  # what every session was before the final value was fixed
            del d["final_value"]
        return d


def model_hash(model: ModelData) -> str:
    """What a session's fingerprint knows of its model: a hash of the poles, zeros and gain."""
    text = json.dumps({k: v for k, v in model.to_json().items() if k in ("poles_rad_s", "zeros_rad_s", "gain_rad_s")},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class TrialSummary:
    """One finished trial (a ``history`` entry of the state file; SI units).

    ``holds`` and ``needed_tail_s`` (:mod:`ffcore.holds`) are None in files
    written before the hold rule.
    """

    trial: int
    settle_s: float | None
    max_abs_error_m: float
    rms_error_m: float
    error_norm_m: float
    update_max_m: float
    holds: bool | None = None
    needed_tail_s: float | None = None


class LearningSession:
    """Algorithm 1 (or another law of :attr:`SessionConfig.update_law`), one trial at a time.

    Attributes
    ----------
    config : SessionConfig
    dmodel : DiscreteModel
    reference : ndarray
        y* on the trial grid.
    design_command : ndarray
        The initial design's command (y* = G of it for the reference "model").
    initial_command : ndarray
        The first trial's command: the design's, or with the basis law :attr:`basis_base`.
    hold_from : int or None
    alpha : float
    trial : int
        The trial to be played next (0 = the initial command).
    command : ndarray
        Its command.
    history : list of TrialSummary
    basis_law : BasisUpdate or None
        The basis law's state (its basis, solver and theta), when the law is ``"basis"``.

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
        self.warnings: list[str] = []
        if c.initial == "zero":
            u0 = np.zeros(n)
        else:
            ff = design(c.initial, self.dmodel, profile, epsilon=c.epsilon_m, horizon_s=c.tail_s,
                        limits=c.drive_limits)
            u0 = ff.command
            self.warnings.extend(ff.warnings)
            n = u0.size
        if c.reference == "model":
            ref, self.reference_shift = self.dmodel.simulate(u0), 0
        else:
            shift = round(inverse_group_delay(self.dmodel)) if c.reference_shift is None else int(c.reference_shift)
            if not 0 <= shift < n:
                raise LearningError(f"reference_shift = {shift} samples must be in 0..{n - 1}")
            ref = np.concatenate([np.zeros(shift), profile.sample(dt, n).position])[:n]
            self.reference_shift = shift
        # the reference rests once it stays within a tenth of epsilon of its end (the hold rule's level)
        rest = int(np.flatnonzero(np.abs(ref - ref[-1]) > HOLD_FRACTION * c.epsilon_m)[-1]) + 1
        #: the first sample from which y* stays within a tenth of epsilon of its end
        self.rest = rest
        hold = rest + int(math.ceil(c.hold_after_rest_s / dt))
        self.hold_from = hold if hold < n else None
        if self.hold_from is None:
            need = modal_tail(self.dmodel, u0).samples_below(HOLD_FRACTION * c.epsilon_m) * dt
            self.warnings.append(
                f"the reference y* does not come to rest within the trial (tail_s = {c.tail_s:g} s): the model's "
                f"slowest modes need about {need:.3g} s after the command rests, plus hold_after_rest_s; with a "
                f"tail of {need + c.hold_after_rest_s:.3g} s or more the final value is fixed and the settling judged")
        self.reference = ref
        #: the design's command u* (y* = G u* for the reference "model")
        self.design_command = u0
        self._basis_base = None
        #: the first trial's command: the design's, or with the basis law its held base (:attr:`basis_base`)
        self.initial_command = self.basis_base if c.update_law == "basis" else u0
        self.alpha = safe_step(self.dmodel) if c.alpha is None else float(c.alpha)
        self.trial = 0
        self.command = self.initial_command.copy()
        self.history: list[TrialSummary] = []
        law = c.law if c.update_law != "gradient" else LearningLaw(method="gradient", alpha=self.alpha)
        try:
            self.updater = CommandUpdate(self.dmodel, ref, hold_from=self.hold_from, target=c.length_m,
                                         epsilon=c.epsilon_m, law=law, limits=c.drive_limits,
                                         final_value=c.final_value, command=self.initial_command,
                                         basis_window=self.basis_window if c.update_law == "basis" else None)
        except BasisError as exc:
            raise LearningError(str(exc)) from None
        self.last_update = None
        #: the basis law's update (theta and its functions; None for the other laws)
        self.basis_law: BasisUpdate | None = self.updater.basis_law

    @property
    def basis_held(self) -> bool:
        """Whether the basis law's command is made to rest at the trial's end (:attr:`basis_base`,
        :attr:`basis_window`): not when ``final_value`` is "free", the trial has no hold or there is no design
        (zero input rests already)."""
        c = self.config
        return c.final_value != "free" and self.hold_from is not None and c.initial != "zero"

    @property
    def basis_window(self) -> np.ndarray | None:
        """The basis law's rest window (:func:`ffcore.basis.rest_window`) from y*'s rest to the hold; None when not
        :attr:`basis_held`."""
        return rest_window(self.samples, rest=self.rest, hold=self.hold_from) if self.basis_held else None

    @property
    def basis_base(self) -> np.ndarray:
        """The basis law's base command u* [m]: the design's with the model's final value from the hold
        (:func:`ffcore.trial_update.held_command`), so that u* + Phi theta rests at the trial's end; the design's
        itself when not :attr:`basis_held`. Computed whatever the law (the native controller's law may change at
        run time), once."""
        if self._basis_base is None:
            self._basis_base = self.design_command if not self.basis_held else held_command(
                self.dmodel, self.design_command, self.reference, hold_from=self.hold_from,
                target=self.config.length_m).command
        return self._basis_base

    @property
    def theta(self) -> np.ndarray | None:
        """The basis law's coefficients of :attr:`command` (None for the other laws)."""
        return None if self.basis_law is None else self.basis_law.theta

    def set_theta(self, theta) -> None:
        """Set the basis law's coefficients and the command they give (u* + Phi theta)."""
        if self.basis_law is None:
            raise LearningError(f"theta belongs to the basis law; this session's law is {self.config.update_law!r}")
        th = np.asarray(theta, dtype=float)
        if th.shape != self.basis_law.theta.shape or not np.all(np.isfinite(th)):
            raise LearningError(f"theta has shape {th.shape}; expected {self.basis_law.theta.shape} finite values "
                                f"(the functions {self.basis_law.basis.names})")
        self.basis_law.theta = th.copy()
        self.basis_law.history = [th.copy()]
        self.command = self.initial_command + self.basis_law.basis.correction(th)

    @property
    def samples(self) -> int:
        return self.reference.size

    @property
    def dt(self) -> float:
        return self.dmodel.dt

    def finish_trial(self, output, *, explicit_hold_samples: int = 0) -> TrialSummary:
        """Record the trial just played (its measured output) and prepare the next command.

        `output` covers the trial (:attr:`samples` samples) or more: a longer
        record is the final command played on (an explicit hold check of its
        last `explicit_hold_samples` samples, or simply a longer trial); the
        settling time and the hold check use all of it, the law the trial's
        samples. The outcome (warnings, the hold check) is :attr:`last_update`.
        """
        y = np.asarray(output, dtype=float)
        if y.ndim != 1 or y.size < self.samples:
            raise LearningError(f"trial output has {y.size} samples; expected at least {self.samples}")
        window = y[:self.samples]
        tr = tracking(window, self.reference)
        st = settling(y, self.config.length_m, self.config.epsilon_m, self.dt, start=first_applied(self.command))
        out = self.updater(self.command, y, explicit_hold_samples=explicit_hold_samples,
                           what=f"the trial {self.trial + 1} command")
        summary = TrialSummary(self.trial, st.time_s, tr.max_abs_error_m, tr.rms_error_m,
                               float(np.linalg.norm(window - self.reference)), float(np.max(np.abs(out.du))),
                               holds=bool(out.hold.holds and st.time_s is not None),
                               needed_tail_s=out.hold.needed_tail_s)
        self.history.append(summary)
        self.command = out.command
        self.last_update = out
        self.trial += 1
        return summary

    def update(self, error, *, output=None) -> np.ndarray:
        """The correction du [m] the session's law computes from the error y - y* of a trial (the tail fixed
        or held as the session's final value says; the final-value change itself is :attr:`updater`'s).

        The basis law also advances its theta (it is the law's state); its instrumental-variable
        estimator uses the measured `output` y (default y* + error).
        """
        e = np.asarray(error, dtype=float)
        if self.basis_law is not None:
            try:
                return self.basis_law(e, output)[0]
            except BasisError as exc:
                raise LearningError(str(exc)) from None
        return np.asarray(self.updater._raw(e)[0], dtype=float)

    # ------------------------------------------------------------------ persistence
    def to_json(self) -> dict:
        out = {"schema": SCHEMA, "fingerprint": self.config.fingerprint(), "trial": self.trial,
               "command_m": self.command.tolist(), "history": [asdict(h) for h in self.history]}
        if self.basis_law is not None:
            out["theta"] = self.basis_law.theta.tolist()
        return out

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
        if session.basis_law is not None:
            _restore_theta(session, raw, command, str(path))
        session.command, session.trial, session.history = command, trial, history
        return session


#: how far the file's command may be from u* + Phi theta, relative to its largest sample (rounding of
#: another implementation's products, e.g. the native controller's)
THETA_RTOL = 1e-9


def _restore_theta(session: LearningSession, raw: dict, command: np.ndarray, path: str) -> None:
    """theta from the file, checked against its command (which must be u* + Phi theta)."""
    if "theta" not in raw:
        raise LearningStateError(f"learning-state file {path!r} is corrupt: the basis law's file has no 'theta'")
    try:
        theta = np.asarray(raw["theta"], dtype=float)
    except (TypeError, ValueError) as exc:
        raise LearningStateError(f"learning-state file {path!r} is corrupt: theta: {exc}") from None
    names = session.basis_law.basis.names
    if theta.shape != (len(names),) or not np.all(np.isfinite(theta)):
        raise LearningStateError(f"learning-state file {path!r} is corrupt: theta has shape {theta.shape}, expected "
                                 f"({len(names)},) finite values (the functions {names})")
    expected = session.initial_command + session.basis_law.basis.correction(theta)
    gap = float(np.max(np.abs(command - expected)))
    if gap > THETA_RTOL * max(float(np.max(np.abs(expected))), 1e-12):
        raise LearningStateError(f"learning-state file {path!r} does not fit this basis law: its command is "
                                 f"{gap:.3g} m from u* + Phi theta of its theta; expected that sum to rounding "
                                 "(the file is corrupt, or was written from another base command u*: another "
                                 "design, or ffcore before the basis law's u* rested at the trial's end); start "
                                 "a new campaign with another learning-state file")
    session.basis_law.theta = theta
