"""``ffc learn``: iterative learning control on the built-in physical stage (Algorithm 1, a faster law, a
corrective filter learned on a basis, or its sample-by-sample LMS adaptation)."""

from __future__ import annotations

import argparse
import sys

from ffcore.spec import BASIS_DEFAULT, ILC_ITERATIONS, LMS_STEP, PLANT_INPUT, UPDATE_LAWS

from ..common import (
    add_learning_options,
    add_model_options,
    add_option,
    add_plant_options,
    add_profile_options,
    add_quiet_option,
    add_spec_options,
    command_lines,
    int_at_least,
    learning_weights,
    limits_from_args,
    load_discrete,
    plant_params_from_args,
    positive_float,
    spec_from_args,
    warn,
)
from ..outdir import FOLDER, StagedOutput
from ..progress import Progress
from ..text import ms


def register(sub) -> None:
    p = sub.add_parser("learn", help="iterative learning control on the built-in physical stage",
                       description="Iterative learning control on the built-in stage with any model file, "
                                   "profile, initial design and plant parameters: Algorithm 1 (du = -alpha "
                                   "G*(y - y*)), a faster update law, a corrective filter u = u* + Phi theta "
                                   "learned on a basis of functions of the reference (--method basis; it carries "
                                   "over to other moves: --filter), or that filter adapted sample by sample "
                                   "within each move (--method lms).")
    add_model_options(p)
    add_spec_options(p)
    add_profile_options(p)
    add_plant_options(p)
    add_learning_options(p, laws=(*UPDATE_LAWS, "lms"))
    p.add_argument("--line-search", action="store_true", help="choose each step by exact line search on the model")
    p.add_argument("--q-filter", type=positive_float, default=None, metavar="HZ",
                   help="zero-phase low-pass on the learned correction with this cutoff [Hz] (robustness to "
                        "model error above it; e.g. 4000)")
    p.add_argument("--lms-step", type=positive_float, default=LMS_STEP, metavar="S",
                   help=f"normalised LMS step of --method lms, below the stability bound 2 (default {LMS_STEP:g})")
    p.add_argument("--train-length", type=positive_float, action="append", default=None, metavar="M",
                   help="with --method basis: also learn on a move of this length [m] (same profile; repeatable): "
                        "every iteration plays each training move once and takes one least-squares step on all "
                        "their errors, for a filter that carries over to other lengths")
    add_option(p, "--iterations", type=int_at_least(0), default=ILC_ITERATIONS)
    p.add_argument("--tol-error", type=positive_float, default=None, metavar="M",
                   help="stop when max |y - y*| is below this [m]")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write iterations.csv, command.csv, figures and (basis, lms) basis_filter.json here")
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FOLDER),))


def run(args) -> int:
    from ffcore.basis import BasisSpec
    from ffcore.basis_ilc import BasisFilter
    from ffcore.ilc import ILCOptions
    from ffcore.ilc_methods import LearningLaw
    from ffcore.plant import PhysicalPlant

    from .. import learning

    progress = Progress(quiet=args.quiet)
    spec = spec_from_args(args)
    params = plant_params_from_args(args)
    data, cont, dmodel = load_discrete(args.model, spec.sample_rate_hz)
    reference = args.reference if args.reference not in (None, "auto") else ("shifted" if args.initial == "zero"
                                                                             else "model")
    opts = ILCOptions(alpha=args.alpha, line_search=args.line_search, max_iterations=args.iterations,
                      tol_error=args.tol_error or 0.0)
    weight, basis_weight = learning_weights(args)
    basis_law = args.method in ("basis", "lms")
    law = None
    if args.method != "gradient" or args.q_filter is not None:
        if args.line_search:
            raise argparse.ArgumentTypeError("--line-search is Algorithm 1's; it cannot be combined with "
                                             f"--method {args.method} or --q-filter")
        law = LearningLaw(method="basis" if basis_law else args.method, weight=basis_weight if basis_law else weight,
                          alpha=args.alpha, q_cutoff_hz=args.q_filter, estimator=args.estimator,
                          basis=BasisSpec(families=args.basis or BASIS_DEFAULT, taps=args.taps,
                                          preview=args.preview).for_model(data.poles))
    start = BasisFilter.load(args.filter) if args.filter else None
    limits = limits_from_args(args)
    common = dict(profile_kind=args.profile, initial=args.initial, reference=reference,
                  reference_shift=args.reference_shift, j_max=args.j_max, progress=progress)
    done = []   # the trials finished so far: kept when the run is interrupted (Ctrl-C)
    try:
        if args.train_length:
            r = _campaign(args, spec, data, PhysicalPlant(cont, params), law, limits, start, done, common)
        elif args.method == "lms":
            r = learning.run_lms("learn", spec, data, PhysicalPlant(cont, params), law=law, step=args.lms_step,
                                 moves=args.iterations + 1, start_filter=start, on_iteration=done.append, **common)
        else:
            r = learning.run_learning("learn", spec, data, PhysicalPlant(cont, params), options=opts, law=law,
                                      limits=limits, final_value=args.final_value, start_filter=start,
                                      on_iteration=done.append, **common)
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
            if r.filter is not None:
                r.filter.save(stage.file("basis_filter.json"))
        extra = " and basis_filter.json" if r.filter is not None else ""
        progress(f"wrote {args.out}/iterations.csv, command.csv, figures{extra}")
    if r.filter is not None:
        progress("learned filter: " + ", ".join(f"{n} {t:.4g}" for n, t in zip(r.filter.names, r.filter.theta)))
    stopped = r.result.stopped
    if stopped.startswith(("diverging", "trial")):  # the divergence guard or a failed trial ended the run
        kept = f" (its command: {args.out}/command.csv)" if args.out else ""
        print(f"ffc learn: {stopped}{kept}", file=sys.stderr)
        return 1
    return 0


def _campaign(args, spec, data, plant, law, limits, start, done: list, common: dict):
    """``--train-length``: the basis law on several lengths in one campaign (ffc.learning.run_basis_campaign)."""
    from .. import learning

    if args.method != "basis":
        raise argparse.ArgumentTypeError(f"--train-length belongs to --method basis, not {args.method}")
    if limits.active:
        raise argparse.ArgumentTypeError("--train-length takes no drive limits (--u-max, --du-max, --d2u-max): the "
                                         "campaign on several moves does not check them")
    return learning.run_basis_campaign("learn", spec, data, plant, law=law, rounds=args.iterations,
                                       train_lengths=args.train_length, final_value=args.final_value,
                                       start_filter=start, on_iteration=done.append, **common)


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
