"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import cosim, design, learn, optimal, reproduce

COMMANDS = (reproduce, design, optimal, learn, cosim)
