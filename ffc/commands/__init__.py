"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import cosim, design, export_fmu, learn, optimal, reproduce

COMMANDS = (reproduce, design, optimal, learn, cosim, export_fmu)
