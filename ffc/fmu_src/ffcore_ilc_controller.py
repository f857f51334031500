"""ILCController: ffcore's feedforward + iterative learning controller as an FMI 2.0 co-simulation FMU.

One co-simulation run is one trial. The controller plays its current command
(``command_m``), records the measured position (``position_m``) at every
sample, and when the trial's last sample is recorded it updates the command by
its update law (``update_law``: Algorithm 1, norm-optimal ILC or the basis law's
corrective filter; ffcore.session.LearningSession: the final value fixed, the
drive's limits enforced) and writes the learning-state file atomically. The
next run continues from that file. Stepped beyond the trial (a hold check,
``ffc cosim --hold``), it keeps playing the final value of the command it
played and reports y - y*_end as the tracking error. The native C controller
(``ILCControllerNative.fmu``, ffc/native) has the same variables and reads
and writes the same file: a campaign may switch between the two.

Step the FMU at its sample period ``sample_period_s``, starting at t = 0.
"""

from __future__ import annotations

import math
import os

from pythonfmu.enums import Fmi2Status

from ffcore_fmu_base import DeterministicSlave

import numpy as np

from ffcore import designs, load_model
from ffcore.errors import FFCoreError
from ffcore.session import FMU_PARAMETERS, LearningSession, SessionConfig, TrialSummary
from ffcore.spec import CONTROLLER_VARIABLES


class ILCController(DeterministicSlave):
    description = ("ffcore feedforward (Wen & Potsaid, Section II) with gradient ILC (Section III, Algorithm 1), "
                   "norm-optimal ILC or a corrective filter learned on a basis")
    author = "ffcore"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for v in CONTROLLER_VARIABLES:  # the interface table (ffcore.spec)
            setattr(self, v.name, v.start)
            description = v.description.format(designs=", ".join(designs.names())) if v.name == "design" \
                else v.description
            self.declare(v.name, v.type, v.causality, description, unit=v.unit)
        self._session = None
        self._k = 0
        self._y = None
        self._done = False

    def exit_initialization_mode(self):
        try:
            path = self.model_file or os.path.join(self.resources, "models", "wen_potsaid_2004.json")
            if not (self.sample_period_s > 0 and math.isfinite(self.sample_period_s)):
                self.fail(f"ILCController: sample_period_s = {self.sample_period_s!r} must be a positive number [s]")
            config = SessionConfig.from_fmu_parameters(load_model(path),
                                                       {name: getattr(self, name) for name in FMU_PARAMETERS})
            if self.learning_state_file:
                self._session = LearningSession.open(config, self.learning_state_file)
            else:
                self._session = LearningSession(config)
        except FFCoreError as exc:
            self.fail(f"ILCController: {exc}")
        self._k = 0
        self._y = [0.0] * self._session.samples
        self._done = False
        self._played = self._session.command.copy()
        self.trial = self._session.trial
        self.trial_samples = self._session.samples
        self.command_m = float(self._played[0])
        self.tracking_error_m = 0.0
        self.max_abs_error_m = 0.0

    def do_step(self, current_time, step_size):
        s = self._session
        T = float(self.sample_period_s)
        if abs(step_size - T) > 1e-9 * T or abs(current_time - self._k * T) > 1e-6 * T:
            self.log(f"ILCController: stepped at t = {current_time!r} s by {step_size!r} s; expected sample "
                     f"{self._k} at t = {self._k * T!r} s by the sample period {T!r} s", Fmi2Status.error)
            return False
        k = self._k
        y = float(self.position_m)
        if k < s.samples:
            self._y[k] = y
            self.tracking_error_m = y - float(s.reference[k])
            self.max_abs_error_m = max(self.max_abs_error_m, abs(self.tracking_error_m))
        else:  # holding the played command's final value after the trial
            self.tracking_error_m = y - float(s.reference[-1])
        self._k += 1
        self.command_m = float(self._played[min(self._k, s.samples - 1)])
        if self._k == s.samples and not self._done:
            self._done = True
            try:
                summary = s.finish_trial(self._y)
                if self.learning_state_file:
                    s.save(self.learning_state_file)
            except (FFCoreError, OSError) as exc:
                self.log(f"ILCController: trial {s.trial} could not be completed: {exc}", Fmi2Status.error)
                return False
            settle = "not settled" if summary.settle_s is None else f"{summary.settle_s * 1e3:.3f} ms"
            self.log(f"ILCController: trial {summary.trial} done: max |y - y*| {summary.max_abs_error_m:.3g} m, "
                     f"settling {settle}", Fmi2Status.ok)
            # notes, not FMI warnings: what the hold check and the limits said about the learning (ffc cosim
            # reports them as warnings from its own judgement), not a problem of this FMU's calls
            for text in s.last_update.warnings:
                self.log(f"ILCController: trial {summary.trial}: note: {text}", Fmi2Status.ok)
        return True

    def terminate(self):
        if self._session is not None and not self._done:
            self.log(f"ILCController: terminated after {self._k} of {self._session.samples} samples; "
                     "the trial is incomplete and the command was not updated", Fmi2Status.warning)

    # the FMU state: the session's command and the trial record
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        s = self._session
        state["_ctl"] = None if s is None else {
            "k": self._k, "y": list(self._y), "done": self._done, "trial": s.trial,
            "command": s.command.tolist(), "played": self._played.tolist(),
            "history": [h.__dict__ for h in s.history], "theta": None if s.theta is None else s.theta.tolist()}
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        ctl = state.pop("_ctl", None)
        super()._set_fmu_state(state)
        if ctl is not None:
            if self._session is None:
                self.exit_initialization_mode()
            self._k, self._y, self._done = int(ctl["k"]), list(ctl["y"]), bool(ctl["done"])
            self._session.trial = int(ctl["trial"])
            self._session.command = np.asarray(ctl["command"], dtype=float)
            self._played = np.asarray(ctl["played"], dtype=float)
            self._session.history = [TrialSummary(**h) for h in ctl["history"]]
            if ctl.get("theta") is not None:
                self._session.basis_law.theta = np.asarray(ctl["theta"], dtype=float)
