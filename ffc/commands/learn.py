"""``ffc learn``: iterative learning control on the built-in physical stage (Algorithm 1 or a faster law)."""

from __future__ import annotations

import argparse
import sys

from ffcore.spec import ILC_ITERATIONS, PLANT_INPUT, UPDATE_LAWS

from ..common import (
    add_learning_options,
    add_model_options,
    add_plant_options,
    add_profile_options,
    add_quiet_option,
    add_spec_options,
    command_lines,
    int_at_least,
    limits_from_args,
    load_discrete,
    plant_params_from_args,
    positive_float,
    spec_from_args,
    warn,
)
from ..outdir import StagedOutput, check_writable
from ..progress import Progress
from ..text import ms


def register(sub) -> None:
    p = sub.add_parser("learn", help="iterative learning control on the built-in physical stage",
                       description="Iterative learning control on the built-in stage with any model file, "
                                   "profile, initial design and plant parameters: Algorithm 1 (du = -alpha "
                                   "G*(y - y*)) or a faster update law (--method).")
    add_model_options(p)
    add_spec_options(p)
    add_profile_options(p)
    add_plant_options(p)
    add_learning_options(p, laws=UPDATE_LAWS)
    p.add_argument("--line-search", action="store_true", help="choose each step by exact line search on the model")
    p.add_argument("--q-filter", type=positive_float, default=None, metavar="HZ",
                   help="zero-phase low-pass on the learned correction with this cutoff [Hz] (robustness to "
                        "model error above it; e.g. 4000)")
    p.add_argument("--iterations", type=int_at_least(0), default=ILC_ITERATIONS,
                   help=f"learning trials after the initial one (default {ILC_ITERATIONS})")
    p.add_argument("--tol-error", type=positive_float, default=None, metavar="M",
                   help="stop when max |y - y*| is below this [m]")
    p.add_argument("--out", metavar="DIR", default=None, help="write iterations.csv, command.csv and figures here")
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ffcore.ilc import ILCOptions
    from ffcore.ilc_methods import LearningLaw
    from ffcore.plant import PhysicalPlant

    from .. import learning

    progress = Progress(quiet=args.quiet)
    spec = spec_from_args(args)
    params = plant_params_from_args(args)
    if args.out:
        check_writable(args.out)
    data, cont, dmodel = load_discrete(args.model, spec.sample_rate_hz)
    reference = args.reference or ("shifted" if args.initial == "zero" else "model")
    opts = ILCOptions(alpha=args.alpha, line_search=args.line_search, max_iterations=args.iterations,
                      tol_error=args.tol_error or 0.0)
    law = None
    if args.method != "gradient" or args.q_filter is not None:
        if args.line_search:
            raise argparse.ArgumentTypeError("--line-search is Algorithm 1's; it cannot be combined with "
                                             f"--method {args.method} or --q-filter")
        law = LearningLaw(method=args.method, weight=args.weight, alpha=args.alpha, q_cutoff_hz=args.q_filter)
    limits = limits_from_args(args)
    done = []   # the trials finished so far: kept when the run is interrupted (Ctrl-C)
    try:
        r = learning.run_learning("learn", spec, data, PhysicalPlant(cont, params), profile_kind=args.profile,
                                  initial=args.initial, reference=reference, options=opts,
                                  reference_shift=args.reference_shift, j_max=args.j_max, law=law, limits=limits,
                                  final_value=args.final_value, progress=progress, on_iteration=done.append)
    except KeyboardInterrupt:
        if args.out and done:
            best = min(done, key=lambda i: i.error_norm)
            with StagedOutput(args.out) as stage:
                _write_iterations(stage, done, best, 1.0 / spec.sample_rate_hz, holds=None)
            progress(f"interrupted after trial {done[-1].iteration}: wrote {args.out}/iterations.csv and command.csv "
                     f"(trial {best.iteration}, the best so far; no figures)")
        raise
    its = r.result.iterations
    best = r.result.best_iteration
    holds = [r.holds[i.iteration].holds and i.settle_s is not None for i in its]
    progress(f"stopped: {r.result.stopped}")
    progress(f"best iteration {best.iteration}: max |y - y*| {best.max_abs_error_m * 1e6:.3f} um, settle "
             f"{ms(best.settle_s)}"
             f"{'' if best.settle_s is None else (', holds' if holds[best.iteration] else ', does not hold')}")
    from ffcore.limits import command_peaks, move_warning

    peaks = command_peaks(best.command, r.dt)
    for line in command_lines(peaks, limits):
        progress(line)
    for w in dict.fromkeys([*r.warnings, move_warning(peaks, spec.length_m, what="the best command")]):
        if w:
            warn("learn", w)
    if args.out:
        with StagedOutput(args.out) as stage:
            _write_iterations(stage, its, best, r.dt, holds=holds)
            learning.learning_figures(r, spec, stage)
        progress(f"wrote {args.out}/iterations.csv, command.csv and figures")
    stopped = r.result.stopped
    if stopped.startswith(("diverging", "trial")):  # the divergence guard or a failed trial ended the run
        kept = f" (its command: {args.out}/command.csv)" if args.out else ""
        print(f"ffc learn: {stopped}{kept}", file=sys.stderr)
        return 1
    return 0


def _write_iterations(stage, its, best, dt: float, holds: list[bool] | None) -> None:
    """iterations.csv (one row per trial) and command.csv (the command of `best`) into `stage`.

    `holds` per trial, or None when unknown (an interrupted run: the column is NaN).
    """
    from ..csvio import write_columns

    nan = float("nan")
    write_columns(stage.file("iterations.csv"),
                  ["iteration", "settle_s", "holds", "max_abs_error_m", "rms_error_m", "error_norm_m", "alpha",
                   "update_max_m"],
                  [[i.iteration for i in its], [nan if i.settle_s is None else i.settle_s for i in its],
                   [nan] * len(its) if holds is None else [float(h) for h in holds],
                   [i.max_abs_error_m for i in its], [i.rms_error_m for i in its],
                   [i.error_norm for i in its], [i.alpha for i in its], [i.update_norm for i in its]])
    t = [k * dt for k in range(best.command.size)]
    write_columns(stage.file("command.csv"), ["time_s", PLANT_INPUT], [t, best.command])
