#!/usr/bin/env python3
"""Build every FMU ffcore ships:  python build_fmus.py [--out DIR] [--native]

StagePlant.fmu and ILCController.fmu (pythonfmu, FMI 2.0 co-simulation), each
with its reference input and result (<Model>_in.csv, <Model>_ref.csv,
<Model>_ref.opt). With --native, also the FMUs compiled from generated C, which
load in hosts without Python: StagePlantNative.fmu (the stage) and
ILCControllerNative.fmu / ILCControllerNative_fmi3.fmu (the controller, FMI 2.0
and 3.0); a machine without a C compiler gets a clear message and the other
FMUs are still built.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

from ffc.fmus import build_all  # noqa: E402
from ffc.progress import Progress  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="dist", help="output folder (default dist/)")
    parser.add_argument("--native", action="store_true",
                        help="also build the native C FMUs (plant; controller in FMI 2.0 and 3.0)")
    args = parser.parse_args(argv)
    progress = Progress()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paths = build_all(out, progress=progress)
    status = 0
    if args.native:
        try:
            from ffc.native import NativeBuildError, build_native_controllers, build_native_plant
        except ImportError:
            print("build_fmus.py: --native: the native FMU generator (ffc.native) is not installed", file=sys.stderr)
            return 2
        try:
            progress("building StagePlantNative.fmu (generated C)")
            paths.append(build_native_plant(out))
            progress("building ILCControllerNative.fmu and ILCControllerNative_fmi3.fmu (generated C)")
            paths += build_native_controllers(out)
        except NativeBuildError as exc:
            print(f"build_fmus.py: --native: {exc}", file=sys.stderr)
            status = 2
    for p in paths:
        progress(f"wrote {p}")
    return status


if __name__ == "__main__":
    sys.exit(main())
