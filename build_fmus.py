#!/usr/bin/env python3
"""Build every FMU ffcore ships:  python build_fmus.py [--out DIR] [--native]

The thin entry the design card names; the work is ``ffc build-fmus``
(:mod:`ffc.commands.build_fmus`): StagePlant.fmu and ILCController.fmu
(pythonfmu, FMI 2.0 co-simulation) with their reference input and result,
and with --native the FMUs compiled from generated C: StagePlantNative.fmu,
ILCControllerNative.fmu (FMI 2.0) and ILCControllerNative_fmi3.fmu (FMI 3.0).
"""

import sys

from ffc.cli import main

if __name__ == "__main__":
    sys.exit(main(["build-fmus", *sys.argv[1:]]))
