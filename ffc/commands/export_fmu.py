"""``ffc export-fmu``: the stage plant of any model file as a native (C) FMI 2.0 co-simulation FMU."""

from __future__ import annotations

from ffcore.spec import NATIVE_PLANT_FMU as DEFAULT_NAME
from ffcore.spec import PLANT_LINEAR_PARAMETERS as BAKED

from ..common import add_plant_options, add_quiet_option, plant_params_from_args
from ..outdir import FILE


def register(sub) -> None:
    p = sub.add_parser(
        "export-fmu", help="export the built-in stage plant of a model file as a native C FMU (no Python needed)",
        description="Generate C source for the built-in physical stage (the model file's linear part plus "
                    "friction and mismatch, the same method and parameters as ffcore.plant), compile it with "
                    "this machine's C compiler ($CC, cc or gcc) and pack an FMI 2.0 co-simulation FMU with its "
                    "sources, plus a reference run beside it (<stem>_in.csv, <stem>_ref.csv, <stem>_ref.opt). "
                    f"The plant parameters are the FMU's defaults; {', '.join(BAKED)} are baked into the "
                    "linear part and fixed in the FMU.")
    p.add_argument("model", metavar="MODEL.json", help="model file (ffcore.model/1 JSON)")
    p.add_argument("--out", metavar="FILE.fmu", default=f"{DEFAULT_NAME}.fmu",
                   help=f"the FMU to write (default {DEFAULT_NAME}.fmu)")
    p.add_argument("--name", default=DEFAULT_NAME,
                   help=f"modelIdentifier (a C identifier; default {DEFAULT_NAME})")
    add_plant_options(p)
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FILE),))


def run(args) -> int:
    from ..native import export_native_plant

    params = plant_params_from_args(args)
    path = export_native_plant(args.out, model_file=args.model, params=params, name=args.name)
    if not args.quiet:
        stem = str(path)[:-4]
        print(f"wrote {path} and {stem}_in.csv, {stem}_ref.csv, {stem}_ref.opt")
    return 0
