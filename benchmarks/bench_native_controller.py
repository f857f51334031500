"""The native plant + native controller at 100 kHz: step times and steps/s of whole trials, beside the pythonfmu pair.

Measured, each over whole trials (1084 steps, the default move) with the controller learning:

(a) through ``ffc cosim``'s master (``ffc.cosim.run_trials``): steps/s of its stepping loop
    (``TrialRecord.loop_seconds``) and of the whole trial (instantiation, initialization, loop, the
    learning update, freeing); the median and worst step from a copy of that loop with each step
    timed (the same seven FMI calls through ``ffc.cosim.Slave``);
(b) in a C loop calling the FMI functions (``benchmarks/native_bench_host.c pair``): every step
    timed with CLOCK_MONOTONIC; the trial's last step (learning update + hand-over of the state file to
    the controller's writer thread) apart, and fmi2Terminate + fmi2FreeInstance (which wait for the file);
(c) the pythonfmu pair (StagePlant.fmu + ILCController.fmu) through ``ffc cosim`` (a C host cannot
    load pythonfmu FMUs without libpython preloaded; issue 12, item 2);
(d) the learning update alone: the C core (``ilc_core.c`` through ffc.native.core_library's
    ctypes calls: about 1 us of overhead per call) against one ``scipy.signal.sosfilt`` pass of the
    model over the same record, and ffcore's Python update, for Algorithm 1 and norm-optimal ILC,
    at the trial's length and longer.

Friction on = the plant's HARDWARE_LIKE defaults (8 friction sub-steps per 10 us step); off =
coulomb_n = stribeck_n = 0. Writes its two sections of docs/benchmarks.md (the FMUs; (d) apart). Run:
``python benchmarks/bench_native_controller.py [--trials 8]`` (a few minutes on 2 cores), or
``--updates-only`` for (d) alone.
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

import numpy as np  # noqa: E402
import scipy.signal as sig  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from _docs import machine, update_section  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402

from ffc.cosim import CosimSetup, Slave, run_trial, run_trials  # noqa: E402
from ffc.cosim.native_loop import native_loop  # noqa: E402
from ffc.fmus import FMU_SOURCES, build_fmu  # noqa: E402
from ffc.native import build_native_controllers, build_native_plant, find_c_compiler  # noqa: E402
from ffc.native.core_library import load_core  # noqa: E402
from ffc.native.fmi_headers import header_dir  # noqa: E402
from ffcore import ContinuousModel, load_model, zoh  # noqa: E402
from ffcore.ilc import gradient_update, safe_step  # noqa: E402
from ffcore.ilc_methods import norm_optimal_update  # noqa: E402
from ffcore.norm_optimal import lq_realisation, norm_optimal_gains  # noqa: E402

FRICTION_OFF = {"coulomb_n": 0.0, "stribeck_n": 0.0}
T = 1e-5
LAWS = ("gradient", "norm-optimal")


def progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- (a), (c) through ffc cosim
def _setup(plant, controller, folder: pathlib.Path, *, friction: bool, law: str, stop=None) -> CosimSetup:
    folder.mkdir(parents=True, exist_ok=True)
    return CosimSetup.load(plant, controller, plant_params={} if friction else FRICTION_OFF, stop=stop,
                           controller_params={"learning_state_file": str(folder / "ls.json"), "update_law": law})


def cosim_rates(plant, controller, trials: int, folder: pathlib.Path, *, friction: bool, law: str,
                stepping: str = "auto") -> dict:
    """Steps/s of ffc cosim's loop over whole trials (the trial end included), of whole runs, and of the
    loop without the trial's last step (runs stopped one sample short: no update, no file)."""
    setup = _setup(plant, controller, folder, friction=friction, law=law)
    t0 = time.perf_counter()
    records = run_trials(setup, trials, progress=lambda _m: None, stepping=stepping)
    whole = (time.perf_counter() - t0) / trials
    n = records[0].time.size
    short = _setup(plant, controller, folder / "short", friction=friction, law=law, stop=(n - 1) * T)
    cut = min(run_trial(short, stepping=stepping).loop_seconds for _ in range(max(2, trials // 2)))
    return {"steps": n, "loop_steps_per_s": n / min(r.loop_seconds for r in records),
            "trial_steps_per_s": n / whole, "stepping_steps_per_s": (n - 1) / cut}


def cosim_step_times(plant, controller, folder: pathlib.Path, *, friction: bool, law: str) -> dict:
    """One trial through ffc cosim's C loop with every step timed (the Slaves and calls of run_trial)."""
    setup = _setup(plant, controller, folder, friction=friction, law=law)
    with Slave(setup.controller, "controller", start_values=dict(setup.controller_params)) as ctl, \
            Slave(setup.plant, "plant", start_values=dict(setup.plant_params)) as p:
        n = int(ctl.get("trial_samples"))
        loop = native_loop(p, ctl)
        y, u, e, ns = (np.zeros(n) for _ in range(4))
        loop.run(plant_input=p.vr("command_m"), plant_output=p.vr("position_m"), ctl_input=ctl.vr("position_m"),
                 ctl_output=ctl.vr("command_m"), ctl_error=ctl.vr("tracking_error_m"), k0=0, k1=n, h=T, y=y, u=u,
                 e=e, ns=ns)
    return {"median_us": float(np.median(ns)) * 1e-3, "worst_before_last_us": float(ns[:-1].max()) * 1e-3,
            "last_us": float(ns[-1]) * 1e-3}


# --------------------------------------------------------------------------- (b) the C loop
def c_pair(host, plant, controller, trials: int, folder: pathlib.Path, *, friction: bool, state: bool,
           law: str = "gradient") -> dict:
    mp, mc = read_model_description(str(plant)), read_model_description(str(controller))
    xp = pathlib.Path(extract(str(plant), str(folder / "p")))
    xc = pathlib.Path(extract(str(controller), str(folder / "c")))
    vp = {v.name: v.valueReference for v in mp.modelVariables}
    vc = {v.name: v.valueReference for v in mc.modelVariables}
    n = int(next(v.start for v in mc.modelVariables if v.name == "trial_samples"))
    h = float(next(v.start for v in mc.modelVariables if v.name == "sample_period_s"))
    args = [str(host), "pair", str(xp / "binaries/linux64/StagePlantNative.so"), mp.guid,
            str(xc / "binaries/linux64/ILCControllerNative.so"), mc.guid, str(trials), str(n), repr(h),
            str(int(friction)), str(folder / "ls.json") if state else "-", str(vp["command_m"]),
            str(vp["position_m"]), str(vp["coulomb_n"]), str(vp["stribeck_n"]), str(vc["position_m"]),
            str(vc["command_m"]), str(vc["learning_state_file"]), str(vc["update_law"]), law]
    out = subprocess.run(args, capture_output=True, text=True, check=True).stdout
    rows = [dict(zip(line.split()[0::2], map(float, line.split()[1::2]))) for line in out.splitlines()]
    whole = [n / r["loop_s"] for r in rows]
    stepping = [(n - 1) / (r["loop_s"] - r["last_ns"] * 1e-9) for r in rows]
    return {"steps_per_s": max(whole), "median_steps_per_s": float(np.median(whole)),
            "stepping_steps_per_s": max(stepping), "median_stepping_steps_per_s": float(np.median(stepping)),
            "median_us": float(np.median([r["median_ns"] for r in rows])) * 1e-3,
            "worst_before_last_us": max(r["worst_before_last_ns"] for r in rows) * 1e-3,
            "last_us": float(np.median([r["last_ns"] for r in rows])) * 1e-3,
            "end_us": float(np.median([r["end_ns"] for r in rows])) * 1e-3}


# --------------------------------------------------------------------------- (d) the learning update
def best(fn, repeats: int) -> float:
    out = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def update_costs(folder: pathlib.Path, sizes) -> list[dict]:
    core = load_core(folder)
    model = zoh(ContinuousModel.from_data(load_model()), 100e3)
    g = model.as_filter()
    sos = np.ascontiguousarray(g.sos)
    alpha = safe_step(model)
    rows = []
    for n in sizes:
        # a trial-like error: a decaying oscillation plus noise
        k = np.arange(n)
        e = 1e-6 * np.exp(-k / max(n / 5, 50)) * np.sin(2 * np.pi * 6.9e3 * k / 100e3)
        e += 1e-8 * np.random.default_rng(0).standard_normal(n)
        bound = core.bind(g, n, None)
        reps = max(10, int(2e5 // n))  # best of at least 10: the shared machine spreads single runs 2x
        t_sos = best(lambda: sig.sosfilt(sos, e), reps)
        t_c = best(lambda: core.gradient_update(g, e, alpha, bound=bound), reps)
        t_py = best(lambda: gradient_update(model, e, alpha), reps)
        rows.append({"law": "gradient", "n": n, "sosfilt_ms": t_sos * 1e3, "c_ms": t_c * 1e3, "py_ms": t_py * 1e3})
        if n <= 100_000:
            hold = n - 300              # the held tail of a trial
            t0 = time.perf_counter()
            gains = core.norm_optimal_gains(lq_realisation(model), n, 0.01, hold_from=hold)
            t_gc = time.perf_counter() - t0
            t0 = time.perf_counter()
            norm_optimal_gains(model, 0.01, n, hold)
            norm_optimal_update(model, e, weight=0.01, hold_from=hold)   # the first call builds the blocked passes
            t_gpy = time.perf_counter() - t0
            t_c = best(lambda: core.norm_optimal_update(gains, e), reps)
            t_py = best(lambda: norm_optimal_update(model, e, weight=0.01, hold_from=hold), max(3, reps // 10))
            rows.append({"law": "norm-optimal", "n": n, "sosfilt_ms": t_sos * 1e3, "c_ms": t_c * 1e3,
                         "py_ms": t_py * 1e3, "c_gains_ms": t_gc * 1e3, "py_gains_ms": t_gpy * 1e3})
        progress(f"update costs at n = {n}: done")
    return rows


def update_table(updates: list[dict], load_before: float) -> str:
    lines = [
        "### The learning update against one sosfilt pass (`benchmarks/bench_native_controller.py`)",
        "",
        f"Machine: {machine()}; load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after (shared: "
        "about 2x spread between runs). C core through ctypes (about 1 us of call overhead included), one "
        "`scipy.signal.sosfilt` pass of the model's 5 sections over the same record, ffcore's Python update "
        "(norm-optimal: with its residual check, three more SOS passes); best of several runs. Norm-optimal "
        "with w = 0.01 and the tail held from N - 300; its gains (the Riccati recursion, once per model, w, N "
        "and hold) timed apart.",
        "",
        "| update law | N | one sosfilt pass [ms] | C update [ms] | C / sosfilt | Python update [ms] | "
        "gains once, C / Python [ms] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in updates:
        once = f"{r['c_gains_ms']:.1f} / {r['py_gains_ms']:.0f}" if "c_gains_ms" in r else ""
        lines.append(f"| {r['law']} | {r['n']:,} | {r['sosfilt_ms']:.3f} | {r['c_ms']:.3f} | "
                     f"{r['c_ms'] / r['sosfilt_ms']:.2f} | {r['py_ms']:.3f} | {once} |")
    lines += ["", "Algorithm 1 in C is one adjoint pass (time-reversed sections) plus the step. Norm-optimal is "
                  "the exact finite-horizon LQ solve (ffcore/norm_optimal.py, docs/design/learning.md): one backward "
                  "pass for the costate and one forward pass, about 10 nx flops per sample (nx = 10 states, A "
                  "sparse: 20 nonzeros), against the 5 sections' 45 of sosfilt. Target for both: at most 3x one "
                  "sosfilt pass."]
    return "\n".join(lines)


# --------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=8, help="trials per measured campaign (default 8)")
    ap.add_argument("--updates-only", action="store_true",
                    help="measure only the learning update against one sosfilt pass (its own section)")
    args = ap.parse_args()
    load_before = os.getloadavg()[0]
    if args.updates_only:
        with tempfile.TemporaryDirectory(prefix="ffc-bench-ctl-") as tmp:
            text = update_table(update_costs(pathlib.Path(tmp), (1084, 10_000, 100_000, 1_000_000)), load_before)
        print(text)
        print(f"\nwrote {update_section('native_controller_update', text)}")
        return
    with tempfile.TemporaryDirectory(prefix="ffc-bench-ctl-") as tmp:
        tmp = pathlib.Path(tmp)
        progress("building the native plant and controllers, and the pythonfmu pair")
        plant = build_native_plant(tmp)
        controller = build_native_controllers(tmp)[0]
        py_plant, py_ctl = (build_fmu(spec, tmp) for spec in FMU_SOURCES)
        host = tmp / "native_bench_host"
        subprocess.run([*find_c_compiler(), "-O2", "-std=c99", "-I", str(header_dir()), "-o", str(host),
                        str(HERE / "native_bench_host.c"), "-ldl"], check=True)
        rows = []
        for friction in (True, False):
            label = "on" if friction else "off"
            for law in LAWS:
                progress(f"friction {label}, {law}: ffc cosim (C loop, then the Python loop)")
                a = cosim_rates(plant, controller, args.trials, tmp / f"a-{label}-{law}", friction=friction, law=law)
                a.update(cosim_step_times(plant, controller, tmp / f"s-{label}-{law}", friction=friction, law=law))
                a_py = cosim_rates(plant, controller, max(2, args.trials // 4), tmp / f"p-{label}-{law}",
                                   friction=friction, law=law, stepping="python")
                progress(f"friction {label}, {law}: C host")
                b = c_pair(host, plant, controller, args.trials, tmp / f"b-{label}-{law}", friction=friction,
                           state=True, law=law)
                progress(f"friction {label}, {law}: the pythonfmu pair")
                c = cosim_rates(py_plant, py_ctl, max(2, args.trials // 4), tmp / f"c-{label}-{law}",
                                friction=friction, law=law)
                rows.append((label, law, a, a_py, b, c))
        nostate = c_pair(host, plant, controller, args.trials, tmp / "b-nostate", friction=False, state=False)
        updates = update_costs(tmp, (1084, 10_000, 100_000, 1_000_000))
    load_after = os.getloadavg()[0]
    n = rows[0][2]["steps"]
    lines = [
        "## Native controller FMU: plant + controller at 100 kHz (`benchmarks/bench_native_controller.py`)",
        "",
        f"Machine: {machine()}; load average {load_before:.2f} before, {load_after:.2f} after (the machine is "
        "shared: expect about 2x spread between runs). Whole trials of "
        f"{n} steps (the default move at 100 kHz), {args.trials} per campaign, the controller learning with its "
        "state file; friction on = HARDWARE_LIKE (8 friction sub-steps per step), off = no Coulomb/Stribeck "
        "friction. Step = the master's exchange: plant output to the controller, command to the plant, both "
        "fmi2DoStep. Real time is 1e5 steps/s.",
        "",
        "Steps/s: over the whole trial, the last step included (it runs the learning update and hands the "
        "state file to the controller's writer thread, ffc/native/c/ilc_writer.c); *stepping*: the steps before "
        "it. The file (fsync: a few ms on this machine's disk) is written while fmi2Terminate and "
        "fmi2FreeInstance wait for it: *end*, their time, is outside the loop (and inside ffc cosim's "
        "with-instantiation figure). ffc cosim steps two native FMUs in C (ffc/cosim/native_loop.py); its "
        "Python loop through fmpy is shown beside it. Median and worst step: steps before the trial's last. "
        "C host steps/s: the best and the median trial of the campaign.",
        "",
        "| friction | update law | ffc cosim steps/s: whole trial / stepping / with instantiation | ffc cosim "
        "median / worst step [us] | ffc cosim, Python loop: steps/s | C host steps/s, best (median): whole trial "
        "/ stepping | C host median / worst step [us] | last step (update + hand-over) [ms] | end: terminate + "
        "free (the file) [ms] | pythonfmu pair, ffc cosim: steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, law, a, a_py, b, c in rows:
        lines.append(f"| {label} | {law} | {a['loop_steps_per_s']:,.0f} / {a['stepping_steps_per_s']:,.0f} / "
                     f"{a['trial_steps_per_s']:,.0f} | {a['median_us']:.2f} / {a['worst_before_last_us']:.1f} | "
                     f"{a_py['loop_steps_per_s']:,.0f} | {b['steps_per_s']:,.0f} ({b['median_steps_per_s']:,.0f}) / "
                     f"{b['stepping_steps_per_s']:,.0f} ({b['median_stepping_steps_per_s']:,.0f}) "
                     f"| {b['median_us']:.3f} / {b['worst_before_last_us']:.1f} | {b['last_us'] * 1e-3:.3f} | "
                     f"{b['end_us'] * 1e-3:.2f} | {c['loop_steps_per_s']:,.0f} |")
    lines += [
        "",
        f"Without a learning-state file (C host, friction off, gradient): {nostate['steps_per_s']:,.0f} steps/s "
        f"over the whole trial, median step {nostate['median_us']:.3f} us, worst {nostate['worst_before_last_us']:.1f} "
        f"us, last step (the learning update alone) {nostate['last_us']:,.0f} us. The pythonfmu pair cannot run "
        "in the C host (no libpython there; issue 12, item 2). Targets: >= 1e6 steps/s in the C host, >= 1e5 "
        "through ffc cosim (real time); the friction sub-steps of the plant (about 1 us per step) dominate "
        "the C host's step: the controller's own step is the difference between the friction-on and -off rows "
        "and the plant's figures in the section above.",
    ]
    text = "\n".join(lines)
    print(text)
    print(f"\nwrote {update_section('native_controller', text)}")
    text = update_table(updates, load_before)
    print(text)
    print(f"\nwrote {update_section('native_controller_update', text)}")


if __name__ == "__main__":
    main()
