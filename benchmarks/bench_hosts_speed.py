"""Steps per second of a whole trial at 100 kHz: a plant and the controller in Ecos beside ffc cosim.

Pairs: the native plant (StagePlantNative.fmu) with each controller FMU found (ILCController.fmu,
pythonfmu behind the C-host trampoline; ILCControllerNative.fmu where it is built), and the
pythonfmu pair (StagePlant.fmu + ILCController.fmu). One trial of `--tail` seconds after the move
(default 0.2 s: about 21 000 steps of 10 us). For each pair:

* ffc cosim: :func:`ffc.cosim.run_trial`'s stepping loop (fmpy, one get/set/doStep per FMU per step);
* Ecos, engine: the package from ``ffc export-ssp`` stepped by Ecos's library (ecospy) in one call
  (its default algorithm): the loop alone;
* Ecos, CLI: ``ecos simulate --noCsv`` wall time, start-up (FMU unpacking, Python start) included.

Prints the table and writes it to docs/benchmarks.md (one run on a shared machine: see the load).
Run:  python benchmarks/bench_hosts_speed.py [--tail 0.2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from _docs import machine, update_section  # noqa: E402

from ffc import hosts  # noqa: E402
from ffc.cosim import CosimSetup, run_trial  # noqa: E402
from ffc.fmus import build_all  # noqa: E402
from ffc.native import build_native_plant  # noqa: E402
from ffc.native.controller import build_native_controllers  # noqa: E402
from ffc.ssp import write_ssp  # noqa: E402

ENGINE = r"""
import ctypes, json, sys, time
ctypes.CDLL(sys.argv[1], mode=ctypes.RTLD_GLOBAL)
from ecospy import EcosSimulation
ssp, step, steps = sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
with EcosSimulation(ssp_path=ssp, step_size=step) as sim:
    sim.init()
    t0 = time.perf_counter()
    sim.step(steps)
    dt = time.perf_counter() - t0
    sim.terminate()
print(json.dumps(dt))
"""


def engine_seconds(ssp: pathlib.Path, step: float, steps: int) -> float:
    _b, env = hosts.ecos()
    lib = pathlib.Path(env["LD_LIBRARY_PATH"]) / "libtbb.so.12"
    p = subprocess.run([sys.executable, "-c", ENGINE, str(lib), str(ssp), repr(step), str(steps)],
                       capture_output=True, text=True, timeout=1800)
    if p.returncode != 0:
        raise RuntimeError(f"ecospy failed: {p.stderr[-500:]}")
    return float(json.loads(p.stdout.strip().splitlines()[-1]))


def cli_seconds(ssp: pathlib.Path, stop: float, step: float, work: pathlib.Path) -> float:
    binary, env = hosts.ecos()
    t0 = time.perf_counter()
    p = subprocess.run([str(binary), "simulate", "--path", str(ssp), "--stopTime", repr(stop + step / 2),
                        "--stepSize", repr(step), "--noCsv", "--noParallel", "--logLevel", "warn"],
                       capture_output=True, text=True, env=env, cwd=work, timeout=1800)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"ecos failed: {p.stdout[-300:]} {p.stderr[-300:]}")
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tail", type=float, default=0.2, help="trial length after the move [s] (default 0.2)")
    ap.add_argument("--no-docs", action="store_true")
    args = ap.parse_args(argv)
    hosts.ecos()  # fails with the reason when Ecos is not installed
    rows = []
    with tempfile.TemporaryDirectory(prefix="ffc-speed-") as tmp:
        d = pathlib.Path(tmp)
        print("building the FMUs ...", flush=True)
        build_all(d, progress=lambda _m: None)
        build_native_plant(d)
        build_native_controllers(d, parameters={"tail_s": args.tail})   # the trial length is baked in
        pairs = [("StagePlantNative", c) for c in ("ILCControllerNative", "ILCController")]
        pairs.append(("StagePlant", "ILCController"))
        for plant, ctl in pairs:
            setup = CosimSetup.load(d / f"{plant}.fmu", d / f"{ctl}.fmu", controller_params={"tail_s": str(args.tail)})
            rec = run_trial(setup)
            n = rec.position.size
            ssp = write_ssp(d / f"{plant}_{ctl}.ssp", setup)
            eng = engine_seconds(ssp.path, ssp.step_s, n)
            cli = cli_seconds(ssp.path, ssp.stop_time_s, ssp.step_s, d)
            rows.append((plant, ctl, n, n / rec.loop_seconds, n / eng, n / cli))
            print(f"{plant} + {ctl}: {n} steps; ffc cosim {n / rec.loop_seconds:,.0f} steps/s, Ecos engine "
                  f"{n / eng:,.0f} steps/s, Ecos CLI (with start-up) {n / cli:,.0f} steps/s", flush=True)
    load = os.getloadavg()
    table = "\n".join(f"| {p} + {c} | {n} | {a:,.0f} | {b:,.0f} | {e:,.0f} |" for p, c, n, a, b, e in rows)
    title = "Plant + controller: steps per second of a whole trial at 100 kHz, Ecos beside ffc cosim"
    md = f"""## {title} (`benchmarks/bench_hosts_speed.py`)

Machine: {machine()}; one run on a machine shared with other work (load average {load[0]:.1f} / {load[1]:.1f} /
{load[2]:.1f}): figures are indicative. A trial of {args.tail:g} s after the move. ffc cosim: the fmpy master's
stepping loop; Ecos engine: ecospy stepping the `ffc export-ssp` package in one call (its default algorithm), the loop
alone; Ecos CLI: `ecos simulate --noCsv --noParallel` wall time, FMU unpacking and Python start-up included.
Real time at 100 kHz is 100,000 steps/s.

| plant + controller | steps | ffc cosim [steps/s] | Ecos engine [steps/s] | Ecos CLI [steps/s] |
|---|---|---|---|---|
{table}
"""
    print(md)
    if not args.no_docs:
        print(f"wrote {update_section('hosts_speed', md)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
