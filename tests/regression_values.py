"""The project's own results that tests pin, in one place, each with the command that produced it.

A regression value is what ffcore computes today, not an external truth: a test that pins one says so
by importing it from here, and where an independent oracle exists the test that checks it against the
oracle is named beside it. When a deliberate change moves one of these numbers, change it here (and
the README/docs figure it comes from) in the same commit, and rerun the command to see the new value.

All at the paper's spec (500 um, 1 um, 2 m/s, 300 g = 2941.995 m/s^2), 100 kHz, unless said otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RegressionValue", "LP_OPTIMUM_SETTLE_S", "LP_SEARCH_COUNTS", "ALGORITHM_1_HALFSINE_TRIALS_TO_1UM",
           "ALGORITHM_1_HALFSINE_TRIALS_TO_1UM_FIXED"]


@dataclass(frozen=True)
class RegressionValue:
    value: float
    unit: str
    command: str      # what prints it
    checked_by: str   # the test that holds it against an independent oracle ("" when none exists)


#: the LP's minimum settling time on the paper's model (84 samples)
LP_OPTIMUM_SETTLE_S = RegressionValue(
    0.840e-3, "s", "ffc optimal",
    "tests/test_optimal.py::test_sparse_formulation_agrees_with_dense_markov_oracle (a dense lifted-matrix LP: "
    "feasible at 84 samples, infeasible at 83)")

#: ffc learn --initial zero --profile halfsine (Algorithm 1 on the built-in stage, the paper's Fig. 14 run):
#: the first trial within 1 um that settles (the paper: about 7)
ALGORITHM_1_HALFSINE_TRIALS_TO_1UM = RegressionValue(
    6, "trials", "ffc learn --initial zero --profile halfsine --iterations 6 --final-value free",
    "tests/test_learning_methods.py::test_papers_halfsine_from_zero_in_fewer_trials_with_norm_optimal "
    "(Algorithm 1 with the dense lifted matrix of scipy's dlsim on the same stage)")

#: the same run with the final value fixed where the target is reached (the default, --final-value record)
ALGORITHM_1_HALFSINE_TRIALS_TO_1UM_FIXED = RegressionValue(
    4, "trials", "ffc learn --initial zero --profile halfsine --iterations 6",
    "")

#: the LP search's cost on tests/test_optimal_small.py's tiny problems (10 kHz, 1 mm, 20 um, 0.8 m/s, 1000 m/s^2):
#: LPs solved by minimum_settling, per case (the model's name in that file, and the option given). The answers
#: are checked against the dense oracle there; these counts are only what the search spends (the galloping seeds,
#: the braking estimate, the proposal, the memo): a deliberate change of the search changes them here
LP_SEARCH_COUNTS = RegressionValue(
    {"second": 11, "nmp4": 14, "lead": 7, "creep": 24, "creep_fast": 21, "creep_slow": 21, "di": 11,
     "second guess_s=1.8e-3": 8, "nmp4 guess_s=2.3e-3": 10, "creep guess_s=2.9e-3": 22,
     "lead length_m=2.2e-5 a_max=80": 11, "second length_m=1e-5 v_max=8e-4 a_max=1": 4,
     "second u_max=9.8e-4 horizon_s=4e-3": 13, "nmp4 guess_s=1.8e-3": 14, "nmp4 guess_s=2.7e-3": 11,
     "creep guess_s=4.1e-3": 27,
     "second length_m=9.8e-4 a_max=1e9": 16, "creep_fast guess_s=2.5e-3": 18,
     "nmp4 d2u_max=5e3 horizon_s=4e-3": 14, "creep d2u_max=2e3": 25},
    "LPs", "python -m pytest tests/test_optimal_small.py -k lp_counts (a failure prints the counts found)", "")
