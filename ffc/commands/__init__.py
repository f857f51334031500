"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import (
    cosim,
    design,
    export_fmu,
    export_modelica,
    identify,
    import_modelica,
    learn,
    optimal,
    reproduce,
)

COMMANDS = (reproduce, design, optimal, learn, identify, cosim, export_fmu, export_modelica, import_modelica)
