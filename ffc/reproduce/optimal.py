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

__all__ = ["OptimalSection", "run"]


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


def _solve(spec: Spec, model: ContinuousModel, rate: float) -> tuple[OptimalResult, float | None]:
    r = minimum_settling(zoh(model, rate), spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s,
                         a_max=spec.a_max_m_s2)
    return r, band_bound_s(spec, rate)


def run(spec: Spec, model: ContinuousModel, *, progress=print) -> OptimalSection:
    progress(f"beyond the paper: minimum settling time by LP at {spec.sample_rate_hz / 1e3:g} kHz")
    r, band = _solve(spec, model, spec.sample_rate_hz)
    other_rate = 200e3 if spec.sample_rate_hz != 200e3 else 100e3
    progress(f"  settle {r.settle_s * 1e3:.3f} ms, {r.infeasible_below_s * 1e3:.3f} ms certified infeasible "
             f"({r.n_lp_solves} LPs, {r.solve_time_s:.1f} s); again at {other_rate / 1e3:g} kHz")
    o, o_band = _solve(replace(spec, sample_rate_hz=other_rate), model, other_rate)
    return OptimalSection(spec=spec, result=r, band_bound_s=band, exact_stop_s=spec.profile("trapezoid").duration_s,
                          other_rate_hz=other_rate, other=o, other_band_bound_s=o_band)
