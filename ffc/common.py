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
    CONTROLLER_FMU,
    ILC_WEIGHT,
    LIMIT_MODES,
    LIMITS,
    MOVE_PROFILES,
    PLANT_INPUT,
    PLANT_OUTPUT,
    PLANT_PARAMETERS,
    SPEC,
    TRIAL_BY_NAME,
    Quantity,
    Spec,
)

__all__ = ["Spec", "add_loop_options", "add_model_options", "add_spec_options", "add_profile_options", "add_quantity",
           "add_design_option", "add_reference_options", "add_quiet_option", "spec_from_args", "load_discrete",
           "add_plant_options", "plant_params_from_args", "parse_assignments", "positive_float", "finite_float",
           "int_at_least", "add_limit_options", "limits_from_args", "command_lines", "warn", "add_final_value_option",
           "add_learning_options"]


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


def add_model_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", metavar="FILE", default=None,
                        help="model file (ffcore.model/1 JSON); default: the paper's stage, Table I")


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
        group.add_argument("--limits", choices=LIMIT_MODES, default="refuse",
                           help="a command beyond the limits: refuse it (an error naming the sample, the value and "
                                "the limit; default) or project it onto them (with a warning; learning updates are "
                                "projected every trial)")


def limits_from_args(args: argparse.Namespace):
    """The :class:`ffcore.limits.DriveLimits` of ``--u-max --du-max --d2u-max --limits``."""
    from ffcore.limits import DriveLimits

    return DriveLimits(*(getattr(args, q.name) for q in LIMITS), getattr(args, "limits", "refuse"))


_LAW_HELP = {"gradient": "gradient (Algorithm 1, default)", "norm-optimal": "norm-optimal (min ||e+||^2 + w ||du||^2)",
             "gauss-newton": "gauss-newton (truncated CG least squares)", "cg": "cg (conjugate gradients across trials)"}


def add_learning_options(parser, *, laws) -> None:
    """The learning session's flags shared by ``ffc learn`` and ``ffc trial init``: the initial command, the
    reference, the update law and its step or weight, the drive's limits, the final value."""
    add_limit_options(parser)
    add_final_value_option(parser)
    add_design_option(parser, "--initial", zero=True, help="initial command: a feedforward design or zero")
    add_reference_options(parser)
    parser.add_argument("--alpha", type=positive_float, default=None,
                        help="step size (default 2 / (G(1)^2 + ||G||inf^2), monotone on the exact model)")
    parser.add_argument("--method", choices=laws, default="gradient",
                        help="update law: " + ", ".join(_LAW_HELP[k] for k in laws))
    parser.add_argument("--weight", type=positive_float, default=ILC_WEIGHT, metavar="W",
                        help=f"norm-optimal weight w on ||du||^2 (default {ILC_WEIGHT:g}; larger is slower and more "
                             "cautious)")


def add_final_value_option(parser) -> None:
    """Where the learned command's final value comes from (:mod:`ffcore.trial_update`)."""
    parser.add_argument("--final-value", choices=("record", "model", "free"), default="record",
                        help="the learned command's final value: where a steady record's end says (else where the "
                             "model's DC gain puts the target; default record), always the model's, or free "
                             "(learned like every other sample; the stage may creep after the trial)")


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
    parser.add_argument("--profile", choices=MOVE_PROFILES, default=default,
                        help=f"motion profile (default {default})")
    add_quantity(parser, TRIAL_BY_NAME["j_max_m_s3"], dest="j_max")


def add_design_option(parser, flag: str, *, zero: bool, help: str) -> None:
    """A choice of feedforward design (the registry :mod:`ffcore.designs`), optionally "zero"."""
    choices = (*designs.names(), "zero") if zero else designs.names()
    parser.add_argument(flag, choices=choices, default="aci", help=f"{help} (default aci)")


def add_reference_options(parser) -> None:
    """``--reference`` and ``--reference-shift``: the learning reference y* (ffc learn, export-fmu --controller)."""
    parser.add_argument("--reference", choices=("model", "shifted"), default=None,
                        help="y* = G u* (model; default with a design) or y_des delayed (shifted; default with zero)")
    parser.add_argument("--reference-shift", type=int, default=None, metavar="SAMPLES",
                        help="delay of y_des for --reference shifted (default: the model's low-frequency group delay)")


def add_quiet_option(parser) -> None:
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def spec_from_args(args: argparse.Namespace) -> Spec:
    if args.length_m == 0.0:
        raise argparse.ArgumentTypeError("--length must be non-zero")
    return Spec(**{q.name: getattr(args, q.name) for q in SPEC})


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
    parser.add_argument("--controller", required=True, metavar="CONTROLLER.fmu",
                        help=f"{CONTROLLER_FMU} FMU (ffc build-fmus), either build")
    parser.add_argument("--plant-input", default=PLANT_INPUT, metavar="NAME",
                        help=f"plant input (default {PLANT_INPUT})")
    parser.add_argument("--plant-output", default=PLANT_OUTPUT, metavar="NAME",
                        help=f"plant output (default {PLANT_OUTPUT})")
    parser.add_argument("--plant-param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a plant FMU parameter (repeatable)")
    parser.add_argument("--controller-param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a controller FMU parameter (repeatable): model_file, length_m, design, ...")


def add_plant_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("built-in physical stage")
    group.add_argument("--linear", action="store_true",
                       help="no friction, no mismatch: the plant is the identified model itself")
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
