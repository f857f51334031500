"""Options shared by the subcommands: the model, the specification, the profile.

One table (:data:`SPEC_OPTIONS`) drives both the argparse flags and the
``spec`` block of ``results.json``, so names and units cannot drift apart.
SI units everywhere on the command line (m, m/s, m/s^2, Hz, s).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from ffcore import (
    DEFAULT_SAMPLE_RATE_HZ,
    STANDARD_GRAVITY,
    ContinuousModel,
    DiscreteModel,
    ModelData,
    Profile,
    load_model,
    make_profile,
    zoh,
)
from ffcore.plant import HARDWARE_LIKE, LINEAR, PlantParams
from ffcore.trajectory import PROFILE_KINDS

__all__ = ["Spec", "add_loop_options", "add_model_options", "add_spec_options", "spec_from_args", "load_discrete", "PAPER_A_MAX",
           "add_plant_options", "plant_params_from_args", "parse_assignments"]

#: the paper's printed a_max, "300 g = 3.43e9 um/s^2" (3.43e9 um/s^2 is 350 g)
PAPER_A_MAX = 3430.0
DEFAULT_A_MAX = 300 * STANDARD_GRAVITY

# flag, attribute, default, metavar, help
SPEC_OPTIONS = (
    ("--length", "length_m", 500e-6, "M", "move length [m] (default 500e-6)"),
    ("--epsilon", "epsilon_m", 1e-6, "M", "settling band half-width [m] (default 1e-6)"),
    ("--v-max", "v_max_m_s", 2.0, "M_PER_S", "velocity limit [m/s] (default 2)"),
    ("--a-max", "a_max_m_s2", DEFAULT_A_MAX, "M_PER_S2",
     "acceleration limit [m/s^2] (default 300 g = 2941.995; the paper prints 3.43e9 um/s^2 = 3430)"),
    ("--sample-rate", "sample_rate_hz", DEFAULT_SAMPLE_RATE_HZ, "HZ", "controller sample rate [Hz] (default 100e3)"),
)


@dataclass(frozen=True)
class Spec:
    """The move specification, SI units."""

    length_m: float
    epsilon_m: float
    v_max_m_s: float
    a_max_m_s2: float
    sample_rate_hz: float

    def to_json(self) -> dict:
        return {"length_m": self.length_m, "epsilon_m": self.epsilon_m, "v_max_m_s": self.v_max_m_s,
                "a_max_m_s2": self.a_max_m_s2, "sample_rate_hz": self.sample_rate_hz}

    def profile(self, kind: str = "trapezoid", *, j_max: float | None = None) -> Profile:
        return make_profile(kind, self.length_m, self.v_max_m_s, self.a_max_m_s2, j_max=j_max)


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    value = _finite_float(text)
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


def add_model_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", metavar="FILE", default=None,
                        help="model file (ffcore.model/1 JSON); default: the paper's stage, Table I")


def add_spec_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("specification (SI units)")
    for flag, dest, default, metavar, help_ in SPEC_OPTIONS:
        group.add_argument(flag, dest=dest, type=positive_float if dest != "length_m" else _finite_float,
                           default=default, metavar=metavar, help=help_)


def add_profile_options(parser: argparse.ArgumentParser, default: str = "trapezoid") -> None:
    parser.add_argument("--profile", choices=PROFILE_KINDS[:3], default=default,
                        help=f"motion profile (default {default})")
    parser.add_argument("--j-max", dest="j_max", type=positive_float, default=1e8, metavar="M_PER_S3",
                        help="jerk limit for --profile scurve [m/s^3] (default 1e8)")


def spec_from_args(args: argparse.Namespace) -> Spec:
    if args.length_m == 0.0:
        raise argparse.ArgumentTypeError("--length must be non-zero")
    return Spec(args.length_m, args.epsilon_m, args.v_max_m_s, args.a_max_m_s2, args.sample_rate_hz)


def load_discrete(path: str | None, sample_rate_hz: float) -> tuple[ModelData, ContinuousModel, DiscreteModel]:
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
                        help="ILCController FMU (build_fmus.py), either build")
    parser.add_argument("--plant-input", default="command_m", metavar="NAME", help="plant input (default command_m)")
    parser.add_argument("--plant-output", default="position_m", metavar="NAME",
                        help="plant output (default position_m)")
    parser.add_argument("--plant-param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a plant FMU parameter (repeatable)")
    parser.add_argument("--controller-param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a controller FMU parameter (repeatable): model_file, length_m, design, ...")


def add_plant_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("built-in physical stage")
    group.add_argument("--linear", action="store_true",
                       help="no friction, no mismatch: the plant is the identified model itself")
    group.add_argument("--plant-param", action="append", metavar="NAME=VALUE", default=[],
                       help=f"set a plant parameter (SI units; repeatable). Names: {', '.join(PlantParams.names())}")


def plant_params_from_args(args: argparse.Namespace) -> PlantParams:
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
