"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import design, learn, reproduce, sweep

COMMANDS = (reproduce, design, learn, sweep)
