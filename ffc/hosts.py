"""FMI importers ffcore did not write: find and run fmusim, the FMU Compliance Checker and Ecos.

Used by the conformance tests, the SSP tests and the host benchmarks. Each run
starts the tool in a clean environment (``PATH=/usr/bin:/bin`` and nothing
from the caller's Python or virtual environment), as a user's shell would,
and returns a :class:`HostRun` with the tool's exit status and the warning and
error lines it printed.

* fmusim and ``fmuCheck.linux64`` are prebuilt in ``<shared>/tools`` (no
  registry ships them): :func:`shared_dir` is ``$FFC_SHARED``, else
  ``<repo>/../shared``, else ``<repo>/../../shared``.
* Ecos comes from PyPI (``ecospy``); its CLI needs ``libtbb.so.12``, which
  the PyPI ``tbb`` wheel installs into ``<prefix>/lib``: the run gets that
  folder on ``LD_LIBRARY_PATH`` (no root needed). The wheel installs the
  binary without its executable bit, so an executable copy is kept in the
  temporary folder.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from importlib import metadata, util
from pathlib import Path

import numpy as np

from ffcore.errors import FFCoreError

__all__ = ["HostUnavailable", "HostRun", "shared_dir", "fmusim", "fmucheck", "ecos", "run_fmusim", "run_fmucheck",
           "run_ecos", "read_ecos_csv", "ecos_trace", "clean_env"]

REPO = Path(__file__).resolve().parent.parent


class HostUnavailable(FFCoreError, FileNotFoundError):
    """A third-party host is not on this machine (the message says where it was looked for)."""


@dataclass(frozen=True)
class HostRun:
    """One run of a host.

    Attributes
    ----------
    host : str
        ``fmusim``, ``fmuCheck`` or ``ecos``.
    returncode : int
        The tool's exit status (negative: killed by that signal).
    warnings, errors : list of str
        Lines the tool (or the FMU through it) reported as warnings / errors or fatal.
    output : Path or None
        The CSV result.
    """

    host: str
    command: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str
    warnings: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    output: Path | None = None

    @property
    def clean(self) -> bool:
        """Exit status 0, no warning, no error."""
        return self.returncode == 0 and not self.warnings and not self.errors

    def describe(self) -> str:
        """One line for a failed check: what ran, the status and the first problem."""
        first = (self.errors + self.warnings + [self.stderr.strip()[-300:]])[0]
        return f"{self.host} exit {self.returncode}, {len(self.warnings)} warnings, {len(self.errors)} errors: {first}"


def shared_dir() -> Path | None:
    """``$FFC_SHARED``, else ``<repo>/../shared``, else ``<repo>/../../shared``; None where none exists."""
    env = os.environ.get("FFC_SHARED")
    for cand in ([Path(env)] if env else []) + [REPO.parent / "shared", REPO.parent.parent / "shared"]:
        if cand.is_dir():
            return cand
    return None


def _tool(name: str) -> Path:
    root = shared_dir()
    path = root / "tools" / name if root else None
    if path is None or not path.is_file():
        where = str(path) if path else "$FFC_SHARED, <repo>/../shared or <repo>/../../shared"
        raise HostUnavailable(f"{name} is not on this machine (looked in {where})")
    return path


def fmusim() -> Path:
    """The Reference FMUs' fmusim (v0.0.39) in ``<shared>/tools``."""
    return _tool("fmusim")


def fmucheck() -> Path:
    """The FMU Compliance Checker in ``<shared>/tools``."""
    return _tool("fmuCheck.linux64")


def clean_env(**extra: str) -> dict[str, str]:
    """An environment with nothing from the caller's Python: what a user's fresh shell has."""
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp"), "LANG": "C.UTF-8"}
    env.update(extra)
    return env


def ecos() -> tuple[Path, dict[str, str]]:
    """The Ecos CLI from the ``ecospy`` wheel and the environment it runs in (libtbb from the ``tbb`` wheel)."""
    spec = util.find_spec("ecospy")
    if spec is None or not spec.submodule_search_locations:
        raise HostUnavailable("Ecos is not installed (pip install ecospy tbb, or the test extra)")
    binary = Path(list(spec.submodule_search_locations)[0]) / "binaries" / "ecos"
    if not binary.is_file():
        raise HostUnavailable(f"the ecospy wheel has no Linux CLI at {binary}")
    try:
        tbb = next((Path(f.locate()).parent for f in metadata.files("tbb") or () if f.name == "libtbb.so.12"), None)
    except metadata.PackageNotFoundError:
        tbb = None
    if tbb is None:
        raise HostUnavailable("Ecos needs libtbb.so.12: pip install tbb (in the test extra)")
    if not os.access(binary, os.X_OK):
        copy = Path(tempfile.gettempdir()) / f"ffc-ecos-{os.getuid()}" / "ecos"
        if not copy.is_file() or copy.stat().st_size != binary.stat().st_size:
            copy.parent.mkdir(parents=True, exist_ok=True)
            tmp = copy.with_suffix(f".{os.getpid()}")
            shutil.copyfile(binary, tmp)
            tmp.chmod(tmp.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
            os.replace(tmp, copy)
        binary = copy
    return binary, clean_env(LD_LIBRARY_PATH=str(tbb.resolve()))


def _run(host: str, cmd: list[str], env: dict[str, str], cwd: Path | None, timeout_s: float) -> tuple:
    try:
        proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env, cwd=cwd,
                              timeout=timeout_s, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        raise FFCoreError(f"{host} did not finish within {timeout_s:g} s: {' '.join(map(str, cmd))}") from exc
    return tuple(map(str, cmd)), proc.returncode, proc.stdout, proc.stderr


def run_fmusim(fmu: Path, *, stop: float, step: float, output: Path, input_csv: Path | None = None,
               start_values: dict | None = None, timeout_s: float = 600.0) -> HostRun:
    """fmusim, co-simulation, FMU logging on, every FMU message of level warning or above collected.

    fmusim (v0.0.39, FMI2CSSimulation.c) stops when the time is within 1e-5 s of the stop time
    (FMIIsClose) and shortens a step that would pass it: run to `stop` exactly, it drops the
    last step of a 10 us grid. It is given ``stop + 1e-5 - min(step, 1e-5) / 2``, which is
    within 1e-5 of t_n = stop but not of t_(n-1): the FMU sees exactly the steps t_k = k step,
    k < n, each of the full `step`.
    """
    close = 1e-5
    cmd = [fmusim(), "--interface-type", "cs", "--logging-on", "--log-level", "warning",
           "--stop-time", repr(stop + close - min(step, close) / 2), "--output-interval", repr(step),
           "--output-file", output]
    if input_csv is not None:
        cmd += ["--input-file", input_csv]
    for k, v in (start_values or {}).items():
        cmd += ["--start-value", k, str(v)]
    cmd.append(fmu)
    command, rc, out, err = _run("fmusim", cmd, clean_env(), None, timeout_s)
    lines = (out + "\n" + err).splitlines()
    return HostRun("fmusim", command, rc, out, err,
                   warnings=[ln for ln in lines if ln.startswith("[Warning]")],
                   errors=[ln for ln in lines if ln.startswith(("[Error]", "[Fatal]"))], output=Path(output))


_CHECKER_COUNTS = re.compile(r"Checker reported:\s*(\d+) Warning\(s\)\s*(\d+) Error\(s\)", re.S)
_FMU_COUNT = re.compile(r"FMU reported:\s*(\d+) warning\(s\) and error\(s\)", re.S)


def run_fmucheck(fmu: Path, *, stop: float, step: float, output: Path, input_csv: Path | None = None,
                 timeout_s: float = 600.0) -> HostRun:
    """The FMU Compliance Checker, co-simulation, log level 3 (warnings): the checker's and the FMU's reports.

    Every step of [0, stop] is taken (the checker's own loop); its output CSV has at most 500 rows.
    """
    cmd = [fmucheck(), "-k", "cs", "-s", repr(stop), "-h", repr(step), "-l", "3", "-o", output]
    if input_csv is not None:
        cmd += ["-i", input_csv]
    cmd.append(fmu)
    command, rc, out, err = _run("fmuCheck", cmd, clean_env(), None, timeout_s)
    text = out + "\n" + err
    lines = text.splitlines()
    warnings = [ln.strip() for ln in lines if "[WARNING]" in ln or "logStatusWarning" in ln]
    errors = [ln.strip() for ln in lines if any(t in ln for t in ("[ERROR]", "[FATAL]", "logStatusError",
                                                                   "logStatusFatal"))]
    checker, fmu_count = _CHECKER_COUNTS.search(text), _FMU_COUNT.search(text)
    if checker is None or fmu_count is None:
        errors.append("the checker printed no summary (it did not finish)")
    else:
        n_warn, n_err, n_fmu = int(checker.group(1)), int(checker.group(2)), int(fmu_count.group(1))
        if n_warn > len(warnings):
            warnings += [f"(the checker counted {n_warn} warnings)"]
        if n_err > len(errors):
            errors += [f"(the checker counted {n_err} errors)"]
        if n_fmu > 0 and not (warnings or errors):
            warnings.append(f"(the FMU reported {n_fmu} warnings or errors)")
    return HostRun("fmuCheck", command, rc, out, err, warnings=warnings, errors=errors, output=Path(output))


def run_ecos(path: Path, *, stop: float, step: float, workdir: Path, parameter_set: str | None = None,
             parallel: bool = True, fmu_messages: bool = True, timeout_s: float = 600.0) -> HostRun:
    """``ecos simulate`` on an FMU or an SSP in `workdir` (where it writes ``<stem>.csv``).

    With `fmu_messages` (default) Ecos logs at debug level, where it prints the FMUs' messages,
    and the FMUs' warnings and errors are collected with Ecos's own.

    Ecos accumulates time (t += step) and steps while t + step <= stop: it is given
    ``stop + step / 2`` so that it takes every step of [0, stop].
    """
    binary, env = ecos()
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    # the FMUs' own messages reach Ecos's log at debug level only ("[instance] Warning ...")
    cmd = [binary, "simulate", "--path", Path(path).resolve(), "--stopTime", repr(stop + step / 2),
           "--stepSize", repr(step)]
    cmd += ["--logLevel", "debug", "--debugLogging"] if fmu_messages else ["--logLevel", "warn"]
    if parameter_set:
        cmd += ["--parameterSet", parameter_set]
    if not parallel:
        cmd.append("--noParallel")
    command, rc, out, err = _run("ecos", cmd, env, workdir, timeout_s)
    lines = (out + "\n" + err).splitlines()
    return HostRun("ecos", command, rc, out, err,
                   warnings=[ln for ln in lines if re.search(r"\[warning\]|\] fmi[23]Warning ", ln)],
                   errors=[ln for ln in lines
                           if re.search(r"\[(error|critical)\]|\] fmi[23](Error|Fatal|Discard) ", ln)],
                   output=workdir / f"{Path(path).stem}.csv")


def read_ecos_csv(path: Path, *names: str) -> dict[str, np.ndarray]:
    """Columns of an Ecos result (``<instance>::<variable>[TYPE]`` headers) by ``instance::variable``; plus ``time``."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh, skipinitialspace=True))
    header = [re.sub(r"\[[A-Z]+\]$", "", h.strip()) for h in rows[0]]
    out = {}
    for name in ("time", *names):
        if name not in header:
            raise FFCoreError(f"{path}: no column {name!r} (it has: {', '.join(header)})")
        j = header.index(name)
        out[name] = np.array([float(r[j]) for r in rows[1:]])
    return out


_ECOS_TRACE = r"""
import ctypes, json, sys
ctypes.CDLL(sys.argv[1], mode=ctypes.RTLD_GLOBAL)       # libtbb.so.12 for libecosc
from ecospy import EcosSimulation
ssp, step, steps, pset, names = sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), sys.argv[5] or None, sys.argv[6:]
rows = []
with EcosSimulation(ssp_path=ssp, step_size=step) as sim:
    sim.init(parameter_set=pset)
    rows.append([sim.get_real(n) for n in names])
    for _ in range(steps):
        sim.step()
        rows.append([sim.get_real(n) for n in names])
    sim.terminate()
print(json.dumps(rows))
"""


def ecos_trace(ssp: Path, *, step: float, steps: int, names: list[str], parameter_set: str | None = None,
               timeout_s: float = 600.0) -> dict[str, np.ndarray]:
    """Ecos's engine (the ``ecospy`` library, in a fresh interpreter) runs `ssp`; full-precision values.

    The Ecos CLI writes its CSV with 6 significant digits; this steps the same engine
    (SSP loader, fixed-step algorithm, connections) and reads each variable
    (``instance::variable``) as a double after initialisation and after each of `steps` steps.
    """
    _binary, env = ecos()
    lib = Path(env["LD_LIBRARY_PATH"]) / "libtbb.so.12"
    cmd = [sys.executable, "-c", _ECOS_TRACE, str(lib), str(Path(ssp).resolve()), repr(step), str(steps),
           parameter_set or "", *names]
    command, rc, out, err = _run("ecospy", cmd, dict(os.environ), None, timeout_s)
    if rc != 0:
        raise FFCoreError(f"Ecos (ecospy) failed on {ssp} with exit status {rc}: {err.strip()[-500:]}")
    rows = np.array(json.loads(out.strip().splitlines()[-1]), dtype=float)
    return {n: rows[:, j] for j, n in enumerate(names)}


def main(argv: list[str] | None = None) -> int:
    """``python -m ffc.hosts ecos|fmusim|fmucheck ARGS...``: run a host as found here, with its environment.

    The README's way to run Ecos on an SSP package without finding its binary and libtbb by hand.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    hosts = {"ecos": ecos, "fmusim": lambda: (fmusim(), clean_env()), "fmucheck": lambda: (fmucheck(), clean_env())}
    if not argv or argv[0] not in hosts:
        print(f"usage: python -m ffc.hosts {{{','.join(hosts)}}} ARGS...", file=sys.stderr)
        return 2
    try:
        binary, env = hosts[argv[0]]()
    except HostUnavailable as exc:
        print(f"ffc.hosts: {exc}", file=sys.stderr)
        return 2
    return subprocess.run([str(binary), *argv[1:]], env=env).returncode


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
