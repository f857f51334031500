"""``ffc identify``: sweep through the co-simulation master, ERA, files and figures.

Reference numbers are Table I of Wen & Potsaid (tests/conftest.py literals),
never the model file the plant FMU ships. Every run goes through a built FMU
(fixture ``fmu_dir``) and the fmpy master; records are kept short (measured:
about 1 s of FMU time per 30 k steps on this machine, ~6 k steps/s with friction).
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import TABLE_I_DC, table_i_roots
from ffc.cli import main
from ffc.cosim import CosimSetup, run_trials
from ffc.csvio import read_columns
from ffcore import ContinuousModel, load_model
from ffcore.excitation import multisine

#: the built-in plant as the identified model itself (the FMU's switch): exactly Table I
LINEAR = ["linear=true"]
WEAK_MODES_HZ = (6943.6, 11458.0)  # Table I: zeta 1.82 % and 0.35 %


def plant_args(params):
    return [a for p in params for a in ("--plant-param", p)]


def identify(*args):
    return main(["identify", *map(str, args), "--quiet"])


def table_i_response(f_hz):
    """G(j 2 pi f) from Table I's poles and zeros, scaled to its DC gain 0.9665 (independent of ffcore)."""
    poles, zeros = table_i_roots()
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    g = np.prod(s[:, None] - zeros[None, :], axis=1) / np.prod(s[:, None] - poles[None, :], axis=1)
    g0 = np.prod(-zeros) / np.prod(-poles)
    return TABLE_I_DC * g / g0.real


def upper(roots):
    return [r for r in roots if r.imag >= 0]


def nearest(roots, target):
    roots = np.asarray(roots)
    return roots[np.argmin(np.abs(roots - target))]


def model(path):
    return ContinuousModel.from_data(load_model(path))


# --------------------------------------------------------------------------- Table I through the FMU


def test_linear_plant_fmu_recovers_table_i(fmu_dir, tmp_path, capsys):
    out = tmp_path / "stage.json"
    assert identify(fmu_dir / "StagePlant.fmu", "--out", out, *plant_args(LINEAR), "--periods", 2,
                    "--order", 10, "--band", "100:15000") == 0
    summary = capsys.readouterr().out
    assert "ERA order 10" in summary and "suggests 10" in summary
    for suffix in ("_frf.csv", "_fig03_bode.png", "_fig04_step_27um.png"):
        assert (tmp_path / f"stage{suffix}").stat().st_size > 1000
    assert not (tmp_path / "stage_partial.csv").exists()  # removed on success

    m = model(out)
    poles, zeros = table_i_roots()
    assert m.poles.size == 10 and m.zeros.size == 9
    for p in upper(poles):  # every pole's natural frequency within 1 %
        assert abs(abs(nearest(m.poles, p)) / abs(p) - 1) < 0.01
    record = load_model(out).identification
    seen = [complex(c["re"], c["im"]) for c in record["zero_confidence"] if c["confident"]]
    assert len(seen) == 5  # all 9 zeros (4 pairs + 1 real) are confident in noise-free data
    for z in upper(zeros):
        assert abs(nearest(seen, z) - z) / abs(z) < 0.01
    assert int(np.sum(m.zeros.real > 0)) == 7

    f = np.linspace(100.0, 15e3, 3000)
    ratio = m.freqresp(f) / table_i_response(f)
    assert np.max(np.abs(np.abs(ratio) - 1)) < 0.01
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 2.0

    assert record["source"] == "fmu" and record["plant_fmu"] == "StagePlant.fmu"
    assert record["input"] == "command_m" and record["output"] == "position_m"
    assert record["excitation"]["amplitude"] == 500e-6 and record["excitation"]["band_hz"] == [0.0, 50e3]
    assert record["report_band_hz"] == [100.0, 15000.0] and record["order"] == 10
    assert record["plant_params"]["linear"] == "true" and len(record["hankel_singular_values"]) >= 20
    assert record["model_fit_error_max"] < 1e-6  # the saved model, re-sampled, against the measurement

    frf = read_columns(tmp_path / "stage_frf.csv", ["f_hz", "magnitude", "phase_deg", "coherence", "real", "imag"])
    assert frf["f_hz"].size == 4096 and np.all(frf["coherence"] > 0.999)


def test_noise_40db_frf_within_5_percent_where_coherent(fmu_dir, tmp_path, d100):
    # 40 dB SNR: sigma = rms(y) / 100, y the noise-free response to the same sweep (computed in-process)
    P, K = 4096, 64
    exc = multisine((0.0, 50e3), amplitude=500e-6, sample_rate_hz=100e3, period_samples=P, n_periods=K)
    sigma = float(np.sqrt(np.mean(d100.simulate(exc.u)[P:] ** 2))) / 100
    out = tmp_path / "noisy.json"
    assert identify(fmu_dir / "StagePlant.fmu", "--out", out,
                    *plant_args(LINEAR + [f"noise_std_m={sigma!r}", "noise_seed=7"]),
                    "--periods", K, "--period-samples", P, "--order", 10, "--band", "100:15000") == 0
    frf = read_columns(tmp_path / "noisy_frf.csv")
    trusted = frf["coherence"] > 0.9
    band = (frf["f_hz"] >= 100) & (frf["f_hz"] <= 15e3)
    assert 0.8 < trusted[band].mean() < 0.99  # the noise is felt: the notches and the top of the band drop out
    f = frf["f_hz"][trusted]
    err = np.abs(model(out).freqresp(f) / table_i_response(f) - 1)
    assert np.max(err) < 0.05
    poles, _ = table_i_roots()
    for p in upper(poles):
        assert abs(abs(nearest(model(out).poles, p)) / abs(p) - 1) < 0.01


def test_friction_plant_close_to_table_i_except_near_weak_modes(fmu_dir, tmp_path):
    """Default plant (friction, +2 % / x1.5 damping on the 7 kHz mode, 2 us delay), as the paper's hardware."""
    out = tmp_path / "hw.json"
    assert identify(fmu_dir / "StagePlant.fmu", "--out", out, "--periods", 2, "--period-samples", 4096,
                    "--order", 10, "--band", "100:15000", "--compare", "paper", "--bootstrap", 5) == 0
    m = model(out)
    poles, _ = table_i_roots()
    for p in upper(poles):
        assert abs(abs(nearest(m.poles, p)) / abs(p) - 1) < 0.02
    # the identification sees the plant's shifted weak mode, not Table I's
    mode = nearest(m.poles, 2j * np.pi * 6943.6 * 1.02)
    assert abs(abs(mode) / (2 * np.pi * 6943.6 * 1.02) - 1) < 0.005
    assert -mode.real / abs(mode) == pytest.approx(1.5 * 0.0182, rel=0.1)
    assert load_model(out).dc_gain == pytest.approx(TABLE_I_DC, rel=0.01)

    f = np.linspace(100.0, 15e3, 6000)
    mag = np.abs(np.abs(m.freqresp(f) / table_i_response(f)) - 1)
    assert np.max(mag[f <= 5e3]) < 0.03  # close below the weak modes
    for fm in WEAK_MODES_HZ:  # and far off right at them
        near = np.abs(f / fm - 1) < 0.05
        assert np.max(mag[near]) > 0.25
    assert (tmp_path / "hw_fig03_bode.png").stat().st_size > 1000
    assert (tmp_path / "hw_fig04_step_27um.png").stat().st_size > 1000


# --------------------------------------------------------------------------- a vendor servo, end to end


def test_vendor_servo_identify_design_learn(fmu_dir, tmp_path, capsys):
    """README example: identify AcmeServo.fmu, design from the model, learn by co-simulation."""
    servo, ctl = fmu_dir / "AcmeServo.fmu", fmu_dir / "ILCController.fmu"
    acme = tmp_path / "acme.json"
    # its PD loop runs at 20 kHz: sample it there (at 100 kHz its sampler aliases the multisine lines)
    assert identify(servo, "--input", "pos_ref", "--output", "pos_enc", "--sample-rate", 20e3,
                    "--period-samples", 2048, "--periods", 4, "--relative-degree", 2, "--band", "0:2000",
                    "--out", acme) == 0
    data = load_model(acme)
    assert data.identification["order"] == data.identification["suggested_order"] == 2
    (p,) = upper(model(acme).poles)  # the nominal loop: 300 Hz, zeta 0.7 (tests/vendor/acme_servo_slave.py)
    assert abs(p) / (2 * np.pi) == pytest.approx(300.0, rel=0.05)
    assert -p.real / abs(p) == pytest.approx(0.70, abs=0.03)
    # dropping ERA's zero (relative degree 2) costs the saved model the sampling delay's phase, and it says so
    assert data.identification["model_fit_error_max"] > 2 * data.identification["fit_error_max"]
    capsys.readouterr()
    assert main(["design", "--model", str(acme), "--length", "200e-6", "--a-max", "200", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["feedforward"]["aci"]["settle_s"] < 2.5e-3

    def learn(model_file, name):
        setup = CosimSetup.load(servo, ctl, plant_input="pos_ref", plant_output="pos_enc", controller_params={
            "learning_state_file": str(tmp_path / f"{name}.state"), "model_file": str(model_file),
            "length_m": 200e-6, "a_max_m_s2": 200.0, "tail_s": 5e-3})
        return [r.settle_s for r in run_trials(setup, 3, progress=lambda _m: None)]

    identified = learn(acme, "identified")
    nominal = learn(os.path.join(os.path.dirname(__file__), "vendor", "acme_servo_model.json"), "nominal")
    assert identified[0] is None  # the feedforward alone misses the 1 um band (friction)
    assert identified[1] is not None and identified[2] is not None and identified[2] < 2.0e-3
    assert nominal[2] is not None and identified[2] <= nominal[2] + 0.05e-3


# --------------------------------------------------------------------------- records, interruption, bad input


def test_measured_record_random_input(tmp_path, d100):
    u = np.random.default_rng(3).normal(0.0, 100e-6, 100_000)
    t = np.arange(u.size) / 100e3
    path = tmp_path / "rec.csv"
    path.write_text("time_s,u,y\n" + "\n".join(f"{a!r},{b!r},{c!r}" for a, b, c in
                                                zip(t.tolist(), u.tolist(), d100.simulate(u).tolist())))
    out = tmp_path / "rec_model.json"
    assert identify("--data", path, "--input", "u", "--output", "y", "--out", out, "--order", 10,
                    "--bootstrap", 0) == 0
    record = load_model(out).identification
    assert record["source"] == "data" and record["frf_route"].startswith("non-periodic input: Welch H1")
    poles, _ = table_i_roots()
    for p in upper(poles):
        assert abs(abs(nearest(model(out).poles, p)) / abs(p) - 1) < 0.01
    assert (tmp_path / "rec_model_fig04_step_27um.png").exists()  # Fig. 4 from the data's own impulse response


def test_interrupted_sweep_keeps_its_record(fmu_dir, tmp_path):
    out = tmp_path / "long.json"
    partial = tmp_path / "long_partial.csv"
    P = 4096
    proc = subprocess.Popen([sys.executable, "-m", "ffc", "identify", str(fmu_dir / "StagePlant.fmu"), "--out",
                             str(out), *plant_args(LINEAR), "--period-samples", str(P), "--periods", "500"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # wait for 1 settling + 2 measured periods on disk
            if partial.exists() and partial.read_text().count("\n") > 3 * P + 20:
                break
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert f"the partial record is kept in {partial}" in err and "Traceback" not in err
    assert not out.exists() and not (tmp_path / "long_frf.csv").exists()
    rows = read_columns(partial, ["time_s", "input", "output"])
    assert 3 * P <= rows["time_s"].size < 500 * P and np.all(np.isfinite(rows["output"]))
    # the kept record identifies on its own (whole periods; the header gives period and settling)
    again = tmp_path / "again.json"
    assert identify("--data", partial, "--out", again, "--order", 10, "--bootstrap", 0) == 0
    poles, _ = table_i_roots()
    for p in upper(poles):
        assert abs(abs(nearest(model(again).poles, p)) / abs(p) - 1) < 0.01


def _bad_csv(tmp_path):
    path = tmp_path / "nan.csv"
    u = np.sin(np.arange(64) * 0.3)
    y = 0.5 * u
    y[41] = np.nan
    path.write_text("time_s,input,output\n" + "\n".join(f"{k * 1e-5!r},{a!r},{b!r}"
                                                         for k, (a, b) in enumerate(zip(u.tolist(), y.tolist()))))
    return path


@pytest.mark.parametrize("case, expected", [
    ("band", ["--band 100:60000", "upper edge 60000.0 Hz is above the Nyquist frequency 50000.0 Hz"]),
    ("order", ["--order 10 needs", "at least 21 impulse-response samples", "--period-samples 16"]),
    ("nan", ["column 'output' has a non-finite value nan at line 43", "time_s = 0.00041"]),
    ("neither", ["give either PLANT.fmu or --data"]),
])
def test_bad_input_is_one_clear_line(case, expected, fmu_dir, tmp_path, capsys):
    plant = str(fmu_dir / "StagePlant.fmu")
    out = str(tmp_path / "m.json")
    args = {"band": [plant, "--band", "100:60000"], "order": [plant, "--order", "10", "--period-samples", "16"],
            "nan": ["--data", str(_bad_csv(tmp_path))], "neither": []}[case]
    assert identify(*args, "--out", out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(e in err for e in expected), err
    assert not any(tmp_path.glob("m*"))  # nothing written, not even a partial record


def test_diverging_fmu_is_stopped_and_its_record_kept(fmu_dir, tmp_path, capsys):
    out = tmp_path / "div.json"
    # the vendor servo with a negative velocity gain: unstable under the sweep
    code = identify(fmu_dir / "AcmeServo.fmu", "--input", "pos_ref", "--output", "pos_enc", "--sample-rate", 20e3,
                    "--period-samples", 1024, "--periods", 4, "--plant-param", "kd=-2e4", "--out", out)
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2
    assert "the output 'pos_enc' of plant FMU 'AcmeServo.fmu' reached" in err and "beyond --output-limit 5" in err
    assert "the plant diverges under the sweep" in err and "div_partial.csv" in err
    assert not out.exists() and (tmp_path / "div_partial.csv").exists()


def test_data_route_identifies_a_measured_record(tmp_path):
    """``ffc identify --data``: a measured record, no FMU, in a fresh interpreter."""
    code = f"""
import sys
import numpy as np
from scipy.signal import lfilter
from ffc.cli import main
u = np.random.default_rng(0).normal(size=4096)
y = lfilter([0.0, 0.2], [1.0, -0.8], u)  # y[k] = 0.8 y[k-1] + 0.2 u[k-1]: one real pole, DC gain 1
rows = "\\n".join(f"{{k / 1e4!r}},{{a!r}},{{b!r}}" for k, (a, b) in enumerate(zip(u.tolist(), y.tolist())))
open({str(tmp_path / 'r.csv')!r}, "w").write("time_s,input,output\\n" + rows)
assert main(["identify", "--data", {str(tmp_path / 'r.csv')!r}, "--out", {str(tmp_path / 'r.json')!r},
             "--period-samples", "256", "--order", "1", "--bootstrap", "0", "--quiet"]) == 0
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert load_model(tmp_path / "r.json").dc_gain == pytest.approx(1.0, rel=0.02)


def test_automatic_order_after_the_sweep_gives_a_model(paper_model, tmp_path, capsys):
    # what `ffc identify PLANT.fmu` (no --order) meets after its sweep of the hardware-like stage with Coulomb
    # friction off, and what its interruption hint (`--data MODEL_partial.csv`) meets: the fractional 2 us delay
    # puts the largest Hankel gap at 11, which has no continuous model; the automatic order is 10, not an error.
    # The record is the in-process stage (the StagePlant FMU runs the same ffcore.plant), in the partial format.
    from ffcore.plant import HARDWARE_LIKE, PhysicalPlant

    exc = multisine((0.0, 50e3), amplitude=500e-6, sample_rate_hz=100e3, period_samples=2048, n_periods=4,
                    settle_periods=1)
    y = PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(coulomb_n=0.0)).simulate(exc.u, 1e-5).position
    rec = tmp_path / "stage_partial.csv"
    rec.write_text("# period_samples: 2048\n# settle_periods: 1\ntime_s,input,output\n"
                   + "\n".join(f"{k * 1e-5!r},{a!r},{b!r}" for k, (a, b) in enumerate(zip(exc.u.tolist(), y.tolist()))))
    assert identify("--data", rec, "--band", "100:15000", "--bootstrap", 0, "--out", tmp_path / "s.json") == 0
    out = capsys.readouterr().out
    assert "ERA order 10 (largest singular-value gap suggests 11; order 11 has no usable model" in out
    m = load_model(tmp_path / "s.json")
    assert m.poles.size == 10 and m.identification["order"] == 10 and m.identification["suggested_order"] == 11
