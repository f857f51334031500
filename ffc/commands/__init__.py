"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import design, reproduce

COMMANDS = (reproduce, design)
