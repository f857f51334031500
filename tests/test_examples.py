"""The README's worked example "Learning on a real stage" runs on the shipped files, as written."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands():
    """The ffc commands of the worked example, joined across continuation lines."""
    text = (ROOT / "README.md").read_text()
    block = text.split("### Learning on a real stage", 1)[1].split("```", 2)[1]
    lines = [ln for ln in block.replace("\\\n", " ").splitlines() if ln.strip().startswith("ffc ")]
    return [shlex.split(ln) for ln in lines]


def test_readme_worked_example_runs_on_the_shipped_files(tmp_path):
    cmds = _readme_commands()
    assert [c[:2] for c in cmds] == [["ffc", "identify"], ["ffc", "trial"], ["ffc", "trial"]]
    for cmd in cmds:
        args = [str(ROOT / a) if a.startswith("examples/") else a for a in cmd[1:]]
        r = subprocess.run([sys.executable, "-m", "ffc", *args], cwd=tmp_path, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    out = r.stdout
    # what the README says the update prints
    delay = float(re.search(r"delay ([\d.]+) us", out).group(1))
    assert 40 < delay < 60 and "holds yes" in out and "offset 123.45" in out
    rows = np.atleast_1d(np.genfromtxt(tmp_path / "run" / "trials.csv", delimiter=",", names=True))
    assert rows.size == 1 and rows["holds"][0] == 1
    assert (tmp_path / "run" / "command_001.csv").exists()
