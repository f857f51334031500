"""ffc learn --method basis and lms: the learned filter file, its carry-over to another move, bad input.

Bad input exits with one line naming the value and what was expected, and leaves no file written.
"""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from ffc.cli import main


def run_ffc(*args):
    return subprocess.run([sys.executable, "-m", "ffc", *args], capture_output=True, text=True)


def test_learn_writes_the_filter_and_it_carries_over(tmp_path, capsys):
    out = tmp_path / "learned"
    assert main(["learn", "--method", "basis", "--iterations", "2", "--quiet", "--out", str(out)]) == 0
    f = json.loads((out / "basis_filter.json").read_text())
    assert f["schema"] == "ffcore.basis-filter/1" and f["names"][:2] == ["position", "velocity"]
    assert f["learned_on"]["length_m"] == 500e-6 and f["learned_on"]["initial"] == "aci"
    rows = np.genfromtxt(out / "iterations.csv", delimiter=",", names=True)
    assert rows["max_abs_error_m"][-1] < 1e-6 < rows["max_abs_error_m"][0]
    capsys.readouterr()

    def first_trial(*extra):
        assert main(["learn", "--iterations", "0", "--length", "250e-6", *extra]) == 0
        line = next(x for x in capsys.readouterr().err.splitlines() if "best iteration 0" in x)
        m = re.search(r"max \|y - y\*\| ([0-9.]+) um, settle ([0-9.]+) ms", line)
        return float(m.group(1)), float(m.group(2))

    carried = first_trial("--method", "basis", "--filter", str(out / "basis_filter.json"))
    plain = first_trial()
    assert carried[0] < 0.5 * plain[0] and carried[1] < plain[1]     # the learned filter, no trial on 250 um


def test_lms_plays_moves_and_writes_the_filter(tmp_path):
    out = tmp_path / "lms"
    assert main(["learn", "--method", "lms", "--iterations", "2", "--quiet", "--out", str(out)]) == 0
    rows = np.genfromtxt(out / "iterations.csv", delimiter=",", names=True)
    assert list(rows["iteration"]) == [0, 1, 2] and np.all(rows["alpha"] == 0.1)
    assert json.loads((out / "basis_filter.json").read_text())["learned_on"]["law"] == "lms (step 0.1)"


@pytest.mark.parametrize("args, message", [
    (["--method", "basis", "--basis", "derivatives,fir"],
     "the basis is rank-deficient on this trial's data: fir[+1] is redundant, its model response is within"),
    (["--method", "basis", "--basis", "derivatives,fir"], "a combination of position, velocity, acceleration"),
    (["--method", "basis", "--basis", "fir", "--taps", "5000"],
     "taps = 5000 is more than the 1084 samples of the trial; at most 1084"),
    (["--method", "lms", "--lms-step", "3"], "LMS step 3.0 is not below the stability bound 2 (mu < 2 / max_k"),
    (["--method", "basis", "--initial", "zero", "--basis", "command-fir"], "are zero (no model response"),
    (["--method", "basis", "--basis", "splines"], "expected comma-separated families of derivatives, fir"),
    (["--method", "basis", "--preview", "5"], "preview must be an integer in 0..2"),
    (["--basis", "fir"], "--basis belong to --method basis or lms, not gradient"),
    (["--method", "norm-optimal", "--weight", "0"], "--weight 0.0 must be positive for --method norm-optimal"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    try:
        status = main(["learn", "--iterations", "1", "--out", str(out), *args])
    except SystemExit as exc:          # refused by argparse, which prints its usage first
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, err
    assert message in err.strip().splitlines()[-1], err
    assert not out.exists() or not any(out.iterdir())     # no file (an empty folder at most)


def test_a_filter_of_another_basis_is_refused(tmp_path):
    from ffcore.basis import BasisSpec
    from ffcore.basis_ilc import BasisFilter

    spec = BasisSpec()
    path = BasisFilter(spec=spec, names=spec.names, theta=(0.0,) * len(spec.names), sample_rate_hz=100e3).save(
        tmp_path / "f.json")
    r = run_ffc("learn", "--method", "basis", "--basis", "derivatives,command-fir", "--iterations", "0",
                "--filter", str(path))       # the real process: exit status and one line
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "the filter's basis is derivatives with 3 taps" in r.stderr


def test_export_fmu_sets_the_basis_law_and_refuses_a_redundant_basis(tmp_path, capsys):
    from conftest import native_available

    if not native_available():
        pytest.skip("no C compiler to build the native controller")
    import zipfile

    fmu = tmp_path / "B.fmu"
    assert main(["export-fmu", "--controller", "--method", "basis", "--basis", "derivatives,command-fir",
                 "--estimator", "iv", "--quiet", "--out", str(fmu)]) == 0
    xml = zipfile.ZipFile(fmu).read("modelDescription.xml").decode()
    assert '<String start="derivatives,command-fir" />' in xml and '<String start="iv" />' in xml
    bad = tmp_path / "bad" / "B.fmu"
    assert main(["export-fmu", "--controller", "--method", "basis", "--basis", "derivatives,fir", "--out",
                 str(bad)]) == 2
    assert "fir[+1] is redundant" in capsys.readouterr().err and not bad.parent.exists()
