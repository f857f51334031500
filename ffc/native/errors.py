"""Errors of the native FMU builder."""

from __future__ import annotations

from ffcore.errors import FFCoreError

__all__ = ["NativeBuildError"]


class NativeBuildError(FFCoreError, RuntimeError):
    """The native FMU cannot be built here: no C compiler, a failed compile, an unsupported platform."""
