"""``ffc export-ssp``: a plant FMU and the controller FMU as an SSP 1.0 package for SSP tools."""

from __future__ import annotations


from ..common import add_loop_options, add_quiet_option, parse_assignments
from ..outdir import FILE, OutputError
from ..progress import Progress


def register(sub) -> None:
    p = sub.add_parser("export-ssp", help="the plant and controller FMUs as an SSP 1.0 package",
                       description="Package a plant FMU and the ILCController FMU (either build) with their "
                                   "connections and parameter values as an SSP 1.0 system (SystemStructure.ssd, "
                                   "the FMUs under resources/, a parameter set .ssv), for SSP tools such as "
                                   "Ecos or OMSimulator. One run of the system is one learning trial.")
    add_loop_options(p)  # parameters go into the package's parameter set
    p.add_argument("--out", required=True, metavar="SYSTEM.ssp", help="the package to write")
    add_quiet_option(p)
    p.set_defaults(func=run, outputs=(("out", FILE),))


def run(args) -> int:
    from ..cosim import CosimSetup
    from ..ssp import write_ssp

    progress = Progress(quiet=args.quiet)
    if not args.out.lower().endswith(".ssp"):
        raise OutputError(f"--out {args.out!r} must end in .ssp")
    setup = CosimSetup.load(args.plant, args.controller, plant_input=args.plant_input, plant_output=args.plant_output,
                            plant_params=parse_assignments(args.plant_param, "--plant-param"),
                            controller_params=parse_assignments(args.controller_param, "--controller-param"))
    pkg = write_ssp(args.out, setup)
    progress(f"wrote {pkg.path}: plant {setup.plant.path.name}, controller {setup.controller.path.name}, "
             f"one trial = {pkg.stop_time_s!r} s at {pkg.step_s!r} s")
    pset = f" --parameterSet {pkg.parameter_set}" if pkg.parameter_set else ""
    progress(f"run it, e.g.: ecos simulate --path {pkg.path} --stopTime {pkg.stop_time_s + pkg.step_s / 2!r} "
             f"--stepSize {pkg.step_s!r}{pset}")
    return 0
