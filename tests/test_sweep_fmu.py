"""Vendor-FMU sweeps in local processes: a vendor FMU that fails or kills its process does not stop the sweep."""

import json
import math
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("fmpy")

from ffc.fmus import build_script  # noqa: E402
from ffc.sweep import Overrides, load_spec, run_sweep  # noqa: E402

from conftest import VENDOR  # noqa: E402

CRASHING_SLAVE = '''
import os

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class CrashServo(Fmi2Slave):
    """A first-order servo (500 Hz) whose process dies in doStep when crash > 0 (a vendor binary's segfault)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.ref = 0.0
        self.pos = 0.0
        self.crash = 0.0
        self.register_variable(Real("ref", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("pos", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact))
        self.register_variable(Real("crash", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        if self.crash > 0:
            os._exit(3)
        a = 2 * 3.141592653589793 * 500.0
        self.pos += (1 - 2.718281828459045 ** (-a * step_size)) * (self.ref - self.pos)
        return True
'''


def test_a_case_whose_fmu_kills_the_worker_is_recorded_and_the_sweep_goes_on(fmu_dir, tmp_path):
    src = tmp_path / "crash_servo_slave.py"
    src.write_text(CRASHING_SLAVE)
    fmu = build_script(src, tmp_path, name="CrashServo")
    model = tmp_path / "first_order.json"
    model.write_text(json.dumps({"schema": "ffcore.model/1", "name": "first-order-500hz",
                                 "poles_rad_s": [-2 * math.pi * 500.0], "zeros_rad_s": [], "dc_gain": 1.0}))
    spec = load_spec(None, Overrides(params=["crash=0,1,0.5", "design=aci,zpetc"],
                                     settings={"iterations": 1, "tail_s": 3e-3, "hold_after_rest_s": 1.5e-3},
                                     fmu=str(fmu), controller=str(fmu_dir / "ILCController.fmu"),
                                     plant_input="ref", plant_output="pos", model=str(model)))
    res = run_sweep(spec, tmp_path / "out", workers=2)
    assert len(res.rows) == 6
    for r in res.rows:
        if r["values"]["crash"] > 0:
            assert r["outcome"] == "failed" and r["error_type"] == "WorkerDied", r
        else:
            assert r["outcome"] in ("settled", "not settled") and r["trials"] == 2, r
    assert (tmp_path / "out" / "results.csv").read_text().count("WorkerDied") == 4


def test_a_vendor_fmu_that_fails_fatally_leaves_the_process_sound(fmu_dir, tmp_path):
    """Regression: freeing a pythonfmu instance after fmi2Fatal corrupted the heap, and a later garbage
    collection segfaulted the process (seen in a sweep's own process with --workers 1)."""
    code = textwrap.dedent(f"""
        import gc
        from ffc.sweep import Overrides, load_spec, run_case
        spec = load_spec(None, Overrides(
            params=["mass=-1,0.5", "coulomb=0,5"], settings={{"iterations": 1, "tail_s": 3e-3, "hold_after_rest_s": 1.5e-3}},
            fmu={str(fmu_dir / "AcmeServo.fmu")!r}, controller={str(fmu_dir / "ILCController.fmu")!r},
            plant_input="pos_ref", plant_output="pos_enc", model={str(VENDOR / "acme_servo_model.json")!r}))
        outcomes = []
        for case in spec.cases():
            outcomes.append(run_case(case)["outcome"])
            gc.collect()
        print(outcomes)
    """)
    out = subprocess.run([sys.executable, "-X", "faulthandler", "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().startswith("['failed', 'failed', ")
