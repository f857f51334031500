"""Ctrl-C (SIGINT to the process group, as a terminal sends it) to ffc cosim, ffc learn and ffc sweep run as
subprocesses: exit status 130, every file left is whole, nothing temporary is left behind, and the state
on disk lets the same command continue (cosim, sweep) or run again (learn)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ffc.csvio import read_columns
from ffc.sweep.store import RESULTS

ROOT = Path(__file__).resolve().parent.parent


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
            "PYTHONUNBUFFERED": "1"}


def interrupted(args, until, *, cwd=None, timeout_s=120.0):
    """Run ``ffc ARGS`` in its own process group, send SIGINT to the group once `until(stderr_so_far)` holds,
    and return (returncode, stderr, process group id)."""
    # SIGINT as a terminal's Ctrl-C finds it: a harness that started us in the background of a non-interactive
    # shell passes SIGINT down ignored (POSIX), and Python then installs no handler for it
    proc = subprocess.Popen([sys.executable, "-m", "ffc", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, cwd=cwd, env=_env(), start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = []
    deadline = time.monotonic() + timeout_s
    try:
        for line in proc.stderr:
            seen.append(line)
            if until("".join(seen)):
                os.killpg(proc.pid, signal.SIGINT)
                break
            if time.monotonic() > deadline:
                pytest.fail("the condition to interrupt never came:\n" + "".join(seen))
        else:
            pytest.fail("the command ended before it could be interrupted:\n" + "".join(seen))
        rest = proc.communicate(timeout=timeout_s)[1]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, "".join(seen) + rest, proc.pid


def _no_leftovers(folder: Path):
    hidden = [p.name for p in folder.rglob(".*")]
    assert hidden == [], hidden                   # no .staging-* folder, no .<file>.tmp


def _group_gone(pgid: int) -> bool:
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:
            return False
    return True


def test_ctrl_c_to_ffc_cosim_keeps_whole_trials_and_the_next_run_continues(fmu_dir, tmp_path):
    out = tmp_path / "run"
    args = ["cosim", "--plant", str(fmu_dir / "StagePlant.fmu"), "--controller", str(fmu_dir / "ILCController.fmu"),
            "--out", str(out)]
    code, err, _ = interrupted([*args, "--trials", "40"], lambda s: "trial 1 (2/40)" in s)
    assert code == 130 and "ffc cosim: interrupted" in err and "Traceback" not in err, err
    files = sorted(out.glob("trial_*.csv"))
    m = len(files)
    assert m >= 2 and [p.name for p in files] == [f"trial_{k:03d}.csv" for k in range(m)]
    n = None
    for p in files:                                # every trial file is a whole trial
        c = read_columns(p, ["time_s", "command_m", "position_m", "tracking_error_m"])
        n = n or c["time_s"].size
        assert c["time_s"].size == n and all(np.all(np.isfinite(v)) for v in c.values())
    state = json.loads((out / "learning_state.json").read_text())
    assert state["trial"] == m == len(state["history"])   # the learning state is that of the files
    _no_leftovers(out)
    r = subprocess.run([sys.executable, "-m", "ffc", *args, "--trials", "2", "--quiet"], capture_output=True,
                       text=True, env=_env())
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.glob("trial_*.csv"))[-2:] == [f"trial_{m:03d}.csv", f"trial_{m + 1:03d}.csv"]
    assert json.loads((out / "learning_state.json").read_text())["trial"] == m + 2
    assert read_columns(out / "summary.csv")["trial"].tolist() == list(range(m + 2))   # both runs' trials
    _no_leftovers(out)


def test_ctrl_c_to_ffc_learn_writes_the_trials_done_and_the_best_command(tmp_path):
    out = tmp_path / "learn"
    # a 0.5 s move (50,000 samples a trial, tens of ms each): the compiled plant runs a default trial in a few ms,
    # faster than the signal could land before the run ends by itself
    code, err, _ = interrupted(["learn", "--iterations", "100000", "--v-max", "1e-3", "--out", str(out)],
                               lambda s: "learn trial 6:" in s)
    assert code == 130 and "ffc learn: interrupted" in err and "Traceback" not in err, err
    its = read_columns(out / "iterations.csv")
    m = its["iteration"].size
    assert m >= 7 and its["iteration"].tolist() == list(range(m))
    assert np.all(np.isfinite(its["max_abs_error_m"])) and its["max_abs_error_m"][-1] < its["max_abs_error_m"][0]
    cmd = read_columns(out / "command.csv", ["time_s", "command_m"])
    assert cmd["time_s"].size > 1000 and np.all(np.isfinite(cmd["command_m"]))
    assert f"interrupted after trial {m - 1}" in err
    _no_leftovers(out)


# 0.5 s moves and 5 trials a case (about 0.4 s): the default move's cases end in tens of ms, so all 8 could end
# before the signal lands
SWEEP = ["sweep", "--param", "coulomb_n=0:12:4", "--param", "mode_frequency_shift=-0.02,0.02", "--iterations", "4",
         "--v-max", "1e-3", "--tail", "3e-3", "--hold-after-rest", "1.5e-3", "--workers", "2"]


def test_ctrl_c_to_ffc_sweep_keeps_whole_rows_and_the_same_command_resumes(tmp_path):
    part = tmp_path / "part"

    def after_two_rows(_stderr):
        rows = part / RESULTS
        return rows.exists() and len(rows.read_text().splitlines()) >= 2

    code, err, group = interrupted([*SWEEP, "--out", str(part)], after_two_rows)
    assert code == 130 and "Traceback" not in err, err
    for _ in range(50):                            # the pool's workers end with the sweep
        if _group_gone(group):
            break
        time.sleep(0.1)
    assert _group_gone(group)
    lines = (part / RESULTS).read_text().splitlines()
    done = {r["case_id"]: r for r in map(json.loads, lines)}    # every line a whole row
    assert 2 <= len(done) < 8
    assert not (part / "results.csv").exists()     # no table for an unfinished sweep
    _no_leftovers(part)
    again = subprocess.run([sys.executable, "-m", "ffc", *SWEEP, "--out", str(part)], capture_output=True,
                           text=True, env=_env())
    assert again.returncode == 0, again.stderr
    assert f"{len(done)} already finished" in again.stderr and f"{8 - len(done)} run now" in again.stderr
    table = (part / "results.csv").read_text().splitlines()
    ids = [line.split(",")[0] for line in table[1:]]
    assert len(ids) == len(set(ids)) == 8 and set(done) <= set(ids)      # every case once
    after = {r["case_id"]: r for r in map(json.loads, (part / RESULTS).read_text().splitlines())}
    assert all(after[k] == row for k, row in done.items())             # the finished cases were not run again
    _no_leftovers(part)
