"""``ffc export-fmu``: a native (C) co-simulation FMU of the built-in stage plant or, with
``--controller``, of the feedforward + ILC controller, for any model file. No Python at run time."""

from __future__ import annotations

import argparse

from ffcore import designs
from ffcore.spec import (
    BASIS_ESTIMATORS,
    CONTROLLER_UPDATE_LAWS,
    CONTROLLER_VARIABLES,
    MOVE_PROFILES,
    NATIVE_CONTROLLER_FMU,
    NATIVE_PLANT_FMU,
    SPEC,
    TRIAL_BY_NAME,
    fmu_file_name,
)
from ffcore.spec import PLANT_LINEAR_PARAMETERS as BAKED

from ..common import (
    add_option,
    add_plant_options,
    add_quantity,
    add_quiet_option,
    add_reference_options,
    basis_families,
    finite_float,
    int_at_least,
    nonnegative_float,
    plant_params_from_args,
    positive_float,
)
from ..outdir import FILE

CONTROLLER_NAME = NATIVE_CONTROLLER_FMU
_START = {v.name: v.start for v in CONTROLLER_VARIABLES}


def register(sub) -> None:
    p = sub.add_parser(
        "export-fmu", help="export the built-in stage plant, or the ILC controller (--controller), as a native C FMU",
        description="Generate C source, compile it with this machine's C compiler ($CC, cc or gcc) and pack a "
                    "co-simulation FMU with its sources (and the official FMI headers), plus a reference run beside "
                    "it (<stem>_in.csv, <stem>_ref.csv, <stem>_ref.opt). Default: the built-in physical stage (the "
                    "model file's linear part plus friction and mismatch, as ffcore.plant; FMI 2.0); the plant "
                    f"parameters are the FMU's defaults and {', '.join(BAKED)} are baked into its linear part. "
                    "With --controller: ffcore's feedforward + ILC controller (the variables of ILCController.fmu, "
                    "FMI 2.0 or 3.0) for the model and the move given by the options of ffc learn; the design and "
                    "the learning reference are computed now and fixed in the FMU, the learning update runs in C.")
    p.add_argument("model", metavar="MODEL.json", nargs="?", default=None,
                   help="model file (ffcore.model/1 JSON; or --model); default: the paper's stage, Table I")
    add_option(p, "--model", dest="model_option", default=None)
    p.add_argument("--out", metavar="FILE.fmu", default=None,
                   help=f"the FMU to write (default {NATIVE_PLANT_FMU}.fmu; with --controller {CONTROLLER_NAME}.fmu, "
                        f"or {fmu_file_name(CONTROLLER_NAME, 3)} for FMI 3.0)")
    p.add_argument("--name", default=None,
                   help=f"modelIdentifier (a C identifier; default {NATIVE_PLANT_FMU}, or {CONTROLLER_NAME} "
                        "with --controller)")
    add_plant_options(p)
    g = p.add_argument_group("controller (--controller; SI units; unset: ILCController.fmu's defaults)")
    g.add_argument("--controller", action="store_true",
                   help="export the feedforward + ILC controller instead of the plant")
    g.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    for q in SPEC:
        add_quantity(g, q, default=None, type=finite_float if q.name == "length_m" else positive_float)
    add_option(g, "--profile", choices=MOVE_PROFILES, default=None)
    add_quantity(g, TRIAL_BY_NAME["j_max_m_s3"], dest="j_max", default=None)
    g.add_argument("--initial", choices=(*designs.names(), "zero"), default=None,
                   help="initial command: a feedforward design or zero (default aci)")
    add_reference_options(g)
    add_option(g, "--alpha", type=positive_float, default=None)   # the FMU parameter ilc_alpha
    g.add_argument("--method", choices=CONTROLLER_UPDATE_LAWS, default=None,
                   help="the FMU's default update_law (gradient = Algorithm 1, norm-optimal, or basis); a parameter")
    add_option(g, "--weight", type=positive_float, default=None)   # the FMU parameter ilc_weight
    # the basis law's parameters basis, basis_taps, basis_preview, basis_estimator, basis_weight
    add_option(g, "--basis", type=basis_families, default=None)
    add_option(g, "--taps", type=int_at_least(1), default=None)
    add_option(g, "--preview", type=int_at_least(0), default=None)
    add_option(g, "--estimator", choices=BASIS_ESTIMATORS, default=None)
    add_option(g, "--basis-weight", type=nonnegative_float, default=None)
    for name in ("tail_s", "hold_after_rest_s"):
        add_quantity(g, TRIAL_BY_NAME[name], default=None)
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FILE),))


#: argparse destination -> option, of the options that only --controller reads
_CONTROLLER_ONLY = {**{q.name: q.flag for q in SPEC}, "profile": "--profile", "j_max": "--j-max",
                    "initial": "--initial", "reference": "--reference", "reference_shift": "--reference-shift",
                    "alpha": "--alpha", "method": "--method", "weight": "--weight", "tail_s": "--tail",
                    "hold_after_rest_s": "--hold-after-rest", "basis": "--basis", "taps": "--taps",
                    "preview": "--preview", "estimator": "--estimator", "basis_weight": "--basis-weight"}


def _model(args) -> str | None:
    if args.model and args.model_option and args.model != args.model_option:
        raise argparse.ArgumentTypeError(f"two model files given: {args.model!r} and --model {args.model_option!r}")
    return args.model_option or args.model


def controller_parameters_from_args(args) -> dict:
    """The controller FMU's parameters from the ffc learn-style options (unset: ILCController.fmu's starts)."""
    d = _START
    initial = args.initial or d["design"]
    profile = args.profile or d["profile_kind"]
    if args.length_m is not None and args.length_m == 0.0:
        raise argparse.ArgumentTypeError("--length must be non-zero")
    params = {
        "profile_kind": profile, "design": initial,
        "reference": (args.reference if args.reference not in (None, "auto")
                      else ("shifted" if initial == "zero" else d["reference"])),
        "reference_shift": d["reference_shift"] if args.reference_shift is None else args.reference_shift,
        "j_max_m_s3": (args.j_max or TRIAL_BY_NAME["j_max_m_s3"].default) if profile == "scurve" else 0.0,
        "sample_period_s": d["sample_period_s"] if args.sample_rate_hz is None else 1.0 / args.sample_rate_hz,
        "ilc_alpha": args.alpha or d["ilc_alpha"], "update_law": args.method or d["update_law"],
        "ilc_weight": args.weight or d["ilc_weight"],
        "basis": ",".join(args.basis) if args.basis else d["basis"],
        "basis_taps": d["basis_taps"] if args.taps is None else args.taps,
        "basis_preview": d["basis_preview"] if args.preview is None else args.preview,
        "basis_estimator": args.estimator or d["basis_estimator"],
        "basis_weight": d["basis_weight"] if args.basis_weight is None else args.basis_weight,
    }
    for name in ("length_m", "epsilon_m", "v_max_m_s", "a_max_m_s2", "tail_s", "hold_after_rest_s"):
        params[name] = d[name] if getattr(args, name) is None else getattr(args, name)
    return params


def run(args) -> int:
    model = _model(args)
    if args.controller:
        from ..native.controller import export_native_controller

        if args.linear or args.plant_param:
            raise argparse.ArgumentTypeError("--linear and --plant-param set the plant FMU; they do not apply to "
                                             "--controller")
        name = args.name or CONTROLLER_NAME
        path = export_native_controller(args.out or fmu_file_name(name, args.fmi_version), model_file=model,
                                        parameters=controller_parameters_from_args(args),
                                        fmi_version=args.fmi_version, name=name)
    else:
        from ..native import export_native_plant

        given = [flag for dest, flag in _CONTROLLER_ONLY.items() if getattr(args, dest) is not None]
        if given or args.fmi_version != 2:
            names = ", ".join(given) if given else "--fmi-version"
            raise argparse.ArgumentTypeError(f"{names}: controller options; add --controller to export the "
                                             "controller (the plant FMU is FMI 2.0)")
        name = args.name or NATIVE_PLANT_FMU
        path = export_native_plant(args.out or f"{name}.fmu", model_file=model, params=plant_params_from_args(args),
                                   name=name)
    if not args.quiet:
        stem = str(path)[:-4]
        print(f"wrote {path} and {stem}_in.csv, {stem}_ref.csv, {stem}_ref.opt")
    return 0
