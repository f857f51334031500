"""``ffc export-modelica``: the stage as a Modelica package (Stage and StageWithFriction)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..common import (
    add_plant_options,
    add_quiet_option,
    plant_params_from_args,
    positive_float,
)
from ..outdir import FILE
from ..progress import Progress

#: the exported source must reproduce the model at least this well, or nothing is written
CHECK_RTOL = 1e-9


def register(sub) -> None:
    p = sub.add_parser(
        "export-modelica", help="write the stage as Modelica source (linear block and friction block)",
        description="Write a Modelica package (Modelica Standard Library 4) with the block Stage (the linear model as "
                    "a cascade of scaled second-order sections) and the block StageWithFriction (the built-in "
                    "physical stage: friction, mismatch, input delay, with the plant parameter names). The file "
                    "is read back and checked against the model before it is written.")
    p.add_argument("model", nargs="?", metavar="MODEL.json", default=None,
                   help="model file (ffcore.model/1 JSON); default: the paper's stage, Table I")
    p.add_argument("--out", metavar="FILE.mo", required=True, help="the Modelica file to write")
    p.add_argument("--package", metavar="NAME", default=None,
                   help="Modelica package name (default: from the model name)")
    # --friction none is the older spelling of --linear: still accepted, no longer listed (one vocabulary)
    p.add_argument("--friction", choices=("hardware-like", "none"), default="hardware-like", help=argparse.SUPPRESS)
    p.add_argument("--mode-hz", type=positive_float, default=6944.0, metavar="HZ",
                   help="the mode that mode_frequency_shift moves [Hz] (default 6944, the paper's 7 kHz mode)")
    add_plant_options(p)
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FILE),))


def run(args) -> int:
    from ffcore import load_model
    from ffcore.atomic import write_text_atomic

    from ..modelica import MSL_VERSION, ModelicaError, check_export, export_package

    progress = Progress(quiet=args.quiet)
    if args.friction == "none":
        args.linear = True
    params = plant_params_from_args(args)
    out = Path(args.out)
    data = load_model(args.model)
    text = export_package(data, params, package=args.package, mode_hz=args.mode_hz,
                          source_file=Path(args.model).name if args.model else None)
    check = check_export(text, data)
    worst = max(check.pole_rel_error, check.zero_rel_error, check.gain_rel_error)
    if not (worst <= CHECK_RTOL and check.step_max_error <= CHECK_RTOL * max(1.0, abs(data.dc_gain))):
        raise ModelicaError(
            f"the exported source does not reproduce the model (poles {check.pole_rel_error:.3g}, zeros "
            f"{check.zero_rel_error:.3g}, gain {check.gain_rel_error:.3g} relative; step {check.step_max_error:.3g}); "
            f"nothing written to {str(out)!r}")
    write_text_atomic(out, text)
    unused = [n for n in ("quantization_m", "noise_std_m") if getattr(params, n)]
    if unused:
        progress(f"note: {', '.join(unused)} not written: encoder quantization and noise are not part of the block")
    progress(f"wrote {out}: Stage and StageWithFriction (Modelica Standard Library {MSL_VERSION})")
    progress(f"read back: poles {check.pole_rel_error:.2g}, zeros {check.zero_rel_error:.2g}, gain "
             f"{check.gain_rel_error:.2g} relative; step response {check.step_max_error:.2g} over "
             f"{check.step_horizon_s * 1e3:g} ms")
    return 0
