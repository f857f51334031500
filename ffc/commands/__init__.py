"""Subcommands of ``ffc``; each module has ``register(subparsers)``."""

from . import design, identify, learn, reproduce

COMMANDS = (reproduce, design, learn, identify)
