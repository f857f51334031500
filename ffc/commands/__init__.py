"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import (
    build_fmus,
    cosim,
    design,
    export_fmu,
    export_modelica,
    export_ssp,
    identify,
    import_modelica,
    learn,
    optimal,
    reproduce,
    sweep,
    trial,
)

COMMANDS = (reproduce, design, optimal, learn, trial, identify, cosim, sweep, build_fmus, export_fmu, export_ssp,
            export_modelica, import_modelica)
