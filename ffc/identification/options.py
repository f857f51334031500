"""What one identification is asked to do: :class:`IdentifyOptions` (``ffc identify``'s options)."""

from __future__ import annotations

from dataclasses import dataclass, fields

__all__ = ["IdentifyOptions"]


@dataclass(frozen=True)
class IdentifyOptions:
    """The options of one identification (SI units; the command line's names).

    Either `plant` (an FMU, run through the master) or `data` (a CSV record).
    None means the default of the source (see ``ffc identify --help``).
    """

    out: str
    plant: str | None = None
    data: str | None = None
    input: str | None = None
    output: str | None = None
    plant_param: tuple[str, ...] = ()
    amplitude: float = 500e-6
    sample_rate: float | None = None
    period_samples: int | None = None
    periods: int = 16
    settle_periods: int | None = None
    phases: str = "schroeder"
    band: str | None = None
    order: int | None = None
    relative_degree: int = 1
    hankel: int | None = None
    min_coherence: float = 0.9
    bootstrap: int = 20
    seed: int = 0
    step: float = 27e-6
    step_duration: float = 3e-3
    compare: str | None = None
    output_limit: float | None = None
    name: str | None = None

    @classmethod
    def from_namespace(cls, ns) -> "IdentifyOptions":
        """From parsed arguments (the fields' names are the flags' destinations)."""
        values = {f.name: getattr(ns, f.name) for f in fields(cls)}
        values["plant_param"] = tuple(values["plant_param"] or ())
        return cls(**values)
