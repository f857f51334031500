"""Beyond the paper: the minimum settling time of the problem as posed, for ``ffc reproduce``.

The LP optimum at the spec's sample rate and at the other of 100 / 200 kHz,
with the kinematic bounds beside it (:mod:`ffc.optimum`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ffcore import ContinuousModel, zoh
from ffcore.optimal import OptimalResult, minimum_settling
from ffcore.spec import Spec

from ..optimum import band_bound_s, optimal_entry
from ..parallel import Background

__all__ = ["OptimalSection", "Pending", "run", "start", "other_rate"]


@dataclass
class OptimalSection:
    spec: Spec
    result: OptimalResult
    band_bound_s: float | None
    exact_stop_s: float
    other_rate_hz: float
    other: OptimalResult
    other_band_bound_s: float | None

    def entry(self) -> dict:
        return optimal_entry(self.result)

    def details(self) -> dict:
        return {"certified_any_input": self.result.certified_any_input, "message": self.result.message,
                "n_lp_solves": self.result.n_lp_solves, "exact_stop_s": self.exact_stop_s,
                "band_double_integrator_s": self.band_bound_s,
                "other_rate": {"sample_rate_hz": self.other_rate_hz, "settle_s": self.other.settle_s,
                               "infeasible_below_s": self.other.infeasible_below_s,
                               "band_double_integrator_s": self.other_band_bound_s,
                               "solve_time_s": self.other.solve_time_s}}


def _solve(spec: Spec, model: ContinuousModel, rate: float) -> OptimalResult:
    return minimum_settling(zoh(model, rate), spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s,
                            a_max=spec.a_max_m_s2)


def other_rate(spec: Spec) -> float:
    """The second sample rate of the section: 200 kHz, or 100 kHz when the spec's is 200 kHz."""
    return 200e3 if spec.sample_rate_hz != 200e3 else 100e3


@dataclass
class Pending:
    """The optimum at the spec's rate (:attr:`result`), the other rate's and the bounds on their way
    (:meth:`section`)."""

    spec: Spec
    result: OptimalResult
    other_rate_hz: float
    _other: object        # a Future of the other rate's OptimalResult
    _band: object         # a Future of the band bound at the spec's rate
    _other_band: object   # a Future of the band bound at the other rate

    def section(self) -> OptimalSection:
        """Wait for the other rate and the bound, and assemble the section."""
        return OptimalSection(spec=self.spec, result=self.result, band_bound_s=self._band.result(),
                              exact_stop_s=self.spec.profile("trapezoid").duration_s,
                              other_rate_hz=self.other_rate_hz, other=self._other.result(),
                              other_band_bound_s=self._other_band.result())


def start(spec: Spec, model: ContinuousModel, background: Background, *, progress=print) -> Pending:
    """The optimum at the spec's rate here; at :func:`other_rate` and the band bounds in `background`
    (the other core), at the same time."""
    rate = other_rate(spec)
    progress(f"beyond the paper: minimum settling time by LP at {spec.sample_rate_hz / 1e3:g} kHz"
             + (f" (and at {rate / 1e3:g} kHz on the other core)" if background.enabled else ""))
    # no guess from this rate's optimum for the other (it would save LPs there, but serialise the two searches)
    other_spec = replace(spec, sample_rate_hz=rate)
    other = background.submit(_solve, other_spec, model, rate)
    other_band = background.submit(band_bound_s, other_spec, rate)
    band = background.submit(band_bound_s, spec, spec.sample_rate_hz)
    r = _solve(spec, model, spec.sample_rate_hz)
    progress(f"  settle {r.settle_s * 1e3:.3f} ms, {r.infeasible_below_s * 1e3:.3f} ms certified infeasible "
             f"({r.n_lp_solves} LPs, {r.solve_time_s:.1f} s)")
    return Pending(spec=spec, result=r, other_rate_hz=rate, _other=other, _band=band, _other_band=other_band)


def run(spec: Spec, model: ContinuousModel, *, progress=print) -> OptimalSection:
    """Both rates, one after the other in this process."""
    with Background(enabled=False) as bg:
        return start(spec, model, bg, progress=progress).section()
