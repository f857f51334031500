"""ffc sweep on one machine: sweep files and flags, outcomes, streaming, resume, outputs, bad input."""

import json
import os
import pathlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ffc.common import Spec
from ffc.learning import run_learning
from ffc.sweep import Overrides, SweepError, load_spec, run_case, run_sweep
from ffc.sweep.store import RESULTS
from ffcore import load_model
from ffcore.ilc import ILCOptions
from ffcore.limits import DriveLimits, violation
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant
from ffcore.session import LearningSession, SessionConfig

from conftest import A_300G

# short trials and few iterations: a case takes about 0.1-0.2 s
QUICK = {"iterations": 2, "tail_s": 3e-3, "hold_after_rest_s": 1.5e-3}


def quick(*params, **kw):
    return load_spec(None, Overrides(params=list(params), settings=dict(QUICK), **kw))


ROOT = pathlib.Path(__file__).resolve().parent.parent


def run_ffc(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "ffc", *args], capture_output=True, text=True, cwd=cwd, env=env)


# ---------------------------------------------------------------------- the population
def test_sweep_file_and_flags(tmp_path):
    model = load_model()
    (tmp_path / "stage.json").write_text(json.dumps(model.to_json()))
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent("""
        [sweep]
        model = "stage.json"
        [settings]
        design = "zpetc"
        iterations = 3
        [plant]
        stribeck_n = 1.5
        [params]
        coulomb_n = "0:12:4"
        mode_frequency_shift = [-0.02, 0.02]
        design = ["aci", "zpetc"]
    """))
    spec = load_spec(f, Overrides(params=["mode_frequency_shift=0.0,0.01,0.02"], settings={"iterations": 1}))
    assert spec.swept == ("coulomb_n", "mode_frequency_shift", "design")
    assert spec.settings["iterations"] == 1                      # the flag wins over the file
    cases = spec.cases()
    assert len(cases) == 4 * 3 * 2
    c = cases[5]
    assert c.values == {"coulomb_n": 0.0, "mode_frequency_shift": 0.02, "design": "zpetc"}
    assert c.plant["coulomb_n"] == 0.0 and c.plant["stribeck_n"] == 1.5
    assert c.plant["servo_stiffness_n_m"] == HARDWARE_LIKE.servo_stiffness_n_m   # the hardware-like base
    assert c.settings["design"] == "zpetc" and c.settings["reference"] == "model"
    assert len({k.case_id for k in cases}) == len(cases)
    assert load_spec(f).cases()[0].case_id == load_spec(f).cases()[0].case_id


@pytest.mark.parametrize("params, extra, message", [
    (["frobnicate=1:2:3"], {}, "'frobnicate' is unknown; valid names: plant parameters ['coulomb_n', 'stribeck_n'"),
    (["frobnicate=1"], {}, "settings ['design', 'reference'"),
    (["iterations=1,2"], {}, "'iterations' is unknown"),
    (["coulomb_n=0:12:0"], {}, "count = 0 gives an empty range"),
    (["coulomb_n=12:0:3"], {}, "is empty; expected low < high"),
    (["coulomb_n="], {}, "empty range"),
    (["coulomb_n=1,,2"], {}, "a value in the list is empty"),
    (["coulomb_n=0:12"], {}, "a grid needs levels"),
    (["coulomb_n=-1,1"], {}, "coulomb_n = -1.0 is invalid"),
    (["design=aci,magic"], {}, "design = 'magic' is unknown"),
    (["noise_seed=0.5,1"], {}, "'0.5' is not an integer"),
    (["coulomb_n=0:12"], {"sampling": "lhs"}, "needs a number of samples"),
    (["coulomb_n=0,1"], {"sampling": "lhs", "samples": 4}, "only repeats cases"),
])
def test_bad_parameters_are_refused_before_anything_runs(params, extra, message):
    with pytest.raises(SweepError) as err:
        load_spec(None, Overrides(params=params, **extra)).cases()
    assert message in str(err.value)


def test_bad_sweep_files(tmp_path):
    f = tmp_path / "s.toml"
    for text, message in (('[sweeps]\nseed = 1\n', "unknown section [sweeps]"),
                          ('[sweep]\nsead = 1\n', "unknown key(s) ['sead'] in [sweep]"),
                          ('[plant]\nfriction = 1.0\n', "[plant] 'friction' is not a plant parameter"),
                          ('[params]\ncoulomb_n = []\n', "empty list"),
                          ('[params]\ncoulomb_n = {low = 1.0}\n', "expected {low = ..., high = ...[, count = N]}"),
                          ('[params\n', "is not valid TOML")):
        f.write_text(text)
        with pytest.raises(SweepError, match=None) as err:
            load_spec(f)
        assert message in str(err.value), (text, str(err.value))


def test_latin_hypercube_population_is_reproducible():
    a = load_spec(None, Overrides(params=["coulomb_n=0:12", "noise_seed=0:1000"], sampling="lhs", samples=5, seed=3))
    b = load_spec(None, Overrides(params=["coulomb_n=0:12", "noise_seed=0:1000"], sampling="lhs", samples=5, seed=3))
    c = load_spec(None, Overrides(params=["coulomb_n=0:12", "noise_seed=0:1000"], sampling="lhs", samples=5, seed=4))
    ids = [k.case_id for k in a.cases()]
    assert ids == [k.case_id for k in b.cases()] and ids != [k.case_id for k in c.cases()]
    assert all(isinstance(k.plant["noise_seed"], int) for k in a.cases())


# ---------------------------------------------------------------------- one case
def test_a_case_is_the_same_learning_run_as_ffc_learn(paper_model):
    """Consistency, not an oracle: a sweep case equals ffc.learning.run_learning (what `ffc learn` runs) on the
    same stage and settings (both reach the same ffcore loop; the numbers themselves are held against dense
    Algorithm 1 in test_learning_methods.py and test_reproduce.py)."""
    spec = load_spec(None, Overrides(settings={"iterations": 2}))
    row = run_case(spec.cases()[0])
    ref = run_learning("ref", Spec(500e-6, 1e-6, 2.0, A_300G, 100e3), load_model(),
                       PhysicalPlant(paper_model, HARDWARE_LIKE), profile_kind="trapezoid", initial="aci",
                       reference="model", options=ILCOptions(max_iterations=2), progress=lambda _m: None)
    its = ref.result.iterations
    assert row["trials"] == len(its) == 3
    for (settle, emax, erms, holds), it, hold in zip(row["history"], its, ref.holds):
        assert settle == it.settle_s and emax == it.max_abs_error_m and erms == it.rms_error_m
        assert holds == hold.holds


def test_a_case_honours_the_drive_limits(paper_model):
    """Issue 13 item 3 in the sweep: `limits` swept; refuse fails the case naming the sample, project is the run
    `ffc learn --du-max 3 --limits project` makes (ffc.learning.run_learning, whose commands are checked here)."""
    spec = load_spec(None, Overrides(params=["limits=refuse,project"], settings={"iterations": 2, "du_max_m_s": 3.0}))
    rows = {c.values["limits"]: run_case(c) for c in spec.cases()}
    refused = rows["refuse"]
    assert refused["outcome"] == "failed" and refused["error_type"] == "LimitError"
    # the refusal names the unlimited aci command's steepest sample (its finite differences from rest, here)
    u = LearningSession(SessionConfig(model=load_model())).initial_command
    slew = np.abs(np.diff(np.r_[0.0, u])) / 1e-5
    k = int(np.argmax(slew))
    assert f"sample {k}: slew = {slew[k]:.6g} m/s exceeds du_max_m_s = 3 m/s" in refused["error"]
    limits = DriveLimits(du_max_m_s=3.0, mode="project")
    ref = run_learning("ref", Spec(500e-6, 1e-6, 2.0, A_300G, 100e3), load_model(),
                       PhysicalPlant(paper_model, HARDWARE_LIKE), profile_kind="trapezoid", initial="aci",
                       reference="model", options=ILCOptions(max_iterations=2), limits=limits,
                       progress=lambda _m: None)
    for it in ref.result.iterations:
        assert violation(it.command, 1e-5, limits) is None
    row = rows["project"]
    assert row["outcome"] == "settled" and row["trials"] == 3
    assert [h[:3] for h in row["history"]] == [[it.settle_s, it.max_abs_error_m, it.rms_error_m]
                                               for it in ref.result.iterations]


def test_every_outcome_is_recorded_and_a_failing_case_does_not_stop_the_sweep(tmp_path):
    # alpha = 5 is far beyond 2 / ||G||^2: the divergence guard stops it; a damping scale of 100
    # makes the mode overdamped, which the plant refuses (ModelError) when the case builds it
    spec = quick("alpha=0,5", "mode_damping_scale=1,100")
    res = run_sweep(spec, tmp_path / "out", workers=2)
    by = {(r["values"]["alpha"], r["values"]["mode_damping_scale"]): r for r in res.rows}
    assert by[0.0, 1.0]["outcome"] == "settled" and by[0.0, 1.0]["settle_s"] < 0.9e-3
    d = by[5.0, 1.0]
    assert d["outcome"] == "diverged" and d["stopped"].startswith("diverging")
    assert d["history"][-1][1] > 2 * d["history"][0][1]
    for key in ((0.0, 100.0), (5.0, 100.0)):
        f = by[key]
        assert f["outcome"] == "failed" and f["error_type"] == "ModelError" and f["trials"] == 0
        assert "damping ratio" in f["error"]
    table = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(table) == 5 and "ModelError" in table[2]
    not_settled = run_case(quick("epsilon_m=1e-9").cases()[0])
    assert not_settled["outcome"] == "not settled" and not_settled["settle_s"] is None


# ---------------------------------------------------------------------- streaming and resume
def read_ids(folder):
    return [json.loads(line)["case_id"] for line in (folder / RESULTS).read_text().splitlines()]


def test_interrupted_local_sweep_resumes_to_the_same_table(tmp_path):
    spec = quick("coulomb_n=0:12:3", "mode_frequency_shift=-0.02,0.02")
    n = len(spec.cases())
    full = run_sweep(spec, tmp_path / "full", workers=2)
    assert full.ran == n

    seen = []

    def interrupt(row):
        seen.append(row["case_id"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    part = tmp_path / "part"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, part, workers=2, on_row=interrupt)
    ids = read_ids(part)
    assert ids[:2] == seen and len(ids) < n            # streamed as they finished
    assert not (part / "results.csv").exists()         # no table for an unfinished sweep

    again = run_sweep(spec, part, workers=2)
    assert again.skipped == len(ids) and again.ran == n - len(ids)
    assert (part / "results.csv").read_bytes() == (tmp_path / "full" / "results.csv").read_bytes()
    assert sorted(read_ids(part)) == sorted(c.case_id for c in spec.cases())   # every case once

    # a crash in the middle of writing a row: the cut line is dropped and its case runs again
    with open(part / RESULTS, "ab") as fh:
        fh.write(b'{"schema": "ffc.sweep-row/1", "case_id": "12')
    lines = (part / RESULTS).read_text().splitlines()
    last = json.loads(lines[-2])
    (part / RESULTS).write_text("\n".join(lines[:-2]) + "\n" + lines[-1])   # the last good row, cut
    third = run_sweep(spec, part, workers=1)
    assert third.dropped_lines == 1 and third.ran == 1 and third.rows[last["index"]]["case_id"] == last["case_id"]
    assert (part / "results.csv").read_bytes() == (tmp_path / "full" / "results.csv").read_bytes()



def test_parquet_table_holds_the_same_numbers_as_the_csv(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow not installed: the Parquet path is not tested")
    res = run_sweep(quick("coulomb_n=0,6", "design=aci,zpetc"), tmp_path, workers=1)
    t = pq.read_table(tmp_path / "results.parquet").to_pydict()
    assert t["case_id"] == [r["case_id"] for r in res.rows]
    assert t["design"] == ["aci", "zpetc"] * 2 and t["index"] == [0, 1, 2, 3]
    assert t["max_abs_error_m_2"] == [r["history"][2][1] for r in res.rows]
    assert t["settle_s"] == [r["settle_s"] for r in res.rows]


def test_another_sweep_in_the_same_folder_is_refused(tmp_path):
    run_sweep(quick("coulomb_n=0,6"), tmp_path, workers=1)
    with pytest.raises(SweepError, match="holds the results of another sweep"):
        run_sweep(quick("coulomb_n=0,12"), tmp_path, workers=1)


# ---------------------------------------------------------------------- the command
def test_ffc_sweep_end_to_end(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent("""
        [settings]
        iterations = 2
        tail_s = 3e-3
        hold_after_rest_s = 1.5e-3
        [params]
        coulomb_n = "0:12:2"
    """))
    r = run_ffc("sweep", str(f), "--param", "dc_gain_error=-0.01,0.01", "--workers", "2", "--out", "out",
                "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out"
    for name in ("results.csv", "report.md", "sweep.json", RESULTS, "figures/settling_distribution.png",
                 "figures/settling_heatmap.png", "figures/convergence_envelope.png"):
        assert (out / name).is_file(), name
    report = (out / "report.md").read_text()
    assert "Over 4 cases (a grid over coulomb_n, dc_gain_error" in report
    assert "settles within +-1 um in" in report and "| 2 |" in report
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["case_id", "index", "coulomb_n", "dc_gain_error"]
    assert {"settle_s_0", "max_abs_error_m_2", "rms_error_m_1", "outcome", "error_type"} <= set(header)
    again = run_ffc("sweep", str(f), "--param", "dc_gain_error=-0.01,0.01", "--out", "out", cwd=tmp_path)
    assert again.returncode == 0 and "4 already finished" in again.stderr and "0 run now" in again.stderr


def test_local_pool_needs_no_dask(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        from ffc.sweep import Overrides, load_spec, run_sweep
        spec = load_spec(None, Overrides(params=["coulomb_n=0,6"], settings={QUICK!r}))
        run_sweep(spec, {str(tmp_path)!r}, workers=2)
        print(sorted(m for m in ("dask", "distributed") if m in sys.modules))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("args, message", [
    (["--param", "friction=0:1:3"], "'friction' is unknown; valid names: plant parameters ['coulomb_n'"),
    (["--param", "coulomb_n=0:1:0"], "gives an empty range"),
    (["--param", "coulomb_n=0,1", "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"],
     "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9' within 1 s"),
])
def test_bad_input_exits_with_one_clear_line_and_runs_nothing(tmp_path, args, message):
    r = run_ffc("sweep", *args, "--out", str(tmp_path / "out"), "--quiet")
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out" / RESULTS).exists()


def test_retry_failed_runs_the_failed_cases_again(tmp_path):
    spec = quick("mode_damping_scale=1,100")
    first = run_sweep(spec, tmp_path, workers=1)
    assert [r["outcome"] for r in first.rows] == ["settled", "failed"]
    again = run_sweep(spec, tmp_path, workers=1, retry_failed=True)
    assert again.ran == 1 and again.skipped == 1
    assert [r["outcome"] for r in again.rows] == ["settled", "failed"]
    assert len(read_ids(tmp_path)) == 3          # the retried case's new row follows its old one; the last wins
