"""``ffc sweep``: feedforward and learning over a population of plants (local pool or Dask cluster)."""

from __future__ import annotations

from ..common import add_option, add_quiet_option, int_at_least, positive_float
from ..progress import Progress
from ..sweep.settings import SETTINGS
from ..outdir import FOLDER


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="feedforward and learning over a population of plants (local pool or Dask cluster)",
        description="Run the feedforward trial and the learning trials on every case of a population of plants "
                    "(the built-in stage's parameters, or a vendor FMU's) and report which fraction settles within "
                    "epsilon by trial k. Cases run on a local process pool (--workers) or an existing Dask cluster "
                    "(--scheduler); each finished case is appended to OUT/cases.jsonl at once, and rerunning the "
                    "same sweep into the same folder resumes it.")
    p.add_argument("file", nargs="?", metavar="SWEEP.toml", help="sweep file (see ffc.sweep.config); optional")
    g = p.add_argument_group("population")
    g.add_argument("--param", action="append", default=[], metavar="NAME=LOW:HIGH:COUNT|NAME=v1,v2,...",
                   help="a swept parameter: COUNT evenly spaced levels, a list of values, or LOW:HIGH (continuous, "
                        "Latin hypercube only). Plant parameters (or the vendor FMU's) and settings; repeatable")
    g.add_argument("--plant-param", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a plant parameter at a value (repeatable)")
    add_option(g, "--linear", action="store_true")
    g.add_argument("--sampling", choices=("grid", "lhs"), default=None, help="grid (default) or lhs (Latin hypercube)")
    g.add_argument("--samples", type=int_at_least(1), default=None, metavar="N", help="Latin hypercube: number of cases")
    g.add_argument("--seed", type=int_at_least(0), default=None, help="Latin hypercube: seed of the samples (default 0)")
    add_option(g, "--model", default=None)
    f = p.add_argument_group("vendor FMU plant (instead of the built-in stage)")
    f.add_argument("--fmu", metavar="PLANT.fmu", default=None, help="the plant FMU")
    add_option(f, "--controller", default=None)
    add_option(f, "--plant-input", default=None)   # None: the sweep file's, else the default
    add_option(f, "--plant-output", default=None)
    s = p.add_argument_group("case settings (SI units; fixed unless swept with --param NAME=...)")
    for st in SETTINGS:
        kind = {int: int, float: float}.get(st.kind, str)
        if st.allowed():  # a choice: argparse lists the choices, as every command does
            s.add_argument(st.flag, dest=f"set_{st.name}", choices=st.allowed(), default=None, help=st.help)
        else:
            s.add_argument(st.flag, dest=f"set_{st.name}", type=kind, default=None,
                           metavar=st.metavar or st.name.upper(), help=st.help)
    e = p.add_argument_group("execution")
    e.add_argument("--workers", type=int_at_least(1), default=None, metavar="N",
                   help="local worker processes (default: the cores available; 1 = in this process)")
    e.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on an existing Dask distributed cluster (tcp://host:8786); needs ffcore[sweep]")
    e.add_argument("--connect-timeout", type=positive_float, default=10.0, metavar="S",
                   help="seconds to reach the scheduler and find a worker (default 10)")
    e.add_argument("--retry-failed", action="store_true", help="run again the cases recorded as failed")
    p.add_argument("--heatmap", metavar="X,Y", default=None, help="the two swept parameters of the heat map "
                                                                "(default: the first two numeric ones)")
    p.add_argument("--out", metavar="DIR", default="sweep", help="output folder (default ./sweep)")
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FOLDER),))


def run(args) -> int:
    from ..sweep.config import Overrides, load_spec
    from ..sweep.run import run_sweep

    progress = Progress(quiet=args.quiet)
    settings = {st.name: getattr(args, f"set_{st.name}") for st in SETTINGS
                if getattr(args, f"set_{st.name}") is not None}
    overrides = Overrides(params=args.param, plant_params=args.plant_param, settings=settings,
                          sampling=args.sampling, samples=args.samples, seed=args.seed, model=args.model,
                          linear=args.linear, fmu=args.fmu, controller=args.controller,
                          plant_input=args.plant_input, plant_output=args.plant_output)
    spec = load_spec(args.file, overrides)
    heatmap = [h.strip() for h in args.heatmap.split(",")] if args.heatmap else None
    result = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                       connect_timeout=args.connect_timeout, retry_failed=args.retry_failed, heatmap=heatmap,
                       progress=progress)
    counts = {}
    for row in result.rows:
        counts[row["outcome"]] = counts.get(row["outcome"], 0) + 1
    progress(f"{result.cases} cases ({result.ran} run now, {result.skipped} resumed): "
             + ", ".join(f"{v} {k}" for k, v in counts.items()))
    progress(f"wrote {args.out}/" + f", {args.out}/".join(result.outputs))
    return 0
