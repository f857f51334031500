"""The minimum-settling optimum as ffc reports it: its ``results.json`` entry and the kinematic bound.

Shared by ``ffc optimal`` and ``ffc reproduce`` (:mod:`ffc.reproduce.optimal`).
"""

from __future__ import annotations

from ffcore.optimal import OptimalResult, double_integrator, minimum_settling
from ffcore.spec import Spec

__all__ = ["optimal_entry", "band_bound_s"]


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
