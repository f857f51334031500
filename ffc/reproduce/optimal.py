"""Beyond the paper: the minimum settling time of the problem as posed, for ``ffc reproduce``.

The LP optimum at the spec's sample rate and at the other of 100 / 200 kHz,
with the kinematic bounds beside it (:mod:`ffc.optimum`).
"""

from __future__ import annotations

from dataclasses import dataclass

from ffcore import ContinuousModel
from ffcore.optimal import OptimalResult
from ffcore.spec import Spec

from ..optimum import optimal_entry, other_rate, search_at_rate, start_band_bounds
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


def _solve(spec: Spec, model: ContinuousModel, rate: float, *, polish: bool = True,
           guess_s: float | None = None) -> OptimalResult:
    """The optimum at `rate`; ``polish=False`` for its time alone (the other rate's command is not reported);
    `guess_s` saves LPs, the answer does not depend on it."""
    return search_at_rate(model, spec, rate, polish=polish, guess_s=guess_s).result()


@dataclass
class Pending:
    """The optimum at the spec's rate (:attr:`result`), the other rate's and the bounds on their way
    (:meth:`section`)."""

    spec: Spec
    result: OptimalResult
    other_rate_hz: float
    _background: Background
    _other: object               # a Future of the other rate's SettlingSearch (verified by section())
    _bands: tuple | None = None  # Futures of the band bounds at the spec's rate and at the other
    first: object = None         # what start's `first` returned

    def bounds(self) -> None:
        """Queue the band bounds in the background (after whatever was queued since :func:`start`: nothing
        waits for them before :meth:`section`), unless :func:`start` was given them on their way."""
        if self._bands is None:
            self._bands = start_band_bounds(self.spec, self._background)

    def section(self) -> OptimalSection:
        """Wait for the other rate and the bounds, and assemble the section."""
        self.bounds()
        band, other_band = self._bands
        return OptimalSection(spec=self.spec, result=self.result, band_bound_s=band.result(),
                              exact_stop_s=self.spec.profile("trapezoid").duration_s,
                              other_rate_hz=self.other_rate_hz, other=self._other.result().result(),
                              other_band_bound_s=other_band.result())


def start(spec: Spec, model: ContinuousModel, background: Background, *, progress=print,
          bounds: tuple | None = None, search=None, first=None) -> Pending:
    """The optimum at the spec's rate here; at :func:`other_rate` in `background` (the other core), at the
    same time (its LPs there, their command verified here by :meth:`Pending.section`). The band bounds: `bounds` (:func:`ffc.optimum.start_band_bounds`'s futures), else they follow in
    `background` (:meth:`Pending.bounds`).

    `search`: a future of the spec rate's LPs already solved elsewhere (:func:`ffc.optimum.search_spec_rate`),
    verified here. `first`: called with the spec rate's result as soon as it exists (it queues work that
    needs it: :attr:`Pending.first` is what it returns); with `search`, before the other rate's LP is queued,
    which this process then does not wait behind.
    """
    rate = other_rate(spec)
    progress(f"beyond the paper: minimum settling time by LP at {spec.sample_rate_hz / 1e3:g} kHz"
             + (f" (and at {rate / 1e3:g} kHz on the other core)" if background.enabled else ""))
    then = first or (lambda _r: None)
    guess = None
    if search is not None:
        r = search.result().result()
        queued = then(r)
        guess = r.settle_s if r.feasible else None
    # this rate's optimum is the other's guess when it is known already (4 of 14 LPs fewer at 200 kHz; not
    # worth serialising the two searches otherwise); its command is not reported: its time alone (no polish)
    other = background.submit(search_at_rate, model, spec, rate, polish=False, guess_s=guess)
    if search is None:
        r = _solve(spec, model, spec.sample_rate_hz)
        queued = then(r)
    progress(f"  settle {r.settle_s * 1e3:.3f} ms, {r.infeasible_below_s * 1e3:.3f} ms certified infeasible "
             f"({r.n_lp_solves} LPs, {r.solve_time_s:.1f} s)")
    return Pending(spec=spec, result=r, other_rate_hz=rate, _background=background, _other=other, _bands=bounds,
                   first=queued)


def run(spec: Spec, model: ContinuousModel, *, progress=print) -> OptimalSection:
    """Both rates, one after the other in this process."""
    with Background(enabled=False) as bg:
        return start(spec, model, bg, progress=progress).section()
