"""Python FMUs in C hosts: N consecutive whole-trial runs per host must all exit 0, cleanly.

Builds StagePlant.fmu and ILCController.fmu (pythonfmu, behind the C-host trampoline) and
StagePlantNative.fmu, then runs, in a clean environment (no LD_PRELOAD, no activated virtual
environment):

* fmusim:   ILCController.fmu and StagePlant.fmu in turn, each over one whole trial with its
            reference input (_in.csv);
* fmuCheck: the same in the FMU Compliance Checker;
* ecos:     an SSP (ffc export-ssp) of StagePlant.fmu + ILCController.fmu, both Python FMUs in
            one C process, one whole trial;
* fmpy:     a fresh interpreter simulating ILCController.fmu with fmpy.simulate_fmu, leaving
            normally (interpreter teardown included).

A run counts as clean when the host exits 0 and reports no warning or error (the FMU's own
messages included). Prints the counts and writes them to docs/benchmarks.md.
Run:  FFC_SHARED=/work/shared python benchmarks/bench_hosts_stress.py [--runs 50]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import collections  # noqa: E402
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
from ffc.cosim import CosimSetup  # noqa: E402
from ffc.fmus import build_all  # noqa: E402
from ffc.native import build_native_plant  # noqa: E402
from ffc.ssp import write_ssp  # noqa: E402

FMPY_RUN = r"""
import sys
from fmpy import read_csv, simulate_fmu
d = sys.argv[1]
opt = dict(l.split(',') for l in open(d + '/ILCController_ref.opt').read().splitlines())
res = simulate_fmu(d + '/ILCController.fmu', input=read_csv(d + '/ILCController_in.csv'), start_time=0.0,
                   stop_time=float(opt['StopTime']), step_size=float(opt['StepSize']),
                   output_interval=float(opt['StepSize']), output=['command_m'])
print(len(res))
"""


def opt(d: pathlib.Path, name: str) -> dict:
    return {k.strip(): float(v) for k, v in (ln.split(",") for ln in (d / f"{name}_ref.opt").read_text().splitlines())}


def one_run(host: str, d: pathlib.Path, work: pathlib.Path, ssp, i: int) -> tuple[bool, str]:
    name = ("ILCController", "StagePlant")[i % 2]   # the C hosts alternate between the two Python FMUs
    o = opt(d, name)
    stop, step = o["StopTime"], o["StepSize"]
    if host == "fmusim":
        r = hosts.run_fmusim(d / f"{name}.fmu", stop=stop, step=step, output=work / "o.csv",
                             input_csv=d / f"{name}_in.csv")
    elif host == "fmuCheck":
        r = hosts.run_fmucheck(d / f"{name}.fmu", stop=stop, step=step, output=work / "o.csv",
                               input_csv=d / f"{name}_in.csv")
    elif host == "ecos":
        r = hosts.run_ecos(ssp.path, stop=ssp.stop_time_s, step=ssp.step_s, workdir=work)
    else:
        o = opt(d, "ILCController")
        stop, step = o["StopTime"], o["StepSize"]
        p = subprocess.run([sys.executable, "-c", FMPY_RUN, str(d)], capture_output=True, text=True, timeout=600)
        ok = p.returncode == 0 and p.stdout.strip() == str(round(stop / step) + 1)
        return ok, "" if ok else f"exit {p.returncode}: {p.stderr.strip()[-300:]}"
    return r.clean, "" if r.clean else r.describe()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50, help="consecutive runs per host (default 50)")
    ap.add_argument("--hosts", default="fmusim,fmuCheck,ecos,fmpy", help="comma-separated subset")
    ap.add_argument("--no-docs", action="store_true", help="print only")
    args = ap.parse_args(argv)
    chosen = [h.strip() for h in args.hosts.split(",") if h.strip()]
    with tempfile.TemporaryDirectory(prefix="ffc-stress-") as tmp:
        d = pathlib.Path(tmp)
        print("building the FMUs ...", flush=True)
        build_all(d, progress=lambda _m: None)
        build_native_plant(d)
        ssp = write_ssp(d / "loop.ssp", CosimSetup.load(d / "StagePlant.fmu", d / "ILCController.fmu"))
        counts = collections.OrderedDict()
        for host in chosen:
            try:
                {"fmusim": hosts.fmusim, "fmuCheck": hosts.fmucheck, "ecos": hosts.ecos}.get(host, lambda: None)()
            except hosts.HostUnavailable as exc:
                print(f"{host}: skipped ({exc})")
                continue
            clean, failures, t0 = 0, [], time.perf_counter()
            for i in range(args.runs):
                work = d / f"{host}_{i}"
                work.mkdir()
                ok, why = one_run(host, d, work, ssp, i)
                clean += ok
                if not ok:
                    failures.append(f"run {i + 1}: {why}")
                print(f"{host}: run {i + 1}/{args.runs} {'ok' if ok else 'FAILED ' + why}", flush=True)
            counts[host] = (clean, args.runs, time.perf_counter() - t0, failures)
    load = os.getloadavg()
    rows = "\n".join(f"| {h} | {c} / {n} | {t / n:.1f} |" for h, (c, n, t, _f) in counts.items())
    fails = "".join(f"\n- {h}: " + "; ".join(f[:3]) for h, (_c, _n, _t, f) in counts.items() if f)
    what = {"fmusim": "ILCController.fmu and StagePlant.fmu in turn, whole trial, reference input",
            "fmuCheck": "the same, FMU Compliance Checker",
            "ecos": "SSP of StagePlant.fmu + ILCController.fmu (both Python), whole trial",
            "fmpy": "fresh interpreter, fmpy.simulate_fmu, normal exit"}
    md = f"""## Python FMUs in C hosts: consecutive whole-trial runs (`benchmarks/bench_hosts_stress.py`)

Machine: {machine()}; shared with other work (load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}).
Clean = exit status 0 and no warning or error from the host or the FMU; no LD_PRELOAD, no
activated virtual environment (ffc/trampoline, docs/design/c_hosts.md).

| host | clean runs | s per run |
|---|---|---|
{rows}

Runs: {"; ".join(f"{h}: {what[h]}" for h in counts)}.{fails}
"""
    print(md)
    if not args.no_docs:
        print(f"wrote {update_section('hosts_stress', md)}")
    return 0 if all(c == n for c, n, _t, _f in counts.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
