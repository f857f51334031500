"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import design, export_fmu, learn, reproduce

COMMANDS = (reproduce, design, learn, export_fmu)
