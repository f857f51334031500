"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import cosim, design, export_fmu, export_modelica, import_modelica, learn, optimal, reproduce

COMMANDS = (reproduce, design, optimal, learn, cosim, export_fmu, export_modelica, import_modelica)
