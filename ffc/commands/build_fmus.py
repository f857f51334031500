"""``ffc build-fmus``: build every FMU ffcore ships into a folder (also ``python build_fmus.py``)."""

from __future__ import annotations

import sys
from pathlib import Path

from ffcore.spec import CONTROLLER_FMU, NATIVE_CONTROLLER_FMU, NATIVE_PLANT_FMU, PLANT_FMU, fmu_file_name

from ..common import add_quiet_option
from ..outdir import FOLDER
from ..progress import Progress


def register(sub) -> None:
    p = sub.add_parser(
        "build-fmus", help=f"build {PLANT_FMU}.fmu and {CONTROLLER_FMU}.fmu (and the native C FMUs)",
        description=f"Build {PLANT_FMU}.fmu and {CONTROLLER_FMU}.fmu (pythonfmu, FMI 2.0 co-simulation), each with "
                    "its reference input and result (<Model>_in.csv, <Model>_ref.csv, <Model>_ref.opt), from the "
                    f"installed ffcore. With --native, also the FMUs compiled from generated C, which load in "
                    f"hosts without Python: {NATIVE_PLANT_FMU}.fmu (the stage), {NATIVE_CONTROLLER_FMU}.fmu and "
                    f"{fmu_file_name(NATIVE_CONTROLLER_FMU, 3)} (the controller, FMI 2.0 and 3.0); a machine "
                    "without a C compiler gets a clear message and the other FMUs are still built.")
    p.add_argument("--out", metavar="DIR", default="dist", help="output folder (default dist/)")
    p.add_argument("--native", action="store_true",
                   help=f"also build {NATIVE_PLANT_FMU}.fmu and {NATIVE_CONTROLLER_FMU} (FMI 2.0, 3.0; generated C)")
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FOLDER),))


def run(args) -> int:
    progress = Progress(quiet=args.quiet)
    out = Path(args.out)  # checked by ffc.cli before the run (ffc.outdir.claimed)
    try:
        from ..fmus import build_all
    except ImportError as exc:
        print(f"ffc build-fmus: the FMU builder needs pythonfmu ({exc}); install it with "
              "pip install 'ffcore[fmi]'", file=sys.stderr)
        return 2
    paths = build_all(out, progress=progress)
    status = 0
    if args.native:
        from ..native import NativeBuildError, build_native_controllers, build_native_plant

        try:
            progress(f"building {NATIVE_PLANT_FMU}.fmu (generated C)")
            paths.append(build_native_plant(out))
            fmi3 = fmu_file_name(NATIVE_CONTROLLER_FMU, 3)
            progress(f"building {NATIVE_CONTROLLER_FMU}.fmu and {fmi3} (generated C)")
            paths += build_native_controllers(out)
        except NativeBuildError as exc:
            print(f"ffc build-fmus: --native: {exc}", file=sys.stderr)
            status = 2
    for p in paths:
        progress(f"wrote {p}")
    return status
