"""StagePlant: the built-in physical stage of ffcore as an FMI 2.0 co-simulation FMU.

Thin slave: every computation is ffcore.plant (its compiled engine where this
machine has a C compiler: the engine's C source travels in resources/ffcore/engine
and is compiled at first use into the user's cache). Input ``command_m``; outputs
``position_m`` (measured) and ``velocity_m_s``; parameters: the model file
(the paper's stage, shipped in resources, by default), every parameter of
ffcore.plant.PlantParams under its own name, and ``linear`` (Boolean): the
identified model itself, friction, mismatch and delay off whatever those
parameters say (quantization and noise kept; PlantParams.identified_model). Exact for any communication step
(the plant is). Get/set FMU state covers the whole internal state.
"""

from __future__ import annotations

import math
import os

from pythonfmu.enums import Fmi2Status

from ffcore_fmu_base import DeterministicSlave

from ffcore import ContinuousModel, load_model
from ffcore.errors import FFCoreError
from ffcore.plant import HARDWARE_LIKE, PARAM_INFO, PhysicalPlant, PlantParams
from ffcore.spec import PLANT_INPUT, PLANT_LINEAR_SWITCH, PLANT_OUTPUT, PLANT_VARIABLES, PLANT_VELOCITY

class StagePlant(DeterministicSlave):
    description = "ffcore built-in servo stage: identified model (Wen & Potsaid, Table I) plus friction and mismatch"
    author = "ffcore"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for v in PLANT_VARIABLES:  # the interface table (ffcore.spec), shared with the native FMU
            setattr(self, v.name, v.start)
            self.declare(v.name, v.type, v.causality, v.description, unit=v.unit)
        for name in PlantParams.names():
            setattr(self, name, getattr(HARDWARE_LIKE, name))
        for name in PlantParams.names():
            unit, doc = PARAM_INFO[name]
            self.declare(name, "Integer" if unit is None else "Real", "parameter", doc, unit=unit)
        self._state = None
        self._plant = None
        self._rng = None
        self._failed = None  # where a step failed after the state had moved (do_step refuses to go on)

    # ------------------------------------------------------------------ lifecycle
    def exit_initialization_mode(self):
        try:
            values = {n: getattr(self, n) for n in PlantParams.names()}
            values["noise_seed"] = int(values["noise_seed"])
            params = PlantParams(**values)
            if getattr(self, PLANT_LINEAR_SWITCH):  # the identified model itself (ffc learn --linear)
                params = params.identified_model()
            path = self.model_file or os.path.join(self.resources, "models", "wen_potsaid_2004.json")
            if self.model_file and not os.path.isabs(path):
                path = os.path.join(self.resources, path) if not os.path.exists(path) else path
            self._plant = PhysicalPlant(ContinuousModel.from_data(load_model(path)), params)
        except FFCoreError as exc:
            self.fail(f"StagePlant: {exc}")
        self._state = self._plant.start()
        self._failed = None
        self._rng = self._plant.noise_generator(int(self.trial))
        self._measured = params.noise_std_m > 0 or params.quantization_m > 0
        self._publish()

    def do_step(self, current_time, step_size):
        if self._failed is not None:  # the plant stepped into the failure: no step from there
            self.log(f"StagePlant at t = {current_time!r} s: refused, an earlier step failed ({self._failed}); "
                     "restore a state saved before it", Fmi2Status.error)
            return False
        try:
            self._state.advance(getattr(self, PLANT_INPUT), step_size)
        except FFCoreError as exc:  # a non-finite state or output, a step past the clock's range
            self.log(f"StagePlant at t = {current_time!r} s: {exc}", Fmi2Status.error)
            if not all(map(math.isfinite, self._state.outputs())):  # it stepped (a refused step changes nothing)
                self._failed = f"at t = {current_time!r} s"
            return False  # pythonfmu returns fmi2Discard (it has no fmi2Error but an exception's fmi2Fatal)
        self._publish()
        return True

    def _publish(self):
        y, v = self._state.outputs()
        setattr(self, PLANT_OUTPUT, float(self._plant.measure(y, rng=self._rng)[0]) if self._measured else y)
        setattr(self, PLANT_VELOCITY, v)

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_plant_state"] = None if self._state is None else self._state.snapshot()
        state["_rng"] = None if self._rng is None else self._rng.bit_generator.state
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        snap, rng = state.pop("_plant_state", None), state.pop("_rng", None)
        super()._set_fmu_state(state)
        if snap is not None:
            if self._plant is None:
                self.exit_initialization_mode()
            self._state.restore(snap)
            self._failed = None
        if rng is not None:
            self._rng.bit_generator.state = rng
