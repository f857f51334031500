"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import design, learn, reproduce

COMMANDS = (reproduce, design, learn)
