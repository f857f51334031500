"""Options shared by the subcommands: the model, the specification, the profile, the plant.

Flags, placeholders, defaults and help texts come from one table,
:mod:`ffcore.spec` (the same table the sweep, the FMUs and ``results.json``
read), so every command says the same thing. SI units everywhere on the
command line (m, m/s, m/s^2, Hz, s).

Nothing here loads numpy: ``ffc --help`` and argument errors stay fast; the
model and the plant are imported where they are used.
"""

from __future__ import annotations

import argparse
import math

from ffcore import designs
from ffcore.spec import (
    BASIS_ESTIMATORS,
    BASIS_FAMILIES,
    BASIS_TAPS,
    BASIS_WEIGHT,
    FINAL_VALUE_MODES,
    ILC_WEIGHT,
    LIMIT_MODES,
    LIMITS,
    MOVE_PROFILES,
    OPTIONS,
    PLANT_INPUT,
    PLANT_OUTPUT,
    PLANT_PARAMETERS,
    SPEC,
    TRIAL_BY_NAME,
    Quantity,
    Spec,
)

__all__ = ["Spec", "add_loop_options", "add_model_options", "add_spec_options", "add_profile_options", "add_quantity",
           "add_design_option", "add_reference_options", "add_quiet_option", "add_option", "spec_from_args",
           "load_discrete", "add_plant_options", "plant_params_from_args", "parse_assignments", "positive_float",
           "finite_float", "nonnegative_float", "basis_families", "int_at_least", "add_limit_options",
           "limits_from_args", "command_lines", "warn", "add_final_value_option", "add_learning_options",
           "learning_weights"]


def finite_float(text: str) -> float:
    """An argparse type: a finite number (the error names the text)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def nonnegative_float(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def basis_families(text: str) -> tuple[str, ...]:
    """An argparse type: comma-separated basis families (:data:`ffcore.spec.BASIS_FAMILIES`)."""
    fams = tuple(f.strip() for f in text.split(",") if f.strip())
    bad = [f for f in fams if f not in BASIS_FAMILIES]
    if not fams or bad:
        raise argparse.ArgumentTypeError(f"basis {text!r}: expected comma-separated families of "
                                         f"{', '.join(BASIS_FAMILIES)}")
    if len(set(fams)) != len(fams):
        raise argparse.ArgumentTypeError(f"basis {text!r} names a family twice")
    return fams


def int_at_least(minimum: int):
    """An argparse type: an integer >= `minimum` (the error names the text and the bound)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} must be >= {minimum}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


def add_quantity(group, q: Quantity, *, dest: str | None = None, default=..., type=None) -> None:
    """One :mod:`ffcore.spec` quantity as a flag: its placeholder and help from the table."""
    group.add_argument(q.flag, dest=dest or q.name, type=type or positive_float,
                       default=q.default if default is ... else default, metavar=q.metavar, help=q.help)


def add_option(group, flag: str, **kwargs) -> None:
    """A shared option (:data:`ffcore.spec.OPTIONS`): its placeholder and help from the table."""
    o = OPTIONS[flag]
    if o.metavar is not None and kwargs.get("action") is None:
        kwargs.setdefault("metavar", o.metavar)
    group.add_argument(flag, help=o.help, **kwargs)


def add_model_options(parser: argparse.ArgumentParser) -> None:
    add_option(parser, "--model", default=None)


def add_spec_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("specification (SI units)")
    for q in SPEC:
        add_quantity(group, q, type=finite_float if q.name == "length_m" else positive_float)


def add_limit_options(parser: argparse.ArgumentParser, *, modes: bool = True) -> None:
    """The drive's limits (:data:`ffcore.spec.LIMITS`) and, with `modes`, ``--limits refuse|project``."""
    group = parser.add_argument_group("drive limits on the command (SI units; default none)")
    for q in LIMITS:
        add_quantity(group, q)
    if modes:
        add_option(group, "--limits", choices=LIMIT_MODES, default="refuse")


def limits_from_args(args: argparse.Namespace):
    """The :class:`ffcore.limits.DriveLimits` of ``--u-max --du-max --d2u-max --limits``."""
    from ffcore.limits import DriveLimits

    return DriveLimits(*(getattr(args, q.name) for q in LIMITS), getattr(args, "limits", "refuse"))


_LAW_HELP = {"gradient": "gradient (Algorithm 1, default)", "norm-optimal": "norm-optimal (min ||e+||^2 + w ||du||^2)",
             "gauss-newton": "gauss-newton (truncated CG least squares)", "cg": "cg (conjugate gradients across trials)",
             "basis": "basis (theta of a corrective filter u* + Phi theta by least squares through the model; it "
                      "carries over to other moves)",
             "lms": "lms (theta adapted at every sample; the iterations are moves played one after the other)"}


def add_learning_options(parser, *, laws) -> None:
    """The learning session's flags shared by ``ffc learn`` and ``ffc trial init``: the initial command, the
    reference, the update law and its step or weight, the basis law's functions, the drive's limits, the final
    value."""
    add_limit_options(parser)
    add_final_value_option(parser)
    add_design_option(parser, "--initial", zero=True, help="initial command: a feedforward design or zero")
    add_reference_options(parser)
    add_option(parser, "--alpha", type=positive_float, default=None)
    parser.add_argument("--method", choices=laws, default="gradient",
                        help="update law: " + ", ".join(_LAW_HELP[k] for k in laws))
    add_option(parser, "--weight", type=nonnegative_float, default=None)
    b = parser.add_argument_group("corrective filter (--method basis" + (", lms)" if "lms" in laws else ")"))
    add_option(b, "--basis", type=basis_families, default=None)
    add_option(b, "--taps", type=int_at_least(1), default=BASIS_TAPS)
    add_option(b, "--preview", type=int_at_least(0), default=None)
    add_option(b, "--estimator", choices=BASIS_ESTIMATORS, default=BASIS_ESTIMATORS[0])
    add_option(b, "--basis-weight", type=nonnegative_float, default=None)
    b.add_argument("--filter", metavar="FILE", default=None,
                   help="start from this learned filter (basis_filter.json of an earlier run: the carry-over to "
                        "this move)")


def learning_weights(args) -> tuple[float, float]:
    """(norm-optimal weight, basis weight) from ``--weight``, ``--basis-weight`` and ``--method``; the flags of
    another law are refused by name."""
    basis_law = args.method in ("basis", "lms")
    if not basis_law:
        given = [flag for flag, value in (("--basis", args.basis), ("--preview", args.preview),
                                          ("--filter", args.filter), ("--basis-weight", args.basis_weight))
                 if value is not None]
        if given:
            raise argparse.ArgumentTypeError(f"{', '.join(given)} belong to --method basis or lms, not "
                                             f"{args.method}")
        if args.weight is not None and args.weight <= 0:
            raise argparse.ArgumentTypeError(f"--weight {args.weight!r} must be positive for --method {args.method}")
        return (ILC_WEIGHT if args.weight is None else args.weight), BASIS_WEIGHT
    if args.weight is not None:
        raise argparse.ArgumentTypeError(f"--weight is the norm-optimal law's; the weight of --method {args.method} "
                                         "is --basis-weight")
    return ILC_WEIGHT, (BASIS_WEIGHT if args.basis_weight is None else args.basis_weight)


def add_final_value_option(parser) -> None:
    """Where the learned command's final value comes from (:mod:`ffcore.trial_update`)."""
    add_option(parser, "--final-value", choices=FINAL_VALUE_MODES, default="record")


def warn(command: str, text: str) -> None:
    """One warning line on stderr: ``ffc COMMAND: warning: TEXT``."""
    import sys

    print(f"ffc {command}: warning: {text}", file=sys.stderr)


def command_lines(peaks, limits=None) -> list[str]:
    """The peak |u|, slew and acceleration of a command (and its limits), as printed lines."""
    def lim(name, scale=1.0, unit=""):
        v = None if limits is None else getattr(limits, name)
        return "" if v is None else f" (limit {v * scale:.4g}{unit})"

    return [f"max |u|      {peaks.max_abs_m * 1e6:.4g} um{lim('u_max_m', 1e6, ' um')}",
            f"max slew     {peaks.max_slew_m_s:.4g} m/s{lim('du_max_m_s')}",
            f"max u accel. {peaks.max_accel_m_s2:.4g} m/s^2{lim('d2u_max_m_s2')}"]


def add_profile_options(parser: argparse.ArgumentParser, default: str = "trapezoid") -> None:
    if default != "trapezoid":
        raise ValueError(f"the shared --profile help says default trapezoid, got {default!r}")
    add_option(parser, "--profile", choices=MOVE_PROFILES, default=default)
    add_quantity(parser, TRIAL_BY_NAME["j_max_m_s3"], dest="j_max")


def add_design_option(parser, flag: str, *, zero: bool, help: str) -> None:
    """A choice of feedforward design (the registry :mod:`ffcore.designs`), optionally "zero"."""
    choices = (*designs.names(), "zero") if zero else designs.names()
    parser.add_argument(flag, choices=choices, default="aci", help=f"{help} (default aci)")


def add_reference_options(parser) -> None:
    """``--reference`` and ``--reference-shift``: the learning reference y* (ffc learn, export-fmu --controller)."""
    add_option(parser, "--reference", choices=("auto", "model", "shifted"), default=None)  # None: auto
    parser.add_argument("--reference-shift", type=int, default=None, metavar="SAMPLES",
                        help="delay of y_des for --reference shifted (default: the model's low-frequency group delay)")


def add_quiet_option(parser) -> None:
    add_option(parser, "--quiet", action="store_true")


def spec_from_args(args: argparse.Namespace) -> Spec:
    if args.length_m == 0.0:
        raise argparse.ArgumentTypeError("--length must be non-zero")
    spec = Spec(**{q.name: getattr(args, q.name) for q in SPEC})
    spec.check_sampling()  # a 1 Hz controller for a 1 ms move is refused before anything runs
    return spec


def load_discrete(path: str | None, sample_rate_hz: float):
    """(model data, continuous model, ZOH model at `sample_rate_hz`) of a model file (default: the paper's)."""
    from ffcore import ContinuousModel, load_model, zoh

    data = load_model(path)
    cont = ContinuousModel.from_data(data)
    return data, cont, zoh(cont, sample_rate_hz)


def parse_assignments(items: list[str] | None, what: str) -> dict[str, str]:
    """``NAME=VALUE`` strings -> dict (values still text)."""
    out = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise argparse.ArgumentTypeError(f"{what} {item!r} must look like NAME=VALUE")
        out[name.strip()] = value.strip()
    return out


def add_loop_options(parser: argparse.ArgumentParser) -> None:
    """The plant FMU, the controller FMU, how they are wired and their parameters (ffc cosim, ffc export-ssp)."""
    parser.add_argument("--plant", required=True, metavar="PLANT.fmu", help="plant FMU")
    add_option(parser, "--controller", required=True)
    add_option(parser, "--plant-input", default=PLANT_INPUT)
    add_option(parser, "--plant-output", default=PLANT_OUTPUT)
    parser.add_argument("--plant-param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a plant FMU parameter (repeatable)")
    parser.add_argument("--controller-param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a controller FMU parameter (repeatable): model_file, length_m, design, ...")


def add_plant_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("built-in physical stage")
    add_option(group, "--linear", action="store_true")
    group.add_argument("--plant-param", action="append", metavar="NAME=VALUE", default=[],
                       help=f"set a plant parameter (SI units; repeatable). Names: {', '.join(PLANT_PARAMETERS)}")


def plant_params_from_args(args: argparse.Namespace):
    """The :class:`ffcore.plant.PlantParams` that ``--linear`` and ``--plant-param`` ask for."""
    from ffcore.plant import HARDWARE_LIKE, LINEAR, PlantParams

    base = LINEAR if args.linear else HARDWARE_LIKE
    values = {}
    kinds = {name: type(getattr(base, name)) for name in PlantParams.names()}
    for name, text in parse_assignments(args.plant_param, "--plant-param").items():
        if name not in kinds:
            raise argparse.ArgumentTypeError(
                f"--plant-param {name!r} is unknown; valid names: {', '.join(PlantParams.names())}")
        try:
            values[name] = kinds[name](float(text)) if kinds[name] is not bool else text.lower() in ("1", "true", "yes")
        except ValueError:
            raise argparse.ArgumentTypeError(f"--plant-param {name}={text!r}: not a number") from None
    return base.with_values(**values)
