import json
import subprocess
import sys

import numpy as np
import pytest

from ffc.cli import main


def run_ffc(*args):
    """Run the CLI in a subprocess (its real exit status and streams)."""
    return subprocess.run([sys.executable, "-m", "ffc", *args], capture_output=True, text=True)


def test_design_json_and_csv(tmp_path, capsys):
    out = tmp_path / "u.csv"
    assert main(["design", "--method", "aci", "--json", "--out", str(out)]) == 0
    res = json.loads(capsys.readouterr().out)
    entry = res["feedforward"]["aci"]
    assert set(entry) == {"settle_s", "holds", "preview_s", "max_abs_command_m", "max_command_slew_m_s",
                          "max_command_accel_m_s2", "peak_velocity_m_s", "peak_accel_m_s2", "limits", "warnings", "note"}
    assert 0.85e-3 <= entry["settle_s"] <= 0.88e-3 and entry["holds"] is True
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "time_s,command_m"
    assert data[0, 0] == 0.0 and data[-1, 1] == pytest.approx(500e-6 / 0.9665, rel=1e-6)


@pytest.mark.parametrize("args, message", [
    (["design", "--method", "magic"], "invalid choice: 'magic'"),
    (["design", "--a-max", "-3"], "'-3' must be positive"),
    (["design", "--length", "0"], "--length must be non-zero"),
    (["design", "--v-max", "nan"], "not a finite number"),
    (["design", "--sample-rate", "-100e3"], "argument --sample-rate: '-100e3' must be positive"),  # not an option
    (["learn", "--a-max", "-2.5E3"], "argument --a-max: '-2.5E3' must be positive"),
    (["design", "--sample-rate", "1"], "sample rate 1 Hz puts 0.000825 samples on the 0.8245 ms move; expected at "
                                       "least 10"),   # a 1 Hz controller for a 1 ms move
    (["optimal", "--sample-rate", "1e9"], "expected at least 10 (a sample rate >= 12128 Hz) and at most 100000"),
])
def test_bad_input_exits_nonzero_with_one_clear_line(args, message):
    r = run_ffc(*args)
    assert r.returncode != 0
    assert message in r.stderr
    assert "Traceback" not in r.stderr


def test_bad_model_file(tmp_path):
    bad = tmp_path / "m.json"
    bad.write_text('{"schema": "ffcore.model/1", "name": "x", "poles_rad_s": [1.0], "zeros_rad_s": [], "dc_gain": 1}')
    r = run_ffc("design", "--model", str(bad))
    assert r.returncode == 2
    assert "poles_rad_s'[0] = 1.0 is not in the open left half plane" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_unwritable_output_leaves_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_ffc("reproduce", "--out", str(blocker / "sub"), "--quiet")
    assert r.returncode == 2 and "cannot be written" in r.stderr
    assert blocker.read_text() == "x"


def test_failed_reproduce_writes_nothing(tmp_path):
    bad = tmp_path / "m.json"
    bad.write_text("{}")
    out = tmp_path / "rep"
    r = run_ffc("reproduce", "--model", str(bad), "--out", str(out), "--quiet")
    assert r.returncode == 2
    assert not any(p.name in ("results.json", "report.md") for p in out.rglob("*"))


def test_learn_divergence_exits_nonzero_and_keeps_the_best(tmp_path):
    r = run_ffc("learn", "--alpha", "5", "--iterations", "6", "--out", str(tmp_path / "l"), "--quiet")
    assert r.returncode == 1
    assert "diverging" in r.stderr and "kept the best iterate (0) (its command:" in r.stderr
    assert (tmp_path / "l" / "command.csv").exists() and (tmp_path / "l" / "iterations.csv").exists()


def test_written_files_get_the_usual_mode(tmp_path):
    import os
    import stat

    from ffcore.atomic import write_text_atomic

    p = write_text_atomic(tmp_path / "x.txt", "x")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask


def test_negative_numbers_in_any_form_are_values(capsys):
    # -5e-4 m: the move backwards; argparse before 3.13 took "-5e-4" for an option
    assert main(["design", "--length", "-5e-4", "--json"]) == 0
    entry = json.loads(capsys.readouterr().out)["feedforward"]["aci"]
    assert entry["settle_s"] == pytest.approx(0.86e-3, abs=5e-6)   # the mirror image of the paper's move
