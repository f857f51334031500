"""Every command checks its outputs before it runs and leaves no empty folder when it fails (ffc.outdir)."""

import argparse
import os

import pytest

from ffc.cli import build_parser, main
from ffc.outdir import FILE, FOLDER

# the least each command needs to reach its output check (the check comes before any work)
MINIMAL = {
    "reproduce": [], "design": [], "optimal": [], "learn": [], "identify": ["plant.fmu"],
    "cosim": ["--plant", "p.fmu", "--controller", "c.fmu"], "sweep": ["--param", "coulomb_n=0:1:2"],
    "build-fmus": [], "export-fmu": ["model.json"], "export-modelica": [], "import-modelica": ["servo.mo"],
    "export-ssp": ["--plant", "p.fmu", "--controller", "c.fmu"], "trial init": [],
}


def subparsers(parser=None, prefix=""):
    """name -> parser of every subcommand, nested ones as "trial init"."""
    parser = parser or build_parser()
    out = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out[prefix + name] = sub
                out.update(subparsers(sub, f"{prefix}{name} "))
    return out


def declared():
    """(command, kind) for every subcommand with an --out option."""
    out = []
    for name, sub in subparsers().items():
        if any("--out" in a.option_strings for a in sub._actions):
            outputs = dict(sub.get_default("outputs") or ())
            assert "out" in outputs, f"ffc {name} has --out but does not declare it in set_defaults(outputs=...)"
            out.append((name, outputs["out"]))
    return out


def test_every_out_option_is_declared():
    found = dict(declared())
    assert set(MINIMAL) <= set(found), set(MINIMAL) - set(found)
    assert {k for k, v in found.items() if v == FILE} >= {"design", "optimal", "identify", "export-fmu",
                                                          "export-modelica", "import-modelica"}


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    err = capsys.readouterr().err.strip()
    return code, err


@pytest.mark.parametrize("command, kind", declared())
def test_something_in_the_way_is_one_clear_line(command, kind, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = [*command.split(), *MINIMAL.get(command, [])]
    # a file where the folder should be, or a folder where the file should be
    blocker = tmp_path / ("blocker.txt" if kind == FOLDER else "blocker.ssp" if command == "export-ssp" else "blocker.csv")
    blocker.mkdir() if kind == FILE else blocker.write_text("keep")
    code, err = run(capsys, *args, "--out", blocker)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert (f"is a {'file' if kind == FOLDER else 'folder'}") in err and "blocker" in err
    # a folder under a file: cannot be created
    (tmp_path / "plain").write_text("keep")
    code, err = run(capsys, *args, "--out", tmp_path / "plain" / "sub" / ("x.ssp" if kind == FILE else "d"))
    assert code == 2 and len(err.splitlines()) == 1 and "cannot be written" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([blocker.name, "plain"])


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes into read-only folders")
@pytest.mark.parametrize("command, kind", declared())
def test_read_only_folder_is_one_clear_line(command, kind, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, err = run(capsys, *command.split(), *MINIMAL.get(command, []), "--out",
                        ro / ("x.ssp" if kind == FILE else "d"))
    finally:
        ro.chmod(0o755)
    assert code == 2 and len(err.splitlines()) == 1 and "cannot be written" in err, err
    assert list(ro.iterdir()) == []


def test_failed_runs_leave_no_empty_folders(tmp_path, capsys):
    unstable = tmp_path / "unstable.json"
    unstable.write_text('{"schema": "ffcore.model/1", "name": "u", "poles_rad_s": [1.0], "zeros_rad_s": [], '
                        '"dc_gain": 1}')
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("time_s,input,output\n0,1\n")
    runs = {
        "rep_bad": ["reproduce", "--model", unstable, "--quiet"],
        "learn_bad": ["learn", "--model", unstable, "--quiet"],
        "trial_bad": ["trial", "init", "--model", unstable],
        "id_bad/deeper": ["identify", "--data", bad_csv, "--quiet"],
        "cosim_bad": ["cosim", "--plant", tmp_path / "missing.fmu", "--controller", tmp_path / "c.fmu", "--quiet"],
        "sweep_bad": ["sweep", "--param", "coulomb_n=0:1:2", "--scheduler", "tcp://127.0.0.1:9",
                      "--connect-timeout", "0.5", "--quiet"],
        "opt_bad": ["optimal", "--u-max", "1e-9", "--horizon", "1e-3", "--quiet"],  # infeasible: exit 1, no file
        "opt_long": ["optimal", "--v-max", "1e-9", "--quiet"],    # a horizon of 5e10 samples: refused
    }
    for folder, args in runs.items():
        out = tmp_path / folder
        dest = out / "m.json" if args[0] == "identify" else out / "u.csv" if args[0] == "optimal" else out
        code, err = run(capsys, *args, "--out", dest)
        assert code != 0, (folder, err)
        assert not (tmp_path / folder.split("/")[0]).exists(), (folder, err)


def test_permission_denied_is_one_clear_line(tmp_path, capsys, monkeypatch):
    # what a read-only folder does for a user who is not root (the test may run as root): the probe fails
    import ffc.outdir

    def denied(*_a, **_k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(ffc.outdir.tempfile, "mkstemp", denied)
    code, err = run(capsys, "design", "--out", tmp_path / "u.csv")
    assert code == 2 and err == f"ffc design: error: output folder {str(tmp_path)!r} cannot be written: " \
                               "Permission denied"


def test_build_fmus_script_onto_a_file(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    blocker = tmp_path / "dist"
    blocker.write_text("keep")
    script = Path(__file__).resolve().parent.parent / "build_fmus.py"
    r = subprocess.run([sys.executable, str(script), "--out", str(blocker)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip() == f"ffc build-fmus: error: output folder {str(blocker)!r} is a file; expected a " \
                               "folder (or a name that does not exist)"
    assert blocker.read_text() == "keep"
