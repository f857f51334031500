"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import design, export_modelica, import_modelica, learn, reproduce

COMMANDS = (reproduce, design, learn, export_modelica, import_modelica)
