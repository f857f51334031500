"""``ffc learn``: iterative learning control on the built-in physical stage (Algorithm 1, a faster law, a
corrective filter learned on a basis, or its sample-by-sample LMS adaptation)."""

from __future__ import annotations

import argparse
import sys

from ffcore.spec import (
    BASIS_DEFAULT,
    BASIS_ESTIMATORS,
    BASIS_FAMILIES,
    BASIS_TAPS,
    BASIS_WEIGHT,
    ILC_ITERATIONS,
    ILC_WEIGHT,
    LMS_STEP,
    PLANT_INPUT,
    UPDATE_LAWS,
)

from ..common import (
    add_design_option,
    add_model_options,
    add_plant_options,
    add_profile_options,
    add_quiet_option,
    add_reference_options,
    add_spec_options,
    basis_families,
    int_at_least,
    load_discrete,
    nonnegative_float,
    plant_params_from_args,
    positive_float,
    spec_from_args,
)
from ..outdir import StagedOutput, check_writable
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
    add_design_option(p, "--initial", zero=True, help="initial command: a feedforward design or zero")
    add_reference_options(p)
    p.add_argument("--alpha", type=positive_float, default=None,
                   help="step size (default 2 / (G(1)^2 + ||G||inf^2), monotone on the exact model)")
    p.add_argument("--line-search", action="store_true", help="choose each step by exact line search on the model")
    p.add_argument("--method", choices=(*UPDATE_LAWS, "lms"), default="gradient",
                   help="update law: gradient (Algorithm 1, default), norm-optimal (min ||e+||^2 + w ||du||^2), "
                        "gauss-newton (truncated CG least squares), cg (conjugate gradients across trials), basis "
                        "(theta of a corrective filter by least squares), lms (theta adapted at every sample; the "
                        "iterations are moves played one after the other)")
    p.add_argument("--weight", type=nonnegative_float, default=None, metavar="W",
                   help=f"norm-optimal weight w on ||du||^2 (default {ILC_WEIGHT:g}; larger is slower and more "
                        f"cautious); with --method basis the weight on the FIR taps' scaled coefficient change "
                        f"(default {BASIS_WEIGHT:g}: plain least squares)")
    p.add_argument("--q-filter", type=positive_float, default=None, metavar="HZ",
                   help="zero-phase low-pass on the learned correction with this cutoff [Hz] (robustness to "
                        "model error above it; e.g. 4000)")
    b = p.add_argument_group("corrective filter (--method basis, lms)")
    b.add_argument("--basis", type=basis_families, default=None, metavar="FAMILIES",
                   help=f"basis families, comma-separated, of {', '.join(BASIS_FAMILIES)} (default "
                        f"{','.join(BASIS_DEFAULT)}: position to snap and Coulomb friction terms of y*)")
    b.add_argument("--taps", type=int_at_least(1), default=BASIS_TAPS,
                   help=f"taps of each FIR family (default {BASIS_TAPS})")
    b.add_argument("--preview", type=int_at_least(0), default=None,
                   help="taps on future samples of each FIR family (default (taps - 1) / 2)")
    b.add_argument("--estimator", choices=BASIS_ESTIMATORS, default=BASIS_ESTIMATORS[0],
                   help="ls: least squares through the model (default); iv: instrumental variables (the data's "
                        "Jacobian, unbiased under measurement noise)")
    b.add_argument("--lms-step", type=positive_float, default=LMS_STEP, metavar="S",
                   help=f"normalised LMS step, below the stability bound 2 (default {LMS_STEP:g})")
    b.add_argument("--filter", metavar="FILE", default=None,
                   help="start from this learned filter (basis_filter.json of an earlier run): with --iterations 0 "
                        "the filter is applied to this move without further trials")
    p.add_argument("--iterations", type=int_at_least(0), default=ILC_ITERATIONS,
                   help=f"learning trials after the initial one (default {ILC_ITERATIONS})")
    p.add_argument("--tol-error", type=positive_float, default=None, metavar="M",
                   help="stop when max |y - y*| is below this [m]")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write iterations.csv, command.csv, figures and (basis, lms) basis_filter.json here")
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ffcore.basis import BasisSpec
    from ffcore.basis_ilc import BasisFilter
    from ffcore.ilc import ILCOptions
    from ffcore.ilc_methods import LearningLaw
    from ffcore.plant import PhysicalPlant

    from .. import learning
    from ..csvio import write_columns

    progress = Progress(quiet=args.quiet)
    spec = spec_from_args(args)
    params = plant_params_from_args(args)
    if args.out:
        check_writable(args.out)
    data, cont, dmodel = load_discrete(args.model, spec.sample_rate_hz)
    reference = args.reference or ("shifted" if args.initial == "zero" else "model")
    opts = ILCOptions(alpha=args.alpha, line_search=args.line_search, max_iterations=args.iterations,
                      tol_error=args.tol_error or 0.0)
    basis_law = args.method in ("basis", "lms")
    if not basis_law:
        given = [flag for flag, value in (("--basis", args.basis), ("--preview", args.preview),
                                          ("--filter", args.filter)) if value is not None]
        if given:
            raise argparse.ArgumentTypeError(f"{', '.join(given)} belong to --method basis or lms, not "
                                             f"{args.method}")
    law = None
    if args.method != "gradient" or args.q_filter is not None:
        if args.line_search:
            raise argparse.ArgumentTypeError("--line-search is Algorithm 1's; it cannot be combined with "
                                             f"--method {args.method} or --q-filter")
        weight = args.weight if args.weight is not None else (BASIS_WEIGHT if basis_law else ILC_WEIGHT)
        if not basis_law and weight <= 0:
            raise argparse.ArgumentTypeError(f"--weight {weight!r} must be positive for --method {args.method}")
        law = LearningLaw(method="basis" if basis_law else args.method, weight=weight, alpha=args.alpha,
                          q_cutoff_hz=args.q_filter, estimator=args.estimator,
                          basis=BasisSpec(families=args.basis or BASIS_DEFAULT, taps=args.taps, preview=args.preview))
    start = BasisFilter.load(args.filter) if args.filter else None
    common = dict(profile_kind=args.profile, initial=args.initial, reference=reference,
                  reference_shift=args.reference_shift, j_max=args.j_max, progress=progress)
    if args.method == "lms":
        r = learning.run_lms("learn", spec, data, PhysicalPlant(cont, params), law=law, step=args.lms_step,
                             moves=args.iterations + 1, start_filter=start, **common)
    else:
        r = learning.run_learning("learn", spec, data, PhysicalPlant(cont, params), options=opts, law=law,
                                  start_filter=start, **common)
    its = r.result.iterations
    best = r.result.best_iteration
    progress(f"stopped: {r.result.stopped}")
    progress(f"best iteration {best.iteration}: max |y - y*| {best.max_abs_error_m * 1e6:.3f} um, settle "
             f"{ms(best.settle_s)}")
    if args.out:
        with StagedOutput(args.out) as stage:
            nan = float("nan")
            write_columns(stage.file("iterations.csv"),
                          ["iteration", "settle_s", "max_abs_error_m", "rms_error_m", "error_norm_m", "alpha", "update_max_m"],
                          [[i.iteration for i in its], [nan if i.settle_s is None else i.settle_s for i in its],
                           [i.max_abs_error_m for i in its], [i.rms_error_m for i in its],
                           [i.error_norm for i in its], [i.alpha for i in its], [i.update_norm for i in its]])
            t = [k * r.dt for k in range(best.command.size)]
            write_columns(stage.file("command.csv"), ["time_s", PLANT_INPUT], [t, best.command])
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
