"""The minimum-settling optimum as ffc reports it: its ``results.json`` entry and the kinematic bound.

Shared by ``ffc optimal`` and ``ffc reproduce`` (:mod:`ffc.reproduce.optimal`).
"""

from __future__ import annotations

from dataclasses import replace

from ffcore import ContinuousModel, DiscreteModel, zoh
from ffcore.optimal import OptimalResult, SettlingSearch, double_integrator, minimum_settling, search_settling
from ffcore.spec import Spec

__all__ = ["optimal_entry", "band_bound_s", "other_rate", "start_band_bounds", "search_spec_rate", "search_lps",
           "search_at_rate"]


def optimal_entry(r: OptimalResult) -> dict:
    """The results.json "optimal" block. ``holds``: the LP holds the state at the equilibrium of the final command
    from the horizon on (its terminal condition), so a feasible optimum stays settled."""
    return {"settle_s": r.settle_s, "holds": bool(r.feasible), "infeasible_below_s": r.infeasible_below_s, "solve_time_s": r.solve_time_s,
            "peak_velocity_m_s": r.peak_velocity_m_s, "peak_accel_m_s2": r.peak_accel_m_s2,
            "max_abs_command_m": r.max_abs_command_m}


def band_bound_s(spec: Spec, rate: float) -> float | None:
    """Kinematic bound using the band: the same LP on a ZOH double integrator [s] (its time alone: the
    command is not polished)."""
    return minimum_settling(double_integrator(rate), spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s,
                            a_max=spec.a_max_m_s2, polish=False).settle_s


def other_rate(spec: Spec) -> float:
    """The second sample rate ``ffc reproduce`` reports: 200 kHz, or 100 kHz when the spec's is 200 kHz."""
    return 200e3 if spec.sample_rate_hz != 200e3 else 100e3


def start_band_bounds(spec: Spec, background) -> tuple:
    """Futures of :func:`band_bound_s` at the spec's rate and at :func:`other_rate`, solved in `background`
    (an entered :class:`ffc.parallel.Background`).

    LPs on a double integrator alone: they need neither the model nor scipy.signal nor matplotlib, so
    ``ffc reproduce`` starts them on the other core before it imports those (about 2 s of this core's time).
    """
    rate = other_rate(spec)
    return (background.submit(band_bound_s, spec, spec.sample_rate_hz),
            background.submit(band_bound_s, replace(spec, sample_rate_hz=rate), rate))


def search_spec_rate(model_file: str | None, spec: Spec) -> SettlingSearch:
    """The LPs of the optimum at the spec's rate on the model file's ZOH model (default: the paper's), without
    the verification (:func:`ffcore.optimal.search_settling`): ``ffc reproduce`` runs them beside the band bounds
    while it imports, and verifies the command when its imports are done."""
    from .common import load_discrete

    return search_lps(load_discrete(model_file, spec.sample_rate_hz)[2], spec)


def search_lps(model: DiscreteModel, spec: Spec, *, polish: bool = True,
               guess_s: float | None = None) -> SettlingSearch:
    """The LPs of the optimum of `spec`'s move and band on `model` (:func:`ffcore.optimal.search_settling`: its
    ``result()`` verifies the command by simulation). They need scipy.optimize alone: this module imports neither
    scipy.signal nor matplotlib, so ``ffc reproduce``'s worker forked before those imports runs them as they are.
    `guess_s` only saves LPs; ``polish=False`` for the time alone."""
    return search_settling(model, spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s,
                           a_max=spec.a_max_m_s2, polish=polish, guess_s=guess_s)


def search_at_rate(model: ContinuousModel, spec: Spec, rate: float, *, polish: bool = True,
                   guess_s: float | None = None) -> SettlingSearch:
    """:func:`search_lps` on the ZOH model of `model` at `rate` [Hz]."""
    return search_lps(zoh(model, rate), replace(spec, sample_rate_hz=rate), polish=polish, guess_s=guess_s)
