"""The master with plants ffcore did not write: the Modelica Association's Reference FMUs (issue 12, item 5).

``<shared>/fmus`` holds them prebuilt (FMI 2.0 and 3.0); the tests skip with the reason where
absent. Feedthrough (y = u) is sampled by the master as y[k] = u[k - 1]: its model file
(tests/data/feedthrough.json) states exactly that, a unit static gain behind one sample of
delay, so the references are closed forms: with the default design (aci, y* = G u*) trial 0
tracks exactly; from zero input (y* = y_des delayed one sample) one gradient step with
alpha = 1 / K^2 = 1 removes the error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ffc.cosim import CosimSetup, FMUError, inspect_fmu, run_trials

from conftest import require_shared

DATA = Path(__file__).resolve().parent / "data"
FEEDTHROUGH_IO = {"plant_input": "Float64_continuous_input", "plant_output": "Float64_continuous_output"}
CONTROLLERS = ["ILCController", "ILCControllerNative"]


def reference_fmu(fmi: str, name: str) -> Path:
    path = require_shared(f"the Reference FMU {name}.fmu (FMI {fmi})") / "fmus" / f"reference-fmi{fmi}" / f"{name}.fmu"
    if not path.is_file():
        pytest.fail(f"the Reference FMU {path} is missing from the shared folder")
    return path


def controller(fmu_dir, name, tmp_path, params):
    """The controller FMU for `params`: the Python one takes them at run time; the native one bakes the
    model, the move and the initial design at generation, so it is generated for them here."""
    path = fmu_dir / f"{name}.fmu"
    if not path.is_file():
        pytest.skip(f"{name}.fmu was not built (no C compiler: conftest.fmu_dir builds the native FMUs where one is found)")
    if name != "ILCControllerNative":
        return path
    from ffc.native.controller import export_native_controller

    baked = {k: v for k, v in params.items() if k not in ("model_file", "learning_state_file")}
    out = tmp_path / f"native-{len(list(tmp_path.glob('native-*')))}" / f"{name}.fmu"
    out.parent.mkdir()
    return export_native_controller(out, model_file=params["model_file"], parameters=baked)


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("fmi", ["2", "3"])
def test_feedthrough_plant_converges_within_two_trials(fmu_dir, tmp_path, fmi, name):
    plant = reference_fmu(fmi, "Feedthrough")
    model = {"model_file": str(DATA / "feedthrough.json")}
    params = {**model, "learning_state_file": str(tmp_path / "a.json")}
    exact = CosimSetup.load(plant, controller(fmu_dir, name, tmp_path, params), **FEEDTHROUGH_IO,
                            controller_params=params)
    (t0,) = run_trials(exact, 1, progress=lambda _m: None)
    assert t0.max_abs_error_m <= 1e-15 and t0.settle_s is not None       # y = G u* exactly
    np.testing.assert_array_equal(t0.position[1:], t0.command[:-1])      # y[k] = u[k - 1]
    assert t0.position[0] == 0.0

    params = {**model, "design": "zero", "reference": "shifted", "learning_state_file": str(tmp_path / "b.json")}
    learn = CosimSetup.load(plant, controller(fmu_dir, name, tmp_path, params), **FEEDTHROUGH_IO,
                            controller_params=params)
    first, second = run_trials(learn, 2, progress=lambda _m: None)
    assert first.max_abs_error_m == pytest.approx(500e-6)                # nothing moves on zero input
    assert second.max_abs_error_m < 1e-6 and second.settle_s is not None  # converged at trial 1


def test_array_variables_are_refused_before_the_first_step(fmu_dir):
    plant = reference_fmu("3", "StateSpace")
    with pytest.raises(FMUError, match=r"variable 'u' is an array \(u\[3\]\)"):
        CosimSetup.load(plant, fmu_dir / "ILCController.fmu", plant_input="u", plant_output="y")
    with pytest.raises(FMUError, match=r"variable 'y' is an array \(y\[3\]\)"):
        inspect_fmu(plant, role="plant", outputs=["y"])


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_plant_without_a_real_input_is_refused(fmu_dir, fmi):
    plant = reference_fmu(fmi, "Dahlquist")
    with pytest.raises(FMUError, match="has no variable 'command_m'"):
        CosimSetup.load(plant, fmu_dir / "ILCController.fmu")
    with pytest.raises(FMUError, match="'k' must be a Real input; it is a .* parameter"):
        CosimSetup.load(plant, fmu_dir / "ILCController.fmu", plant_input="k", plant_output="x")
