"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import cosim, design, learn, reproduce

COMMANDS = (reproduce, design, learn, cosim)
