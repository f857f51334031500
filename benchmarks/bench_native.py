"""Cost per step of the native plant FMU against the in-process ffcore plant (and the pythonfmu FMU).

One step = set the command, advance 10 us (the paper's 100 kHz), read the
position, as a co-simulation master does. Measured:

* ffcore in process: ``PlantState.advance`` + ``.position`` (the compiled engine through ctypes);
* the native FMU through fmpy's FMU2Slave (setReal + doStep + getReal, ctypes);
* the native FMU from a C host (benchmarks/native_bench_host.c), no Python at all;
* the pythonfmu StagePlant FMU through FMU2Slave, when its path is given
  (``--pythonfmu build/StagePlant.fmu``; same variable names by contract).

Friction on (HARDWARE_LIKE: 8 friction sub-steps per 10 us step) and off.
Writes its section of docs/benchmarks.md. Run:  python benchmarks/bench_native.py [--pythonfmu FMU]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import pathlib  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from _docs import machine, update_section  # noqa: E402

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from ffc.native import build_native_plant, find_c_compiler  # noqa: E402
from ffc.native.fmi_headers import header_dir  # noqa: E402
from ffcore import ContinuousModel, load_model  # noqa: E402
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant  # noqa: E402

DT = 1e-5
FRICTION_OFF = {"coulomb_n": 0.0, "stribeck_n": 0.0}


def command(k: int) -> float:
    """A 500 um move every 2 ms, back and forth (the same as the C host's)."""
    return 0.0 if (k // 200) % 2 else 500e-6


def best_of(repeats: int, fn) -> float:
    return min(fn() for _ in range(repeats))


def ffcore_cost(friction: bool, steps: int) -> float:
    params = HARDWARE_LIKE if friction else HARDWARE_LIKE.with_values(**FRICTION_OFF)
    plant = PhysicalPlant(ContinuousModel.from_data(load_model()), params)

    def once():
        st = plant.start()
        t0 = time.perf_counter()
        for k in range(steps):
            st.advance(command(k), DT)
            _ = st.position
        return (time.perf_counter() - t0) / steps

    return best_of(3, once)


def fmpy_cost(fmu: pathlib.Path, friction: bool, steps: int, workdir: pathlib.Path) -> float:
    """Per step through FMU2Slave, measured in a fresh process: a pythonfmu FMU cannot be loaded a
    second time in one process once freed (PythonFMU issue #228), so every measurement loads once."""
    out = subprocess.run([sys.executable, __file__, "--measure-fmpy", str(fmu), str(int(friction)), str(steps),
                          str(workdir)], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def _measure_fmpy(fmu: pathlib.Path, friction: bool, steps: int, workdir: pathlib.Path) -> float:
    """One instance, three consecutive timed blocks of `steps` steps; the best block."""
    md = read_model_description(str(fmu))
    folder = extract(str(fmu), tempfile.mkdtemp(dir=workdir))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    s.instantiate()
    try:
        s.setupExperiment(startTime=0.0)
        if not friction:
            for name, value in FRICTION_OFF.items():
                s.setReal([vr[name]], [value])
        s.enterInitializationMode()
        s.exitInitializationMode()
        u, y = [vr["command_m"]], [vr["position_m"]]
        best, k = float("inf"), 0
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(steps):
                s.setReal(u, [command(k)])
                s.doStep(k * DT, DT)
                s.getReal(y)
                k += 1
            best = min(best, (time.perf_counter() - t0) / steps)
        s.terminate()
    finally:
        s.freeInstance()
    return best


def c_host_cost(fmu: pathlib.Path, friction: bool, steps: int, workdir: pathlib.Path) -> float:
    md = read_model_description(str(fmu))
    folder = pathlib.Path(extract(str(fmu), str(workdir / (fmu.stem + "_c"))))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    host = workdir / "native_bench_host"
    if not host.exists():
        subprocess.run([*find_c_compiler(), "-O2", "-std=c99", "-I", str(header_dir()),
                        "-o", str(host), str(HERE / "native_bench_host.c"), "-ldl"], check=True)
    lib = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    args = [str(host), str(lib), md.guid, str(vr["command_m"]), str(vr["position_m"]), str(steps), repr(DT),
            str(int(friction)), str(vr["coulomb_n"]), str(vr["stribeck_n"])]
    return best_of(3, lambda: float(subprocess.run(args, capture_output=True, text=True, check=True)
                                    .stdout.split()[1]) * 1e-9)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pythonfmu", type=pathlib.Path, default=None, metavar="FMU",
                    help="the pythonfmu StagePlant FMU to measure beside the native one")
    ap.add_argument("--steps", type=int, default=2000, help="steps per Python-side measurement (default 2000)")
    ap.add_argument("--measure-fmpy", nargs=4, metavar=("FMU", "FRICTION", "STEPS", "WORKDIR"),
                    help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.measure_fmpy:
        fmu, friction, steps, workdir = args.measure_fmpy
        print(_measure_fmpy(pathlib.Path(fmu), friction == "1", int(steps), pathlib.Path(workdir)))
        return
    rows = []
    with tempfile.TemporaryDirectory(prefix="ffc-bench-native-") as tmp:
        tmp = pathlib.Path(tmp)
        fmu = build_native_plant(tmp)
        for friction in (True, False):
            label = "on" if friction else "off"
            ref = ffcore_cost(friction, args.steps)
            rows.append(("ffcore PlantState.advance, in process", label, ref, ref))
            rows.append(("StagePlantNative via fmpy FMU2Slave", label, fmpy_cost(fmu, friction, args.steps, tmp), ref))
            rows.append(("StagePlantNative from a C host", label, c_host_cost(fmu, friction, 200_000, tmp), ref))
            if args.pythonfmu is not None:
                rows.append(("StagePlant (pythonfmu) via fmpy FMU2Slave", label,
                             fmpy_cost(args.pythonfmu.resolve(), friction, args.steps, tmp), ref))
    lines = [
        "## Native plant FMU: cost per step (`benchmarks/bench_native.py`)",
        "",
        f"Machine: {machine()}; load average {os.getloadavg()[0]:.2f} at the end (the machine is shared: "
        f"expect about 2x spread between runs). One step = set the command, advance {DT * 1e6:g} us, read the position; "
        f"best of 3 runs of {args.steps} steps (200,000 in the C host). Friction on = HARDWARE_LIKE "
        "(8 friction sub-steps per step); off = coulomb_n = stribeck_n = 0.",
        "",
        "| implementation | friction | us/step | vs ffcore in process | vs pythonfmu FMU |",
        "|---|---|---|---|---|",
    ]
    pythonfmu = {label: cost for name, label, cost, _ in rows if "pythonfmu" in name}
    for name, label, cost, ref in rows:
        versus = f"{cost / pythonfmu[label]:.3g}x" if label in pythonfmu else "not measured"
        lines.append(f"| {name} | {label} | {cost * 1e6:.3f} | {cost / ref:.3g}x | {versus} |")
    if args.pythonfmu is None:
        lines += ["", "The pythonfmu StagePlant FMU was not measured: rerun with "
                      "`--pythonfmu path/to/StagePlant.fmu` to add its rows."]
    lines += ["", "Through fmpy most of the native FMU's cost is the Python side of the three calls (ctypes "
                  "argument conversion); the C host row is the plant itself."]
    text = "\n".join(lines)
    print(text)
    print(f"\nwrote {update_section('native', text)}")


if __name__ == "__main__":
    main()
