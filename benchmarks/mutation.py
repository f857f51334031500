"""Mutation testing of the core modules: how many deliberate bugs the tests catch (issue 18, item 3).

Python modules: mutmut 3 (PyPI; ``pip install -e ".[mutation]"``), one module at a time with the tests
that cover it, in a throw-away copy of the repository (nothing is written into the checkout but
docs/mutation.md). The C plant engine (``ffcore/engine/plant_engine.c``): no maintained tool mutates C
here, so :func:`c_mutants` writes operator mutants of its code lines (arithmetic, comparison, logical
and increment operators, the constants 0.0/1.0/0.5, dropped ``break``) and each is compiled and run, in its
own copy of the repository, against tests/test_engine.py's tests of the compiled engine (:data:`C_TARGET`,
quick and broad ones first; they check the C engine bit for bit against its Python twin, and its memory
through a counting allocator and the sanitizers), then its survivors against the native FMU's runs
(:data:`C_SECOND`). ``--children N`` runs N mutants at once (threads, each driving one pytest process under
a CPU limit), the first stage for every mutant before the second; ``--c-log FILE`` appends each result to
FILE as it comes and takes the results already there (an interrupted run resumes), and ``--c-report FILE``
writes the section of an unfinished run from its log: the mutants run, in a seeded random order, are a
random sample of the file, and nothing is counted for those not run.

A mutant is *killed* when a test fails (or times out) with it, *survived* when every selected test
passes; the score is killed / (killed + survived + not covered). Every survivor is listed in
docs/mutation.md with the reason from :data:`NOTES` (why it is equivalent), keyed by its diff.

Not for CI: it takes long (hours for all modules on 2 shared cores) and runs at ``nice -n 10`` with
one worker. Run:  python benchmarks/mutation.py [MODULE ...] [--list] [--children N] [--keep] [--survivors]
e.g.  python benchmarks/mutation.py metrics discretize   (each section of docs/mutation.md is replaced
by its module's run). ``--survivors`` runs again only the mutants a module's section lists (found by
their keys, so a renumbering by edits elsewhere in the module does not matter) and keeps the earlier
run's other results: the quick check that new tests kill what they were written for.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "mutation.md"


@dataclass(frozen=True)
class Target:
    name: str
    path: str                       # the module mutated (relative to the repository)
    tests: tuple[str, ...]          # the tests that cover it (pytest selection)
    env: dict = field(default_factory=dict)
    why_tests: str = ""
    deselect: tuple[str, ...] = ()  # tests of those files left out (pytest node ids), with why in why_tests


TARGETS = [
    Target("metrics", "ffcore/metrics.py", ("tests/test_metrics.py", "tests/test_inverse.py")),
    Target("discretize", "ffcore/discretize.py", ("tests/test_discretize.py", "tests/test_filters.py",
                                                  "tests/test_inverse.py", "tests/test_static_delay.py")),
    Target("filters", "ffcore/filters.py", ("tests/test_filters.py", "tests/test_inverse.py",
                                            "tests/test_discretize.py", "tests/test_ilc.py")),
    Target("inverse", "ffcore/inverse.py", ("tests/test_inverse.py", "tests/test_designs.py")),
    Target("ilc", "ffcore/ilc.py", ("tests/test_ilc.py", "tests/test_learning_methods.py")),
    Target("ilc_methods", "ffcore/ilc_methods.py", ("tests/test_learning_methods.py", "tests/test_norm_optimal.py")),
    Target("plant", "ffcore/plant.py", ("tests/test_plant.py", "tests/test_engine.py", "tests/test_friction.py")),
    Target("oracle", "ffcore/engine/oracle.py", ("tests/test_engine.py", "tests/test_plant.py")),
    Target("optimal", "ffcore/optimal.py", ("tests/test_optimal_small.py",
                                            "tests/test_optimal.py::test_the_galloping_search_finds_the_threshold_from_any_seed"),
           env={"PYTEST_PLUGINS": "mutation_order", "PYTHONPATH": "{work}/benchmarks"},   # fastest tests first
           why_tests="tests/test_optimal_small.py: 2nd- and 4th-order models and integrators at 10 kHz on horizons "
                     "of 12 to 121 samples, each result against a dense lifted-matrix LP of scipy's own realization "
                     "(brute force over K) or a closed form, about 25 s in all, run fastest first (benchmarks/"
                     "mutation_order.py: a mutant stops at the cheapest test that fails); tests/test_optimal.py's "
                     "searches on the paper's model at 100 kHz take minutes per mutant and check the same code paths"),
    Target("master", "ffc/cosim/master.py", ("tests/test_cosim.py", "tests/test_cosim_master.py",
                                             "tests/test_cosim_native_loop.py", "tests/test_fmi3.py",
                                             "tests/test_cosim_run.py"),
           why_tests="the FMUs, the Kestrel servo and its native controller are built once beforehand "
                     "(FFC_TEST_FMU_DIR) instead of in every mutant's run; left out: the three `ffc cosim` CLI "
                     "tests (the master runs in a subprocess there, where mutmut sees no call, so it never runs "
                     "them for a mutant: they only cost its stats run 2 min) and the pythonfmu pair's variants "
                     "of the in-process and y - y* tests (the same master lines as the native pair's variant "
                     "through fmpy, 3 to 10 times slower; the pythonfmu pair still runs in the vendor servo, "
                     "Kestrel, Ctrl-C and python-loop tests)",
           deselect=("tests/test_cosim.py::test_cli_cosim_writes_every_trial",
                     "tests/test_cosim.py::test_cli_cosim_hold_plays_the_final_command_and_checks_the_band",
                     "tests/test_fmi3.py::test_cli_cosim_with_the_fmi3_plant",
                     "tests/test_cosim.py::test_cosim_trials_equal_the_in_process_iterations"
                     "[StagePlant-ILCController-python]",
                     "tests/test_cosim.py::test_recorded_tracking_error_is_y_minus_y_star_sample_by_sample"
                     "[StagePlant-ILCController-python]")),
]
#: the C engine's tests: test_engine.py's tests of the compiled engine, the quick ones that cover the most paths
#: first, those that need no feedforward design (the ACI command, 1.5 s) before those that do (pytest runs them
#: in this order and stops at the first failure): the biproper linear path, the memory host (friction, delay queue,
#: copies), more modes than a chunk, snapshots, errors, then the paper's stage with the ACI command, the delays,
#: and the long random and split-time ones. Left out,
#: because no C mutant can change their outcome but by not compiling, which every test kept catches: the loader,
#: cache-key and fake-compiler tests, the Python-only ones, and two processes compiling at once (3 s; it checks
#: the cache file, not the engine). A test added to test_engine.py must be added here to count.
_E = "tests/test_engine.py::"
C_TARGET = Target("plant_engine.c", "ffcore/engine/plant_engine.c", tuple(_E + t for t in (
    "test_a_biproper_model_keeps_its_feedthrough_in_both_engines",
    "test_the_engine_allocates_through_the_callers_allocator_and_releases_everything",
    "test_more_modes_than_a_chunk_give_the_same_doubles_on_both[37-linear]",
    "test_more_modes_than_a_chunk_give_the_same_doubles_on_both[32-linear]",
    "test_snapshots_at_rest_and_off_the_grid_are_the_same_data_from_both[friction]",
    "test_snapshots_at_rest_and_off_the_grid_are_the_same_data_from_both[linear]",
    "test_non_finite_state_is_the_same_error_from_both",
    "test_a_non_finite_mode_is_the_same_error_from_both[z_re-friction]",
    "test_a_non_finite_mode_is_the_same_error_from_both[z_re-linear]",
    "test_a_non_finite_mode_is_the_same_error_from_both[z_im-friction]",
    "test_a_non_finite_mode_is_the_same_error_from_both[z_im-linear]",
    "test_a_non_finite_mode_is_the_same_error_from_both[xf-friction]",
    "test_a_non_finite_mode_is_the_same_error_from_both[xf-linear]",
    "test_steps_past_the_clock_range_are_refused[c]",
    "test_the_clock_range_ends_exactly_at_2_to_the_62_quanta[no-delay-c]",
    "test_the_clock_range_ends_exactly_at_2_to_the_62_quanta[delay-c]",
    "test_a_snapshot_with_another_number_of_modes_is_refused[c]",
    "test_the_courant_number_is_the_closed_form_on_both[hardware-like]",
    "test_the_courant_number_is_the_closed_form_on_both[viscous]",
    "test_compiled_equals_pure_python_on_the_paper_stage[linear]",
    "test_step_by_step_equals_the_whole_record",
    "test_snapshots_are_plain_data_and_restore_across_backends[c-python]",
    "test_snapshots_are_plain_data_and_restore_across_backends[python-c]",
    "test_snapshots_are_plain_data_and_restore_across_backends[c-c]",
    "test_compiled_equals_pure_python_on_the_paper_stage[no-delay]",
    "test_compiled_equals_pure_python_on_the_paper_stage[one-sample-delay]",
    "test_compiled_equals_pure_python_on_the_paper_stage[noise-quantization]",
    "test_a_delay_of_one_quantum_is_queued_as_any_other[friction]",
    "test_a_delay_of_one_quantum_is_queued_as_any_other[linear]",
    "test_the_friction_transition_at_expm3s_scaling_boundary",
    "test_a_full_step_cache_gives_the_same_doubles_on_both",
    "test_twenty_step_durations_in_turn_give_the_same_doubles_on_both[friction]",
    "test_twenty_step_durations_in_turn_give_the_same_doubles_on_both[linear]",
    "test_a_failed_allocation_is_reported_and_leaks_nothing",
    "test_the_engine_runs_clean_under_the_address_and_undefined_behaviour_sanitizers",
    "test_compiled_equals_pure_python_on_random_parameters_and_models",
    "test_any_split_of_time_gives_the_same_doubles_on_both[friction]",
    "test_any_split_of_time_gives_the_same_doubles_on_both[linear]",
    "test_compiled_equals_pure_python_on_the_paper_stage[hardware-like]",
    "test_more_modes_than_a_chunk_give_the_same_doubles_on_both[37-friction]",
    "test_more_modes_than_a_chunk_give_the_same_doubles_on_both[32-friction]")),
                  why_tests="each mutant compiled in its own copy of the repository; test_engine.py's tests of the "
                            "compiled engine, quick and broad ones first (left out: the loader, cache, fake-compiler "
                            "and Python-only tests: a C mutant changes them only by not compiling, which every test "
                            "kept catches); the survivors run again with test_native_fmu.py and test_friction.py "
                            "(the native FMU compiles the same file; the tests of other hosts, builds and the "
                            "model description left out, see C_SECOND_DESELECT)")
C_SECOND = ("tests/test_native_fmu.py", "tests/test_friction.py")
#: left out of the second stage (it runs for every survivor of the first, 25 s of CPU whole): the tests that build
#: another FMU or host around the same engine (the linear FMU and a model file through the CLI, the C host and the
#: sources alone), read the model description or the binary's symbols, or run the pythonfmu plant and the
#: controller beside the native plant; the native plant's own runs through fmpy are kept (friction, linear part,
#: irregular steps, noise, the reference CSV, get/set/serialized state, two instances, reset, refusals)
_N = "tests/test_native_fmu.py::"
C_SECOND_DESELECT: tuple[str, ...] = tuple(_N + t for t in (
    "test_linear_fmu_is_the_model", "test_any_model_file_through_the_cli", "test_fmpy_validate_finds_no_problems",
    "test_model_description_keeps_the_contract", "test_c_host_without_python_reproduces_the_reference",
    "test_sources_alone_compile_to_the_same_plant", "test_binary_exports_exactly_the_fmi2_functions",
    "test_native_matches_the_pythonfmu_plant_fmu", "test_variables_match_the_pythonfmu_plant_fmu",
    "test_controller_learns_on_the_native_plant_through_cosim"))
#: CPU seconds a mutant's pytest may take (the unmutated test_engine.py selection takes about 12, the second stage
#: about 10), and a wall-clock backstop for a machine under load
C_CPU_LIMIT_S = 60
C_WALL_LIMIT_S = 1800

#: mutation types left out: the letter case and XX-wrapping of message strings (the error tests check the
#: value and what was expected in each message, not its typography)
DISABLED = ["string.upper", "string.lower", "string.wrap"]

#: why a surviving mutant is equivalent (or cannot be told apart by any test), by its key in docs/mutation.md
NOTES: dict[str, str] = {
    # ffcore/engine/oracle.py
    '65ea0b267c': "killed now by tests/test_engine.py::test_a_biproper_model_keeps_its_feedthrough_in_both_engines "
                  "(D = 3 against scipy's dlsim: the paper's stage has D = 0)",
    '9673b2d62e': "equivalent: the step cache holds transition matrices that are a deterministic function of the "
                  "tick count; never reading it recomputes the same doubles (only slower)",
    '68b1063091': "equivalent: get(None) never hits (the keys are tick counts), so every step is recomputed: the "
                  "same doubles, only slower",
    'fb69f12ba5': "equivalent: storing None makes every later lookup miss and recompute the same doubles",
    '486ea947ee': "equivalent: the cache's size cap (memory only); one entry more changes no value",
    '381d2d677b': "equivalent: the cache's size cap (memory only); one entry more changes no value",
    '6ca91b5661': "equivalent: the only caller (OracleModel.run, from PhysicalPlant.simulate) passes noise only when "
                  "std > 0 and 0.0 otherwise, so with std = 0 the mutant adds 0.0: the same number (-0.0 becomes "
                  "+0.0, equal)",
    '89a0b6f8fc': "equivalent: noise is None exactly when std = 0 (PhysicalPlant.simulate), and measure() adds the "
                  "noise sample only when std > 0: the 1.0 is never added",
    # ffcore/engine/oracle.py, the rest of its survivors (17 Dec 2026)
    '99101da3d3': "equivalent: the branches differ only for |br| = |bi|, where bi/br and br/bi are both the same +-1 and each branch's products and sums are the other's up to exact sign changes: the same doubles",
    '2db3809c0b': "equivalent: the norm is the largest column sum; taking a tie's equal sum again gives the same value",
    '7d1a7c70e3': 'equivalent: matmul overwrites every entry of its output before returning it',
    '57d8cb18b5': "equivalent: the product's rows get a fourth entry that nothing reads (every loop runs over range(3))",
    '7888e688df': 'equivalent: the product gets a fourth row that nothing reads (every loop runs over range(3))',
    '355d804f5b': "equivalent: the identity's rows get a fourth entry that nothing reads (every loop runs over range(3))",
    '7733b842ba': 'equivalent: the identity gets a fourth row of zeros that nothing reads (every loop runs over range(3))',
    'f751ea4be2': "equivalent: the series converges long before its 40th term (at most 7 terms on 1200 transitions of 200 random parameter sets of tests/test_engine.py's generator, the friction matrix being nearly nilpotent; about 16 for any matrix of norm 0.5): a 41st term is never reached",
    '7c793ff191': "equivalent: past convergence every further term of the series is below 1e-18 of its entry, far under half an ulp (1.1e-16), so summing on to the 40th term leaves every double of the sum as it is (the C engine breaks at convergence: tests/test_engine.py's bit-for-bit records agree)",
    '5f5f58a066': "equivalent: past convergence every further term of the series is below 1e-18 of its entry, far under half an ulp (1.1e-16), so summing on to the 40th term leaves every double of the sum as it is (the C engine breaks at convergence: tests/test_engine.py's bit-for-bit records agree)",
    'b58ba63106': "equivalent: past convergence every further term of the series is below 1e-18 of its entry, far under half an ulp (1.1e-16), so summing on to the 40th term leaves every double of the sum as it is (the C engine breaks at convergence: tests/test_engine.py's bit-for-bit records agree)",
    '9af884e934': "equivalent: '<' never holds for an entry whose term and sum are both 0 (the matrix's zero last row), so the series runs to its 40th term; past convergence every further term of the series is below 1e-18 of its entry, far under half an ulp (1.1e-16), so summing on to the 40th term leaves every double of the sum as it is (the C engine breaks at convergence: tests/test_engine.py's bit-for-bit records agree)",
    'ff0f400f45': "equivalent: the plant passes numpy's eig results, float or complex; .real and .imag of a float array are its values and zeros, the same lists",
    'b3bfb760e1': "equivalent: the plant passes numpy's eig results, float or complex; .real and .imag of a float array are its values and zeros, the same lists",
    '122b18ee21': 'equivalent: run is called only for a record of at least one sample (PhysicalPlant.simulate returns an empty record itself), whose first step sets the code',
    'a8e140fba1': 'equivalent: af[0][0] is 0.0, and 0.0 / tau = 0.0 * tau = 0.0',
    '0e5c63c3af': 'equivalent: bf[0] is 0.0, and 0.0 / tau = 0.0 * tau = 0.0',
    '50b9f0ed7a': "equivalent: a zero delay's queue entry is due at once (at self.n) and is taken off before the first step, setting u_now = u as the else branch does; the queue is empty again when advance returns",
    '4544b09c68': "equivalent: grid is read only when friction is on (on_grid's and the test), and then set first",
    '737692794f': 'equivalent: at n_end == grid both choices make n_next the same number',
    'fe5396b0de': 'equivalent: a command due exactly at n_next makes n_next the same number',
    '663da19d59': "equivalent: a snapshot's numbers (floats, or ints from a hand-written file) give the same values: an int becomes float in the first product with it (and 0 == 0.0 in the snapshot's comparison)",
    'e9628c5067': "equivalent: a snapshot's numbers (floats, or ints from a hand-written file) give the same values: an int becomes float in the first product with it (and 0 == 0.0 in the snapshot's comparison)",
    'dd76de3372': "equivalent: a snapshot's numbers (floats, or ints from a hand-written file) give the same values: an int becomes float in the first product with it (and 0 == 0.0 in the snapshot's comparison)",
    '05c5a0bd73': "equivalent: a snapshot's numbers (floats, or ints from a hand-written file) give the same values: an int becomes float in the first product with it (and 0 == 0.0 in the snapshot's comparison)",
    '0bde902abf': 'equivalent: without friction phi and gam are never read (advance uses them only when friction is on), and the step is not exposed',
    'c91b64118c': 'equivalent: without friction phi and gam are never read (advance uses them only when friction is on), and the step is not exposed',
    '1e41ef15ca': 'equivalent: without friction phi and gam are never read (advance uses them only when friction is on), and the step is not exposed',
    'f2005e6252': 'equivalent: without friction phi and gam are never read (advance uses them only when friction is on), and the step is not exposed',
    'b02e90dbeb': 'equivalent: without friction phi and gam are never read (advance uses them only when friction is on), and the step is not exposed',
    'e7c00cc109': 'equivalent: without friction phi and gam are never read (advance uses them only when friction is on), and the step is not exposed',
    # ffcore/engine/plant_engine.c (its own operator mutants, 17 Dec 2026)
    'a9cc1c56e1': "equivalent: acc is set from the first chunk's first term (sum_terms with first = 1) before it is read",
    '09e42658e3': "equivalent: acc is set from the first chunk's first term (sum_terms with first = 1) before it is read",
    '90bc7f724b': "equivalent: no engine has 0 modes (PhysicalPlant refuses a model without poles: 'needs a model with poles'; the native plant is generated from its modal form)",
    '8fb860d788': 'equivalent: at n - i0 == PLANT_CHUNK both branches give len = PLANT_CHUNK',
    'b059db930c': 'equivalent: at n - i0 == PLANT_CHUNK both branches give len = PLANT_CHUNK',
    '079b0a9f24': 'equivalent: n >= 1 (no engine without modes, see 90bc7f724b), where n > 0 and n >= 0 size the block alike',
    '3267f8421f': 'equivalent: n_modes >= 1 (no engine without modes, see 90bc7f724b), where n_modes > 0 and n_modes >= 0 size the block alike',
    '0ed7ccb7ef': "equivalent: a queue that has exactly the room asked for is reallocated at the same size and copied (the same entries in the same order): an allocation more, balanced (the memory host's tests count them)",
    '837eeec2bc': 'equivalent: the queue doubles once more when the room asked for is a power of two: more room, the same entries',
    '58ae720764': "equivalent: a copy is between two states of one model (the FMU's get/set state), whose n_modes are equal",
    '7c920e2578': "equivalent: the branches differ only for |br| = |bi|, where bi/br and br/bi are both the same +-1 and each branch's products and sums are the other's up to exact sign changes (as the oracle's 99101da3d3)",
    'b433e9a315': "equivalent: the norm is the largest column sum; taking a tie's equal sum again gives the same value",
    'c98f779501': 'equivalent: the series converges long before its 40th term (at most 7 terms on 1200 transitions of 200 random parameter sets; about 16 for any matrix of norm 0.5): the 40th is never reached',
    '8136a1dedc': "equivalent: '<' never holds for an entry whose term and sum are both 0 (the matrix's zero last row), so the series runs to its 40th term; past convergence every further term of the series is below 1e-18 of its entry, far under half an ulp (1.1e-16): summing on to the 40th term leaves every double of the sum as it is (the Python twin breaks at convergence: the bit-for-bit records agree)",
    '2c4a9be28c': 'equivalent: past convergence every further term of the series is below 1e-18 of its entry, far under half an ulp (1.1e-16): summing on to the 40th term leaves every double of the sum as it is (the Python twin breaks at convergence: the bit-for-bit records agree)',
    '5b465aae44': "killed now by tests/test_engine.py::"
                  "test_the_engine_runs_clean_under_the_address_and_undefined_behaviour_sanitizers (the memory host "
                  "copies a queue of 16 into a fresh state, whose 16 entries it then fills exactly: the 17th written "
                  "is past the block; checked by hand on the mutant)",
    '218f0659e1': "equivalent: a copy is between two states of one model (the FMU's get/set state), whose n_modes are "
                  "equal: i < dst->n_modes decides",
    '7c8fa9673c': "equivalent: a copy is between two states of one model (the FMU's get/set state), whose n_modes are "
                  "equal: i < src->n_modes decides",
    '52d17d7f48': "not told apart (the same doubles on every parameter set tested): the rule 'term <= 1e-18 / |sum|' is "
                  "looser than 1e-18 |sum| only for entries below 1 in magnitude, and the friction matrix is nearly "
                  "nilpotent (its terms shrink by |a01 a10 tau^2| ~ 2e-8 every two orders): the terms the looser rule "
                  "leaves out are below half an ulp of their entries",
    'def2741b83': 'equivalent: without friction phi and gam (fr) are never read (plant_advance uses them only when friction is on)',
    '30b0fff8de': "equivalent (speed only): every duration hashes to slot 0 and probes from there; the cache still returns each duration's own transition (or the scratch block's, computed afresh)",
    '1e1e9a5598': 'equivalent: probe 32 is slot h again, already found neither free nor a match; the scratch block follows as before',
    'ff46abb8da': "equivalent (speed only): the probes run down from h instead of up (unsigned arithmetic: 2^64 is a multiple of 32); the cache still returns each duration's own transition",
    'e3c528b3a0': 'equivalent (speed only): no slot is ever filled (only a taken slot would be), so every transition is computed afresh into the scratch block and used at once, and `full` is never set (tr is the scratch block)',
    'a13841b932': 'equivalent: the noise sample is 0.0 when noise_std_m = 0 (plant_run passes none: 0.0), and y + 0.0 is y (-0.0 becomes +0.0, equal)',
    '3e71452f74': 'equivalent: rate is read only when have_rate is set, which happens only with rate',
    '7236d27a4a': 'equivalent: with delay_ticks = 0 the added condition is n > PLANT_MAX_QUANTA, which the clock never reaches (every step is refused before it)',
    '5ab0dc9960': "equivalent: a zero delay's queue entry is due at once (at s->n) and is taken off before the first step, setting u_now = u as the else branch does (the oracle's 50b9f0ed7a)",
    '445f1b1a86': 'equivalent: at n_end == grid both choices make n_next the same number',
    '5b017d0721': 'equivalent: a command due exactly at n_next makes n_next the same number',
    '45861a6aeb': 'equivalent: the rate of a last step ending on the grid is computed but never read (the next call starts with have_rate = 0 and takes re_dot); modal_step_rate steps z as modal_step does',
    'ba6964cba0': 'equivalent: rate then holds Re(cl . z) of the z just stepped after more steps, and it is read only at a grid instant, after the step that ended there computed it in both',
    '71267e6fb4': 'equivalent: plant_run is given no noise only when noise_std_m = 0 (PhysicalPlant.simulate), and plant_measure adds the sample only when noise_std_m > 0: the 1.0 is never added',
    # ffcore/ilc.py (run of 17 Dec 2026)
    '1bcebd2320': "equivalent: an integer error record becomes float in the adjoint's filtering and the products "
                  "that follow (isfinite takes either)",
    '974965b855': "equivalent: an integer error record becomes float in the adjoint's filtering and the products "
                  "that follow (isfinite takes either)",
    '6d363b9979': 'equivalent: gradient_update takes safe_step(model) itself when given alpha = None',
    '3c21fdcc20': 'equivalent: options.alpha is None exactly when the else branch would run, and gradient_update '
                  'then takes safe_step(model) itself (or the line search, which ignores alpha)',
    'f5013e307c': 'equivalent: the loop always ends at it == max_iterations (the break before the update), so a '
                  'longer range is never reached',
    '9c8c0d59a1': "equivalent: u + du is float64 for any real du the law returns (a float32 one converts exactly), and "
                  "max |du| is the same number",
    'd8869d3a73': "equivalent: u + du is float64 for any real du the law returns (a float32 one converts exactly), and "
                  "max |du| is the same number",
    '2048d8074d': 'equivalent: with tol_error = 0 the second condition, max |e| < 0, is never true',
    'cc03b40f0a': 'equivalent: with tol_update = 0 the second condition, max |du| < 0, is never true',
    # ffcore/ilc_methods.py (run of 17 Dec 2026)
    'fa90ffd5e5': "equivalent: a LinearOperator given no dtype finds it from one matvec of zeros (float64 here)",
    'b5a14019c6': "equivalent: a LinearOperator given no dtype finds it from one matvec of zeros (float64 here)",
    '83767829d9': "equivalent: learn() converts u0 to float itself, and only the basis law reads the command, whose "
                  "functions convert it again (ffcore/basis.py)",
    'a4da5a7880': "equivalent: learn() converts u0 to float itself, and only the basis law reads the command, whose "
                  "functions convert it again (ffcore/basis.py)",
    'd2cd40314b': "equivalent: an integer record becomes float when it is concatenated with the float pads",
    '9ef9e29a42': "equivalent: an integer record becomes float when it is concatenated with the float pads",
    '68956335e8': "equivalent: a Butterworth low-pass always has a pole off the origin (r > 0: at fs/4, order 1, the "
                  "pole is 5.6e-17), so the else branch never runs",
    '42f4d2a0b8': "equivalent: a Butterworth low-pass always has a pole off the origin (r > 0: at fs/4, order 1, the "
                  "pole is 5.6e-17), so the else branch never runs",
    '54d634e18f': "equivalent: a Butterworth low-pass always has a pole off the origin (r > 0: at fs/4, order 1, the "
                  "pole is 5.6e-17), so the else branch never runs",
    'af2cdf6507': "equivalent: sosfreqz takes an array of frequencies, integer or float, as frequencies (only a "
                  "scalar int would mean a number of points, and atleast_1d makes an array)",
    'da7c0fc157': "equivalent: sosfreqz takes an array of frequencies, integer or float, as frequencies (only a "
                  "scalar int would mean a number of points, and atleast_1d makes an array)",
    '6247aae4b5': "equivalent: d . g = 0 exactly only for g = 0, where beta = 0 and d = -g = 0 either way",
    'e97387ccf8': "equivalent: d_prev is read only after g_prev is set, and both are set together",
    'f619398a2b': "equivalent: every caller passes a float vector (the solvers' iterates); np.array copies it as "
                  "float64 either way",
    '4e88792d23': "equivalent: every caller passes a float vector (the solvers' iterates); np.array copies it as "
                  "float64 either way",
    'd410e9dad6': "equivalent: an integer error record becomes float in the filtering and sums that follow (only a "
                  "zero-work result's du would be integer zeros: the same values)",
    'c61da2b433': "equivalent: an integer error record becomes float in the filtering and sums that follow (only a "
                  "zero-work result's du would be integer zeros: the same values)",
    '2902c5c153': "equivalent: every caller restricts a float record (an adjoint's output, a correction); np.array "
                  "copies it as float64 either way",
    '658105bdaa': "equivalent: every caller restricts a float record (an adjoint's output, a correction); np.array "
                  "copies it as float64 either way",
    '8e74c0cc55': "equivalent: every caller restricts a float record (an adjoint's output, a correction); np.array "
                  "copies it as float64 either way",
    'cab55ebee9': "equivalent: every caller restricts a float record (an adjoint's output, a correction); np.array "
                  "copies it as float64 either way",
    'f79a3d841c': "equivalent: the record is already padded by zeros before and its last value after for longer than "
                  "the filter's memory (its decay to 1e-12); an odd extension of a zero or constant run is that run, "
                  "and what it reflects from the record lies beyond the pad (below 1e-12 of it reaches the record)",
    # ffc/cosim/master.py, drive() and _OpenLoop (run of 17 Dec 2026)
    'ac43255d6f': 'equivalent: the default chunk only sets how often a long experiment hands its record so far to '
                  'on_chunk (every 100 000 or 100 001 samples); the record is the same',
    '3e5fc2f322': "equivalent: fmpy names an instance given None after the model identifier; the instance name is "
                  "only what the FMU logs under",
    '0f17e6c3b9': 'not observable: an FMU told no stop time (or a later one) only loses the right to refuse a step past '
                  'it, and drive never steps past u.size * step (the Kestrel servo refuses such steps: a shorter stop '
                  'time is caught)',
    'cb7ffa54a8': 'not observable: an FMU told no stop time (or a later one) only loses the right to refuse a step past '
                  'it, and drive never steps past u.size * step (the Kestrel servo refuses such steps: a shorter stop '
                  'time is caught)',
    '12210eeb6f': 'not observable: an FMU told no stop time (or a later one) only loses the right to refuse a step past '
                  'it, and drive never steps past u.size * step (the Kestrel servo refuses such steps: a shorter stop '
                  'time is caught)',
    'dd2bca2556': 'not observable in a record: the piece length only bounds how soon the C loop looks for Ctrl-C when '
                  'chunk is longer than 4096 samples (the records and the interrupt sample at a chunk boundary agree)',
    '576a9f3e3a': "killed now by tests/test_cosim_run.py::test_a_plant_asking_to_terminate_ends_the_drive_at_that_step "
                  "(the Kestrel servo's travel limit asks fmi3DoStep to terminate)",
    '5c512c5b20': "killed now by tests/test_cosim_run.py::test_a_plant_asking_to_terminate_ends_the_drive_at_that_step "
                  "(the Kestrel servo's travel limit asks fmi3DoStep to terminate)",
    # ffc/cosim/master.py, the closed loop (run_trial, run_trials, TrialRecord, _run_length; 17 Dec 2026)
    '0a89eae40b': 'not observable: a plant told no stop time only loses the right to refuse a step past it, and '
                  'run_trial never steps past n * h (as drive\'s stop-time survivors above)',
    '2296c180ef': 'not observable: a plant told no stop time only loses the right to refuse a step past it, and '
                  'run_trial never steps past n * h (as drive\'s stop-time survivors above)',
    'be41a6bbfe': 'not observable: n / h is a later stop time than n * h for every step below 1 s (the controllers '
                  'step at 10-40 us), and a later stop time only loses the right to refuse a step past it',
    'a16046d430': "equivalent: fmpy names an instance given None after the model identifier; the instance name is "
                  "only what the FMU logs under",
    'aa40edf3bf': "equivalent: fmpy names an instance given None after the model identifier; the instance name is "
                  "only what the FMU logs under",
    '04ddf8a6ed': "equivalent: the branches differ only at hold_s = 0, where the hold adds math.ceil(0 / h - 1e-9) = 0 "
                  "samples",
    'a2604670d2': "not tested: only a controller asking fmi3DoStep to terminate tells the plant's name from the "
                  "controller's there, and no FMI 3.0 controller here asks (the plant's request is tested: "
                  "tests/test_cosim_run.py::test_a_plant_asking_to_terminate_ends_the_trial_naming_the_plant)",
    '3520d96a77': "equivalent in effect: the condition differs only after the last trial, where the run stops either "
                  "way (deferred_interrupt raises KeyboardInterrupt('interrupted') as it ends, the mutant 'interrupted "
                  "after trial N' one line earlier): the same exception at the same point, after the same on_trial "
                  "calls, only its words differ",
    '7ea53bc37e': "equivalent in effect: the condition differs only after the last trial, where the run stops either "
                  "way (deferred_interrupt raises KeyboardInterrupt('interrupted') as it ends, the mutant 'interrupted "
                  "after trial N' one line earlier): the same exception at the same point, after the same on_trial "
                  "calls, only its words differ",
    '2e68c19eba': "caught, counted suspicious: the mutant raises KeyboardInterrupt after the first of several trials "
                  "with no Ctrl-C, which ends the pytest session (exit code 2, 'interrupted') in the first "
                  "multi-trial test; mutmut counts that exit code as suspicious, not killed",
    'd4669fcdf5': "caught, counted suspicious: every deferred_interrupt then starts as if Ctrl-C had been pressed, and "
                  "the first run's KeyboardInterrupt ends the pytest session (exit code 2, 'interrupted'), which mutmut "
                  "counts as suspicious, not killed",
    '37f33d4114': "equivalent: requested is only tested for truth (`if interrupt.requested`), and None is false as "
                  "False is",
    'ad45d7fb50': "equivalent for every caller: the master's records are float64 arrays (np.empty) and a trial CSV "
                  "read back gives float columns; an integer or float list becomes the same metrics either way (only "
                  "the stored arrays' dtype would differ for an integer list)",
    'a9dbe4654f': "equivalent for every caller: the master's records are float64 arrays (np.empty) and a trial CSV "
                  "read back gives float columns; an integer or float list becomes the same metrics either way (only "
                  "the stored arrays' dtype would differ for an integer list)",
    '5ae0ef0029': "equivalent for every caller: the master's clock is float64 (np.arange(n) * h) and a trial CSV's "
                  "time column is float; the spacing h = float(t[1] - t[0]) is the same number for an integer clock",
    'd8ebd9ab11': "equivalent for every caller: the master's clock is float64 (np.arange(n) * h) and a trial CSV's "
                  "time column is float; the spacing h = float(t[1] - t[0]) is the same number for an integer clock",
    'daeffe2227': "equivalent: a one-sample record is in the band from its sample 0 (settling 0.0 s, ffcore.metrics "
                  "returns it with no h in it) or not settled at all: the else branch's h is never used",
    # ffcore/plant.py (run of 17 Dec 2026)
    '8d3c3d1d35': 'equivalent: a zero noise_std_m draws zeros, and adding them changes no reading',
    'ec05869401': 'differs only for a damping ratio exactly 1.0 after scaling, which no float product hits '
                  '(left as the boundary convention; 1.09 is refused by tests/test_plant.py)',
    '77aea31ea8': 'equivalent for every mode above 1/(2 pi) Hz (the imaginary parts are in rad/s; the stage\'s lowest is '
                  '8844 rad/s)',
    'ca6f7a1747': "equivalent: PhysicalPlant._quanta checks the duration again with the same message",
    '549ac37623': "equivalent: PhysicalPlant._quanta checks the duration again with the same message",
    '764c819011': 'equivalent: the quanta of a repeated duration are computed again (the cache only saves that work)',
    '7efc18ef36': 'equivalent: _d is read only after a duration equal to _duration, which starts as None',
    'b9f922fe22': 'equivalent: restore returns OK or MEMORY, whose error uses neither n nor quantum',
    'b4659ee330': 'equivalent: restore returns OK or MEMORY, whose error uses neither n nor quantum',
    '9bbc47389f': 'equivalent: the clock starts at 0; starting the range check at 1 quantum differs only for a record '
                  'within one quantum (1e-17 s) of the 5368.7 s range',
    'ffc1eb9bed': 'equivalent: with the clock at 0 a delay of 1 tick cannot pass the range (n > MAX_QUANTA - 1 is false)',
    'fee6e4e143': 'equivalent: the name of the intermediate model (only its DC gain is used)',
    '079a48260c': 'equivalent: the name of the intermediate model (only its DC gain is used)',
    '90db5c4f8e': "equivalent: the mismatched model's name is a label for reports, no result",
    '696af32eb4': "equivalent: the mismatched model's name is a label for reports, no result",
    '82fc6124b2': 'equivalent: a default mode_hz of 6945 Hz picks the same mode (the nearest pole pair, 6944 Hz)',
    '945b1f260d': 'equivalent: V is complex, so solve gives the complex b from a real B too',
    '7bb75e046b': 'not observable in a result: the compiled and the Python engine give the same doubles '
                  '(tests/test_engine.py); which one runs is not exposed',
    'a52c2416ff': 'not observable in a result: the compiled and the Python engine give the same doubles '
                  '(tests/test_engine.py); which one runs is not exposed',
    '059d5b7d86': 'not observable in a result: the compiled and the Python engine give the same doubles '
                  '(tests/test_engine.py); which one runs is not exposed',
    'aee382db93': 'not observable in a result: the compiled and the Python engine give the same doubles '
                  '(tests/test_engine.py); which one runs is not exposed',
    'ad39ac4b8b': 'differs only at a Courant number of exactly 1.0 (left as the boundary convention; 0.9 taken and 1.5 '
                  'refused by tests/test_plant.py)',
    '03d82c8392': "not tested: the message of a non-rational model's refusal names 'the built-in physical plant'",
    '95226ddc3c': 'not tested: PhysicalPlant.model is kept for callers; nothing in the tested paths reads it',
    '5f2b89f78b': 'equivalent: np.array copies by default',
    '5b7ea0e2a0': 'equivalent: both engines take the command as float64 themselves (a float32 command gives the same '
                  'record: tests/test_plant.py)',
    '8ff06c4c1a': 'equivalent: both engines take the command as float64 themselves (a float32 command gives the same '
                  'record: tests/test_plant.py)',
    'ec1512bac4': 'equivalent: a zero noise_std_m draws zeros, and adding them changes no reading',
    '731457c7c5': 'equivalent: a zero noise_std_m draws zeros, and adding them changes no reading',
    # ffcore/filters.py (run of 17 Dec 2026)
    '7d1278392b': 'equivalent: an int or float record becomes float in the products and sosfilt that follow',
    'aaf25b5295': 'equivalent: an int or float record becomes float in the products and sosfilt that follow',
    '86978df63b': 'equivalent: an int or float record becomes float in the products and sosfilt that follow',
    '1993acb016': 'equivalent: an int or float record becomes float in the products and sosfilt that follow',
    'dfbf415449': 'equivalent: an int or float record becomes float in the products and sosfilt that follow',
    'd3c151d4db': 'equivalent: an int or float record becomes float in the products and sosfilt that follow',
    'eeac74d56f': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    'be8c68086b': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    '35238d05b2': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    'a791b776df': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    'c0250b905c': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    'b2d5007a7f': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    'b32c5b1c58': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    'b7681be258': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    'aa2c67e70c': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    '7efaa60da2': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    'b843ac218e': 'equivalent: the roots are sorted into conjugate pairs by zpk2sos, which takes real roots as floats or complex alike',
    # ffcore/filters.py, the rest of its survivors (17 Dec 2026): killed by tests/test_filters.py, or equivalent
    'ae676eb5f6': "equivalent: a section without denominator terms (1, 0, 0) has its np.roots at the origin, and |0| "
                  "never raises the radius above its start 0.0",
    '1ca26805c8': "killed now by tests/test_filters.py::test_preview_is_the_slowest_decay_plus_the_sections_span (ZPETC's "
                  "extra sections of origin roots lengthen its FIR preview d + n_u)",
    '719c4ad2c9': "killed now by tests/test_filters.py::test_preview_is_the_slowest_decay_plus_the_sections_span (the "
                  "non-causal inverse's extra sections lengthen its preview)",
    'ce4e123ea5': "equivalent: scipy (>= 1.8; the project needs >= 1.11) documents pairing=None as 'nearest' for a "
                  "digital filter (analog=False)",
    '662d667d74': "equivalent: scipy (>= 1.8; the project needs >= 1.11) documents the default pairing=None as 'nearest' "
                  "for a digital filter (analog=False)",
    '746d221965': "killed now by tests/test_filters.py::test_preview_is_the_slowest_decay_plus_the_sections_span "
                  "(ZPETC's FIR span d + n_u)",
    'e91d920952': "killed now by tests/test_filters.py::test_preview_is_the_slowest_decay_plus_the_sections_span "
                  "(ZPETC's FIR span d + n_u)",
    'cda3b03ffe': "killed now by tests/test_filters.py::test_preview_is_the_slowest_decay_plus_the_sections_span "
                  "(one anticausal pole at 0.5: 40 + 2 samples)",
    '67c952c648': "killed now by tests/test_filters.py::test_preview_is_the_slowest_decay_plus_the_sections_span "
                  "(one anticausal pole at 0.5: 40 + 2 samples)",
    '169d6508e5': "killed now by tests/test_filters.py::test_preview_is_the_slowest_decay_plus_the_sections_span "
                  "(one anticausal pole at 0.5: 40 + 2 samples)",
    'a4a5dac6c3': "equivalent (to rounding): for shift >= 0 one more held sample follows the record; the causal sections "
                  "never carry it back, [:n_out] cuts it, and the anticausal part starts from zi = its steady state for "
                  "end_value, which one more sample of end_value leaves where it is",
    'ea9f2171fa': "killed now by tests/test_filters.py::test_zero_tail_ends_the_input_with_the_record",
    '196f259c3a': "equivalent: at shift 0 the else branch takes v[0:n_out], what concatenating no zeros and cutting at "
                  "n_out gives (v has n_out samples when there is no advance)",
    'b3ad86d467': "equivalent: shift is an int, so shift >= 1 is shift > 0, and at shift 0 the else branch takes "
                  "v[0:n_out], the same samples",
    '13e78194df': "killed now by tests/test_filters.py::test_apply_causal_refuses_a_noncausal_filter_by_name",
    '028886066c': "equivalent: apply_causal runs only for a causal filter (checked just before), whose preview() is "
                  "max(0, -shift) = 0 with no anticausal section: pre=None means pre=0",
    '964b6aad2b': "equivalent: apply_causal runs only for a causal filter (checked just before), whose preview() is "
                  "max(0, -shift) = 0 with no anticausal section: the default pre is 0",
    '71e17a10ad': "equivalent (to rounding): 1 Hz at dt = 1 s is a full turn of the unit circle, exp(-2 pi j) = "
                  "1 + 2.4e-16j; Table I's DC gain and the ACI's are the same doubles",
    '7e37057993': "equivalent: at f = 0 the angle 2 pi f dt is 0 for any dt",
    '14ba650a0b': "equivalent: from_zpk reads only poles.size before from_factors converts the roots to complex",
    'e824925578': "equivalent: anti_sos.shape[1] is 6 for every filter (the layout; the empty one is (0, 6)), so the "
                  "branch is never taken, and anticausal_length of no section is 2 * 0 = 0: advance + 0",
    '208dd1756f': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part",
    'dd7483871f': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part",
    '05155dc2c3': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    '4bcdfee9fc': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    'badb69a5b0': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    '205d5fef86': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    '8f32fc5877': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    'f868758dfc': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    '0cbb492d17': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    '86f663655e': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    'd09d1b7d76': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    '065cbb729c': "killed now by tests/test_filters.py::test_scaled_and_shifted_keep_every_part "
                  "(shifted had no test)",
    # ffcore/inverse.py (run of 17 Dec 2026, after best_truncation became an exact scan and inverse_group_delay a
    # closed form: the coarse-to-fine scan's grid constants and the phase difference's frequency are gone)
    '5a285a400d': "equivalent: a radius the ACI accepts (aci_filter is called first) leaves no zero in [radius, 1) "
                  "(_refuse_inner_zeros), so it splits the zeros as the default 1 does",
    '3a200f015d': "equivalent: total() reads s.index = max(last outside + 1, start); the model's output before the "
                  "first applied sample is (numerically) zero, outside the band for |target| >= epsilon, so last + 1 "
                  ">= start there (and for |target| < epsilon nothing before start is outside): start never decides",
    '3711fc00c1': "equivalent: first_applied(None) is 0 (a NaN scale applies nothing), and start never decides "
                  "s.index (see 3a200f015d)",
    '99d5729f52': "equivalent: the model's filter is causal (no advance, no anticausal part): its preview() is 0, "
                  "what pre=0 asks",
    'c624d2419c': "equivalent: the model's filter is causal (no advance, no anticausal part): its default preview is "
                  "0, what pre=0 asks",
    '06880c732c': "equivalent: one more (zero) output sample before the record adds 1 to every finite total; the "
                  "order of the totals, the ties and the bound P < best_v (one more P tried, whose total is > P) "
                  "give the same P",
    '1e917a76db': "equivalent: trying P = full_pre again gives the total it already has: neither smaller nor a tie "
                  "with a smaller P",
    '848767b244': "equivalent: P = best_v could only win as a tie with a smaller P while the best is still the full "
                  "pre-actuation, whose total would then be below full_pre: settled before sample 0, where the "
                  "output is at rest outside the band",
    '0e5c7b61b2': "killed now by tests/test_inverse.py::"
                  "test_best_truncation_keeps_a_needed_advance_and_the_full_preview_when_nothing_settles (the full "
                  "pre-actuation is the unique best there)",
    'a98778878f': "equivalent: P counts up from 0 below full_pre, and best_P is full_pre or a P already passed: "
                  "P == best_P never happens",
    'e05f5ac2d7': "killed now by tests/test_inverse.py::"
                  "test_a_zero_on_the_unit_circle_is_refused_as_an_unstable_pole_not_a_radius",
    '3ce1cf98e1': "equivalent in the message: the set only merges a conjugate pair's magnitudes, which are the same "
                  "double; rounding to 13 digits instead of 12 differs only for two zero pairs whose magnitudes "
                  "agree to 1e-12 but not 1e-13, and both would print as the same 6-digit number",
    '36e3f240f4': "differs only for a radius of exactly 1.0 + 1e-12, the rounding allowance's edge (left as the "
                  "boundary convention; 1 + 5e-13 taken and 1 + 1e-9 refused by tests/test_inverse.py)",
    # ffcore/optimal.py (run of 17 Dec 2026, tests/test_optimal_small.py)
    'e99b4d1245': "equivalent here: the default HiGHS time limit per LP, 120 or 121 s; no LP of the tests (nor of the "
                  "paper's model: about 1 s per 1000 samples) comes near it",
    'f7ed9ff943': "equivalent: DiscreteModel's continuous field defaults to None",
    'ff2de55b35': "equivalent: relaxed=None is falsy, the tightened LP that relaxed=False asks (the same memo key too)",
    '03efaecd14': "equivalent: relaxed=None is falsy, the tightened LP that relaxed=False asks",
    '012bffd9e6': "equivalent: this layout only gives the commands' offset lay.ou, which comes before the optional "
                  "command-acceleration block",
    '8a774d03ce': "equivalent: this layout only gives the commands' offset lay.ou, which comes before the optional "
                  "command-acceleration block",
    '8a9b400cdb': "equivalent: one more variable in the slice (p_0), but only u[:n1] and u[n1] are read",
    'c04cd519d0': "equivalent: the optimal command's first sample is always applied (first_applied = 0): were u_0 = 0, "
                  "the command shifted one sample earlier (LTI, from rest, the same limits, at rest by N - 1) would "
                  "settle at K - 1, below the optimum; so start=0 is the same count",
    '8c8712d20a': "equivalent: first_applied(None) is 0 (a 0-d NaN array has no applied sample), and the optimal "
                  "command's first applied sample is 0 (see c04cd519d0)",
    '62cfabb951': "equivalent: settling() gives time_s = index * dt from start = 0 (see c04cd519d0), so the two "
                  "conditions are true together",
    '0926005cf5': "equivalent: when n1 == N the full layout built anew is the short one (the same matrices), and "
                  "the memo keys on (N, n, terminal, accel, K, relaxed), not the object: the same LPs and count",
    '9f0aa51f1b': "killed now by tests/test_optimal_small.py::"
                  "test_an_lp_infeasible_with_the_objective_after_the_search_is_an_error (checked with the mutant "
                  "active: the message is matched)",
    '16daaaa33d': "killed now by tests/test_optimal_small.py::test_the_searchs_lp_counts_are_the_regression_values "
                  "(a guess at the short horizon's end, nmp4 at 2.7 ms, is a seed: 11 LPs, 12 without; checked with "
                  "the mutant active)",
    '71a80bf459': "equivalent in results: with k_kin = 1 the proposal is skipped and the search finds the same K from "
                  "k_kin (the answer never depends on the proposal); the LP count is the same in the K = 1 case "
                  "tested (11: tests/regression_values.py::LP_SEARCH_COUNTS)",
    'b6701431a1': "equivalent in results: with k_kin = 1 the proposal is skipped and the search finds the same K from "
                  "k_kin (the answer never depends on the proposal); the LP count is the same in the K = 1 case "
                  "tested (11: tests/regression_values.py::LP_SEARCH_COUNTS)",
    # ffcore/optimal.py (full run of 18 Dec 2026)
    '652a9342f7': "killed now by tests/test_optimal_small.py::test_the_braking_estimate_is_the_continuous_band_time "
                  "(compared in samples: 1 / w more without a cruise; in seconds it hid under pytest.approx's 1e-12 "
                  "absolute tolerance)",
    '66f4fd389d': "killed now by tests/test_optimal_small.py::"
                  "test_without_polish_an_lp_infeasible_when_solved_again_is_an_error (the message is matched)",
    '3500463589': "equivalent: relaxed=None is falsy, the tightened LP that relaxed=False asks",
    '4bf408b3d0': "equivalent: relaxed=None is falsy, the tightened LP that relaxed=False asks",
    'ad5eebf28a': "equivalent: this layout only gives the commands' offset lay.ou (= nx n), which comes before the "
                  "optional command-acceleration block",
    'b71358b68d': "equivalent: this layout only gives the commands' offset lay.ou (= nx n), which comes before the "
                  "optional command-acceleration block",
    'b5debb7024': "killed now by tests/test_optimal_small.py::test_the_searchs_lp_counts_are_the_regression_values "
                  "(the velocity-bound move of 0.98 mm: 16 LPs, 15 with the bracket's end one sample lower; its K_kin "
                  "= 11 is below either end, so the bound is the same)",
    '33fb8f1233': "equivalent in results: K_up + 1 is feasible like K_up (the sampled trapezoid settles by K_up, "
                  "feasibility is monotone in K); the galloping from the braking estimate never reaches the bracket's "
                  "end in any case tried (33 cases; in the slowest, the estimate is 20 samples and K_up 42), so the "
                  "LP count is the same",
    'd61a29a7aa': "equivalent: terminal=None is falsy, the layout without the terminal condition",
    '2441b7d559': "equivalent in every case tried (33, accelerations down to 5 m/s^2, where braking in the band takes "
                  "40 samples): the kinematic optimum enters the band at the speed that stops within it and is at "
                  "rest by the sampled trapezoid's end K_up, so the samples past K_up + 1 add no binding band row; "
                  "a horizon of K_up + 1 instead of K_up + 1 ms gives the same K_kin",
    '6f56c58d51': "equivalent in every case tried (33, see 2441b7d559): the kinematic optimum is at rest by K_up, "
                  "1 ms before this layout's end, so the rest condition at its end does not bind",
    '1690aab8a1': "equivalent in results: K_up is feasible (the sampled trapezoid), so HiGHS asked there gives the "
                  "verdict hi_feasible assumes; the galloping from the braking estimate never reaches K_up in any "
                  "case tried (see 33fb8f1233), so the LP count is the same",
    '9dfce7a530': "equivalent in results: see 1690aab8a1 (hi_feasible left at its default False)",
    '2eaf869496': "equivalent in results: see 1690aab8a1 (hi_feasible=False)",
    '104d38fb86': "killed now by tests/test_optimal_small.py::test_the_kinematic_bound_on_the_velocity_limit_exactly "
                  "(relaxed=None is the tightened LP: K_kin 12 on the boundary where the closed form and the dense "
                  "oracle give 11)",
    'f86af6594c': "killed now by tests/test_optimal_small.py::test_the_kinematic_bound_on_the_velocity_limit_exactly "
                  "(K_kin 12 on the boundary where the closed form and the dense oracle give 11)",
    '700b14c422': "equivalent: the kinematic flag only labels the Certificate, and the kinematic bound's certificates "
                  "never leave the search (the memo keys on the layout's shape: a plant-less layout without the "
                  "terminal condition is asked nowhere else)",
    'e97c4e2fff': "equivalent: see 700b14c422 (kinematic left at its default False)",
    '8b8c163b0a': "equivalent: see 700b14c422 (kinematic=False)",
    '1834eb129a': "killed now by tests/test_optimal_small.py::test_the_searchs_lp_counts_are_the_regression_values "
                  "(the proposal LP without the d2u rows is a relaxation: the same K, but nmp4 with d2u_max = 5e3 at "
                  "4 ms takes 16 LPs instead of 14, creep with d2u_max = 2e3 24 instead of 25)",
    '6df6654c3a': "killed now by tests/test_optimal_small.py::test_the_searchs_lp_counts_are_the_regression_values "
                  "(see 1834eb129a)",
    '094c87e4a3': "equivalent: with no certificate _command certifies K - 1 again, and _certify's first LP is this "
                  "one (the same layout, K - 1, relaxed): the memo returns the same verdict, no LP solved",
    'e5df79bcc0': "killed now by tests/test_optimal_small.py::test_the_searchs_lp_counts_are_the_regression_values "
                  "(creep_fast with guess_s = 2.5 ms, where the proposal fails and the short horizon is searched: 18 "
                  "LPs with the guess, 22 without)",
    '710e3ec36f': "equivalent: feasible=None is falsy, and only its truth is read (SettlingSearch.result builds "
                  "feasible=False itself)",
    '307ba55962': "equivalent in every case tried (4 with d2u_max binding): the certificate LP without the d2u rows "
                  "is a relaxation of the one with them, so its 'infeasible' is a stronger, still true, certificate; "
                  "the two differ only where the d2u rows alone make K - 1 infeasible on the search horizon, and "
                  "then the search goes on to the full horizon and finds the same K",
    '3e5c8f0430': "equivalent in every case tried: see 307ba55962 (accel left at its default False)",
    '290c28825d': "equivalent: settling()'s start defaults to 0, the optimal command's first applied sample "
                  "(see c04cd519d0)",
    'd88edf84c0': "equivalent: first_applied(None) is 0, the optimal command's first applied sample (see 8c8712d20a)",
    '50a98af519': "equivalent: settling() gives time_s = index * dt from start = 0 (see c04cd519d0), so the two "
                  "conditions are true together",
    '33cf142c87': "equivalent: with hi - lo = 2 the galloping step asks max(hi - step, lo + 1) = lo + 1 (step >= 1), "
                  "the bisection's midpoint: the same call and the same (lo, hi) after it",
    '0116076219': "killed now by tests/test_optimal_small.py::test_the_searchs_lp_counts_are_the_regression_values "
                  "(see e5df79bcc0: the guess dropped from the short horizon's search)",
    'd80d8978de': "not killed, equivalent in every case tried: for K = 1 from the short horizon it skips certifying "
                  "K - 1 = 0 there, which _command then does with the same LPs (_certify); it would differ only if "
                  "K = 0 were infeasible on the short horizon and feasible on the full one (a feedthrough model "
                  "whose slow mode cannot come to rest within the short one), a case not constructed",
    '3e33bcb618': "equivalent: feasible=None is falsy, and only its truth is read (see 710e3ec36f)",
    '07eb9aab26': "equivalent: with no certificate _command certifies K - 1 with _certify on the same horizons "
                  "(n1 = N_used, N), whose verdicts the memo returns: the same certificate, no LP solved",
    '588f2ef7ff': "equivalent here: the default HiGHS time limit per LP, 120 or 121 s; no LP of the tests (nor of the "
                  "paper's model: about 1 s per 1000 samples) comes near it",
    '3cbc142d98': "killed now by tests/test_optimal_small.py::test_the_search_alone_verifies_to_minimum_settling (an "
                  "infeasible search's certificate, the verdict on K = N, is kept)",
    '79f4f467d1': "equivalent: a guess equal to k_min is refused as a seed, and the default seed is lo + 1 = k_min: "
                  "the same first LP",
    '2e006da647': "equivalent: with n1 == N the short search is the full one; the mutant certifies K in the search "
                  "instead of in _command, the same LPs (memoised), the same certificate and count",
    # ffcore/discretize.py (run of 18 Dec 2026, quiet: no timeouts)
    'f37b296002': "equivalent: Ad is square (n x n)",
    'a2f18e0930': "equivalent: with n = 0 numpy solves the 0 x 0 system to an empty vector, whose product with the "
                  "empty Cd is 0.0: Dd either way (tests/test_static_delay.py runs the static gains)",
    '3826731bea': "differs only for a delay exactly 1e-6 of a sample off a whole number, the tolerance's edge (left as "
                  "the boundary convention)",
    '03deb37fdd': "killed now by tests/test_static_delay.py::test_static_gain_with_delay_is_k_z_to_the_minus_m (the "
                  "documented complex dtype of an empty zeros array)",
    '66aebd5e1b': "killed now by tests/test_static_delay.py::test_static_gain_with_delay_is_k_z_to_the_minus_m (see "
                  "03deb37fdd)",
    '63a49e725c': "equivalent: the delay's poles at 0 are concatenated with exp(p dt), which is complex (the "
                  "continuous poles are complex even when empty), so the result is complex either way",
    '625b10de61': "equivalent: see 63a49e725c",
    '5da5d3608c': "killed now by tests/test_discretize.py::test_zoh_refuses_a_zero_at_the_origin_naming_it",
    '90b721a4b8': "killed now by tests/test_discretize.py::test_zoh_keeps_the_continuous_model_it_came_from",
    'f1a6ded9e1': "killed now by tests/test_discretize.py::test_zoh_keeps_the_continuous_model_it_came_from",
    'ec28d7aba1': "equivalent: the cache's key in the instance dict (None instead of '_hinf_norms'); nothing else "
                  "reads it",
    '1deecadb80': "equivalent in value: the gain of G(e^{j 2 pi f dt}) is periodic in f with period 1/dt and even, so a grid "
                  "on [0, 1.5/dt] samples the same curve, 3 times coarser, and the peak is set by the points at "
                  "the poles' frequencies that both grids hold (Table I's peak still within 1e-7 of scipy's in "
                  "test_peak_gain_against_scipy)",
    'e38265013a': "equivalent: u is read sample by sample into float products (Dd * uk, Bd * uk)",
    '2856d44235': "equivalent: see e38265013a",
    # ffcore/discretize.py (run of 17 Dec 2026)
    '8171444c63': 'equivalent: Ad is square (n x n)',
    '6624059b03': 'equivalent: _delayed runs only for m >= 1 delay samples, and C[n + m - 1] is then one of the appended zeros',
    '0b02596019': 'killed now by tests/test_discretize.py::test_zoh_refuses_a_bad_sample_rate_naming_it',
    'f1a378cf8b': 'equivalent: the frequencies are multiplied by floats next; an int array becomes float there',
    'abb06409f3': 'equivalent: the frequencies are multiplied by floats next; an int array becomes float there',
    '622c5a2e8b': 'equivalent: the product over an empty axis is 1, what ones_like gives',
    '0cad51689e': 'equivalent: a model without zeros then has the scalar numerator 1, which broadcasts as ones_like(z) does',
    'a8f1429373': 'equivalent: the default grid one point denser (20001; the def line is not shown in the diff)',
    '5fd82c6fc2': "killed now by tests/test_discretize.py::test_peak_gain_against_scipy (Table I's peak 9.9 % off)",
    '06503ba575': "killed now by tests/test_discretize.py::test_peak_gain_against_scipy (Table I's peak 2.1 % off)",
    'c48f8e7e9a': "killed now by tests/test_discretize.py::test_peak_gain_against_scipy (Table I's peak 3.9 % off)",
    '472c44312e': "killed now by tests/test_discretize.py::test_peak_gain_against_scipy (Table I's peak 6.5e-7 off, the test allows 1e-7)",
    'b71ae9fdad': "killed now by tests/test_discretize.py::test_peak_gain_against_scipy (Table I's peak 9.9 % off)",
    '0733b70136': "killed now by tests/test_discretize.py::test_peak_gain_against_scipy (the 0.05 %-damped mode's peak 1.9 % off)",
    '8abc5b52ff': 'killed now by tests/test_discretize.py::test_state_space_recursion_from_an_initial_state',
    'abcfa3c1d5': 'equivalent: x0 is converted by the matrix products that follow (a float x0 unchanged)',
    'a72c0d12e7': 'killed now by tests/test_discretize.py::test_state_space_recursion_from_an_initial_state',
    '493cdaf33a': 'equivalent: x0 is converted by the matrix products that follow (a float x0 unchanged)',
    '9cc4f5b6cf': 'differs only for a zero exactly on |z| = radius, which no computed zero hits; left as the boundary convention',
}


# ----------------------------------------------------------------------------------------- the copy
def _copy_repository(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout.split(b"\0")
    for name in filter(None, (f.decode() for f in files)):
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    for name in subprocess.run(["git", "ls-files", "-m", "-o", "--exclude-standard"], cwd=ROOT, capture_output=True,
                               text=True, check=True).stdout.split():
        if (ROOT / name).is_file():                    # the working tree as it is (uncommitted edits too)
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)


def _config(target: Target) -> str:
    return "\n".join([
        "", "[tool.mutmut]",
        'source_paths = ["ffcore", "ffc"]',
        f'only_mutate = ["{target.path}"]',
        'also_copy = ["models", "tests", "build_fmus.py"]',
        "pytest_add_cli_args_test_selection = "
        + json.dumps([*target.tests, *(f"--deselect={t}" for t in target.deselect)]),
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q", "-x", "-o", "addopts="]',
        f"disable_mutation_types = {json.dumps(DISABLED)}",
        "timeout_multiplier = 5.0",
        # the CPU allowance per mutant is (its tests' time + this) * 5 * 2 s; mutmut's per-test times leave out the
        # session fixtures (compiling the test FMUs, the engine), which took killed mutants over a 1 s allowance
        "timeout_constant = 10.0",
        "",
    ])


def _env(work: Path, target: Target) -> dict:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg", "FFCORE_CACHE_DIR": str(work / "cache"),
           **{k: v.format(work=work) for k, v in target.env.items()}}   # "{work}": the working copy
    env.setdefault("FFC_SHARED", str(ROOT.parent / "shared") if (ROOT.parent / "shared").is_dir() else "/work/shared")
    env.pop("FFC_CI", None)
    return env


# ----------------------------------------------------------------------------------------- results
def _functions(mutated: Path) -> dict[str, str]:
    """Source of every function of mutmut's trampolined module, by name (methods too)."""
    text = mutated.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)   # sliced by line numbers: ast.get_source_segment rescans the whole
    return {node.name: "".join(lines[node.lineno - 1:node.end_lineno])   # text per call (minutes on 600 mutants)
            for node in ast.walk(ast.parse(text)) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))}


def _diff(functions: dict[str, str], name: str) -> list[str]:
    """The lines a mutant changes: its variant of the function against the original (what ``mutmut show``
    prints, without a process per mutant)."""
    fname = name.rsplit(".", 1)[-1]
    orig = functions.get(re.sub(r"__mutmut_\d+$", "__mutmut_orig", fname), "")
    mutant = functions.get(fname, "")
    strip = lambda src: [ln for ln in src.splitlines()[1:]]   # noqa: E731 - the def lines differ by name
    return [ln for ln in difflib.unified_diff(strip(orig), strip(mutant), lineterm="", n=0)
            if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]


def key_of(target: Target, name: str, diff: list[str]) -> str:
    """A key that survives renumbering: the module, the function and the changed lines."""
    function = re.sub(r"__mutmut_\d+$", "", name.rsplit(".", 1)[-1])
    text = target.path + "|" + function + "|" + "|".join(" ".join(ln.split()) for ln in diff)
    return hashlib.sha1(text.encode()).hexdigest()[:10]


STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests", 34: "skipped", 36: "timeout",
          -24: "timeout", 24: "timeout", 152: "timeout", 255: "timeout", -11: "segfault", -9: "segfault"}


@dataclass
class Outcome:
    target: Target
    counts: dict
    survivors: list             # (key, name, diff)
    seconds: float
    mutants: int
    note: str = ""              # how the figures were made, when not by one full run

    @property
    def caught(self) -> int:
        return sum(self.counts.get(s, 0) for s in ("killed", "timeout", "segfault"))

    @property
    def score(self) -> float:
        return self.caught / max(self.mutants - self.counts.get("skipped", 0), 1)


def run_python(target: Target, *, children: int, keep: bool, fmu_dir: Path | None,
               only: "Listed | None" = None) -> Outcome:
    """Mutate `target` and run its tests on every mutant (or, with `only`, on the mutants listed there)."""
    work = Path(tempfile.mkdtemp(prefix=f"ffc-mutation-{target.name}-"))
    try:
        _copy_repository(work)
        with open(work / "pyproject.toml", "a", encoding="utf-8") as fh:
            fh.write(_config(target))
        env = _env(work, target)
        if fmu_dir is not None:
            env["FFC_TEST_FMU_DIR"] = str(fmu_dir)
        t0 = time.monotonic()
        _mutmut(work, env, children, [f"*.{name}" for name in only.names] if only else [])
        meta = work / "mutants" / (target.path + ".meta")
        functions = _functions(work / "mutants" / target.path)
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        keys = {name: key_of(target, name, _diff(functions, name)) for name in codes}
        if only is None:
            return _outcome(target, codes, keys, functions, time.monotonic() - t0)
        wanted = {name for name, key in keys.items() if key in only.keys}
        missing = sorted(wanted - {n for n in codes if codes[n] is not None and n.rsplit(".", 1)[-1] in only.names})
        if missing:                                   # renumbered since the listing: run them by their new names
            _mutmut(work, env, children, missing)
            codes = json.loads(meta.read_text())["exit_code_by_key"]
        return _rerun_outcome(target, only, {n: codes[n] for n in wanted}, keys, functions,
                              time.monotonic() - t0)
    finally:
        if not keep:
            shutil.rmtree(work, ignore_errors=True)
        else:
            print(f"  kept {work}", flush=True)


def _mutmut(work: Path, env: dict, children: int, names: list[str]) -> None:
    with open(work / "mutmut.log", "a") as log:
        r = subprocess.run(["nice", "-n", "10", "mutmut", "run", "--max-children", str(children), *names], cwd=work,
                           env=env, stdout=log, stderr=subprocess.STDOUT)
    if r.returncode != 0 or not any((work / "mutants").rglob("*.meta")):
        tail = (work / "mutmut.log").read_text(errors="replace")[-3000:]
        raise SystemExit(f"mutmut failed in {work} (exit {r.returncode}); kept {work}\n{tail}")


def _status(code) -> str:
    return STATUS.get(code, "not checked" if code is None else "suspicious")


def _tally(counts: dict, codes: dict, keys: dict, functions: dict) -> list:
    """Add `codes` (mutant -> exit code) to `counts` by status; the mutants not caught, as (key, name, diff, status)."""
    survivors = []
    for name, code in sorted(codes.items(), key=lambda kv: _natural(kv[0])):
        status = _status(code)
        counts[status] = counts.get(status, 0) + 1
        if status in ("survived", "no tests", "suspicious", "not checked"):
            survivors.append((keys[name], name, _diff(functions, name), status))
    return survivors


def _outcome(target: Target, codes: dict, keys: dict, functions: dict, seconds: float) -> Outcome:
    counts: dict[str, int] = {}
    survivors = _tally(counts, codes, keys, functions)
    return Outcome(target, counts, survivors, seconds, len(codes))


@dataclass(frozen=True)
class Listed:
    """A module's section of docs/mutation.md: its counts and the mutants it lists (not caught)."""

    counts: dict
    mutants: int
    keys: frozenset
    names: tuple
    run: str                    # when and how the counts were measured ("28.3 min at load 8.9 ...")


COUNTS = re.compile(r"caught: (\d+) mutants, (\d+) killed, (\d+) timed out, (\d+) survived, (\d+) not covered"
                    r"(?:, (\d+) suspicious)?; (.*?)\.?$", re.M)


def listed(name: str) -> Listed:
    """What docs/mutation.md says of module `name` (for --survivors)."""
    text = DOC.read_text(encoding="utf-8") if DOC.exists() else ""
    m = re.search(f"<!-- mutation:{re.escape(name)} -->(.*?)<!-- /mutation:{re.escape(name)} -->", text, re.S)
    c = COUNTS.search(m.group(1)) if m else None
    if c is None:
        raise SystemExit(f"docs/mutation.md has no full run of {name!r} to take the survivors from; run it whole first")
    rows = re.findall(r"^\| `([0-9a-f]{10})` \| ([^|]+?) \|", m.group(1), re.M)
    counts = dict(zip(("killed", "timeout", "survived", "no tests", "suspicious"),
                      (int(c.group(i) or 0) for i in (2, 3, 4, 5, 6))))
    return Listed(counts, int(c.group(1)), frozenset(k for k, _ in rows), tuple(n for _, n in rows), c.group(7))


def _rerun_outcome(target: Target, only: Listed, codes: dict, keys: dict, functions: dict,
                   seconds: float) -> Outcome:
    """The earlier run's counts with its listed mutants replaced by their new results."""
    counts = dict(only.counts)
    for status in ("survived", "no tests", "suspicious"):
        counts[status] = 0                              # every one of them was listed, and is run again
    survivors = _tally(counts, codes, keys, functions)
    gone = len(only.keys - set(keys.values()))          # listed mutants the edited module no longer has
    caught = sum(1 for c in codes.values() if _status(c) in ("killed", "timeout", "segfault"))
    note = (f"{only.run}; its {len(only.keys)} listed mutants run again on {time.strftime('%d %b %Y')}: {caught} "
            f"caught now" + (f", {gone} no longer in the module" if gone else "")
            + f" ({seconds / 60:.1f} min at load {_load()})")
    return Outcome(target, counts, survivors, seconds, only.mutants - gone, note=note)


def _natural(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


# ----------------------------------------------------------------------------------------- the C engine
C_SWAPS = [(" + ", " - "), (" - ", " + "), (" * ", " / "), (" / ", " * "), (" < ", " <= "), (" <= ", " < "),
           (" > ", " >= "), (" >= ", " > "), (" == ", " != "), (" != ", " == "), (" && ", " || "), (" || ", " && "),
           ("++", "--"), ("0.0", "1.0"), ("1.0", "0.0"), ("0.5", "1.0"), ("break;", ";")]


def c_mutants(source: str) -> list[tuple[int, str, str, str]]:
    """(line number, original line, mutated line, what) for every operator site of the C code lines."""
    out, in_comment = [], False
    for i, line in enumerate(source.splitlines()):
        code = line.strip()
        if in_comment or code.startswith("/*"):
            in_comment = "*/" not in code
            continue
        if not code or code.startswith(("#", "//", "*")):
            continue
        body = line.split("//")[0].split("/*")[0]
        for old, new in C_SWAPS:
            start = 0
            while (j := body.find(old, start)) >= 0:
                if old == " - " and body[:j].rstrip().endswith(("(", "=", ",", "return")):
                    start = j + 1
                    continue
                mutated = line[:j] + new + line[j + len(old):]
                out.append((i, line, mutated, f"{old.strip()} -> {new.strip() or '(none)'}"))
                start = j + len(old)
    return out


def _c_tests(tests: tuple[str, ...], deselect: tuple[str, ...]) -> list[str]:
    return [*tests, *(f"--deselect={t}" for t in deselect)]


def _cpu_limit(seconds: int):
    """preexec_fn: a mutant's pytest may use `seconds` of CPU (a looping mutant is a timeout, on any load)."""
    def limit():
        import resource
        resource.setrlimit(resource.RLIMIT_CPU, (seconds, seconds + 5))
        os.nice(19 - os.nice(0))                      # nice 19 whatever the script's own niceness
    return limit


_FAILED = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.M)


def _run_c_mutant(base: Path, source_lines: list[str], mutant: tuple[int, str, str, str], base_env: dict,
                  keep: bool, stage: int) -> dict:
    """Compile and test one C mutant in its own copy of the repository with the tests of `stage` (1:
    C_TARGET.tests, 2: C_SECOND); its status and the test that caught it."""
    i, old, new, what = mutant
    work = Path(tempfile.mkdtemp(prefix="ffc-mutation-c-mutant-"))
    t0 = time.monotonic()
    try:
        shutil.copytree(base, work, dirs_exist_ok=True)
        mutated = source_lines.copy()
        mutated[i] = new + ("\n" if source_lines[i].endswith("\n") else "")
        (work / C_TARGET.path).write_text("".join(mutated), encoding="utf-8")
        env = {**base_env, "FFCORE_CACHE_DIR": str(work / "cache"), "PYTHONPATH": str(work)}
        tests = C_TARGET.tests if stage == 1 else _c_tests(C_SECOND, C_SECOND_DESELECT)
        try:
            r = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
                                *tests], cwd=work, env=env, capture_output=True, text=True, timeout=C_WALL_LIMIT_S,
                               preexec_fn=_cpu_limit(C_CPU_LIMIT_S))
            if r.returncode == 0:
                status, by = "survived", ""
            elif r.returncode in (-24, -9):            # SIGXCPU, or SIGKILL past the hard limit: a loop
                status, by = "timeout", f"stage {stage}: CPU limit (signal {-r.returncode})"
            elif r.returncode < 0:                     # a crash (SIGSEGV...) fails the tests as any error does
                status, by = "killed", f"stage {stage}: crashed (signal {-r.returncode})"
            else:
                failed = _FAILED.findall(r.stdout)
                status, by = "killed", failed[0] if failed else f"stage {stage}: exit {r.returncode}"
        except subprocess.TimeoutExpired:
            status, by = "timeout", f"stage {stage}: wall {C_WALL_LIMIT_S} s"
        diff = [f"-{old.rstrip()}", f"+{new.rstrip()}"]
        return {"key": key_of(C_TARGET, f"line_{i + 1}", diff), "line": i + 1, "what": what, "diff": diff,
                "status": status, "by": by, "stage": stage, "seconds": round(time.monotonic() - t0, 1)}
    finally:
        if not keep:
            shutil.rmtree(work, ignore_errors=True)


def _final(row: dict | None) -> bool:
    """A mutant's result is final when a stage caught it or it survived both."""
    return row is not None and (row["status"] != "survived" or row["stage"] == 2)


def run_c(*, keep: bool, limit: int | None = None, children: int = 1, log: Path | None = None,
          only: "Listed | None" = None) -> Outcome:
    """Compile and test every C mutant (or, with `only`, those docs/mutation.md lists), `children` at a time:
    first every mutant with test_engine.py's selection, then the survivors with the second stage.

    Each result is appended to `log` (JSON lines) as it comes; a run given the log of an interrupted one takes
    the results already there (same key) instead of running those stages again."""
    source = (ROOT / C_TARGET.path).read_text(encoding="utf-8")
    lines = source.splitlines(keepends=True)
    mutants = c_mutants(source)[:limit]
    keyed = [(key_of(C_TARGET, f"line_{i + 1}", [f"-{old.rstrip()}", f"+{new.rstrip()}"]), m)
             for m in mutants for i, old, new, _ in [m]]
    if only is not None:
        keyed = [(k, m) for k, m in keyed if k in only.keys]
    done: dict[str, dict] = {}
    if log is not None and log.exists():
        for row in map(json.loads, filter(str.strip, log.read_text().splitlines())):
            done[row["key"]] = row                      # the later stage's row replaces the earlier one's
    base = Path(tempfile.mkdtemp(prefix="ffc-mutation-c-"))
    t0 = time.monotonic()
    try:
        _copy_repository(base)
        base_env = _env(base, C_TARGET)
        base_env["FFCORE_ENGINE"] = "c"
        todo = [(k, m) for k, m in keyed if not _final(done.get(k))]
        print(f"  {len(keyed)} C mutants, {len(keyed) - len(todo)} done already in the log, {children} worker(s)",
              flush=True)
        if todo:                                       # the unmutated file must pass every stage, or nothing counts
            for stage in (1, 2):
                clean = _run_c_mutant(base, lines, (0, lines[0], lines[0].rstrip("\n"), "none"), base_env, keep,
                                      stage)
                if clean["status"] != "survived":
                    raise SystemExit(f"the unmutated engine fails its tests ({clean['status']}: {clean['by']}); "
                                     "no mutant run")
                print(f"  unmutated: stage {stage} passes ({clean['seconds']:.0f} s, load {_load()})", flush=True)
        from concurrent.futures import ThreadPoolExecutor, as_completed
        for stage in (1, 2):
            batch = [(k, m) for k, m in keyed
                     if (stage == 1 and k not in done) or (stage == 2 and not _final(done.get(k)))]
            random.Random(stage).shuffle(batch)        # an interrupted run has run a random sample of the file
            print(f"  stage {stage}: {len(batch)} mutants", flush=True)
            pool = ThreadPoolExecutor(max_workers=children)
            try:                                       # interrupted: the mutants not started yet are dropped
                futures = [pool.submit(_run_c_mutant, base, lines, m, base_env, keep, stage) for _, m in batch]
                for n, fut in enumerate(as_completed(futures)):
                    row = fut.result()
                    done[row["key"]] = row
                    if log is not None:
                        with open(log, "a", encoding="utf-8") as fh:
                            fh.write(json.dumps(row) + "\n")
                    print(f"  stage {stage} {n + 1}/{len(batch)} line {row['line']} {row['what']}: {row['status']} "
                          f"{row['by']} ({row['seconds']:.0f} s, load {_load()})", flush=True)
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
    finally:
        if not keep:
            shutil.rmtree(base, ignore_errors=True)
    return _c_outcome([done[k] for k, _ in keyed], {k for k, _ in keyed}, only, time.monotonic() - t0, children)


def report_c(log: Path) -> Outcome:
    """The C run as far as `log` has it (an unfinished run): the counts of the mutants run, the survivors of the
    first stage that the second has not run yet marked as such; nothing is counted for a mutant not run."""
    source = (ROOT / C_TARGET.path).read_text(encoding="utf-8")
    keys = {key_of(C_TARGET, f"line_{i + 1}", [f"-{old.rstrip()}", f"+{new.rstrip()}"])
            for i, old, new, _ in c_mutants(source)}
    done: dict[str, dict] = {}
    for row in map(json.loads, filter(str.strip, log.read_text().splitlines())):
        if row["key"] in keys:
            done[row["key"]] = row
    rows = list(done.values())
    o = _c_outcome(rows, keys, None, sum(r["seconds"] for r in rows), 0)
    first_only = sum(1 for r in rows if not _final(r))
    note = (f"not finished: {len(rows)} of the {len(keys)} mutants run (stopped on {time.strftime('%d %b %Y')}), "
            f"{first_only} survivors of the first stage not yet through the second; the score is of the mutants run")
    return Outcome(C_TARGET, o.counts, o.survivors, o.seconds, o.mutants, note=note)


def _c_outcome(rows: list[dict], keys: set, only: "Listed | None", seconds: float, children: int) -> Outcome:
    """The C run's counts and survivors (with `only`, the earlier run's counts with its listed mutants' new results)."""
    rows = sorted(rows, key=lambda r: (r["line"], r["what"]))
    counts: dict[str, int] = {}
    survivors = []
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
        if r["status"] == "survived":
            survivors.append((r["key"], f"line {r['line']} ({r['what']})", r["diff"],
                              "survived" if _final(r) else "survived the first stage; the second not run yet"))
    if only is None:
        return Outcome(C_TARGET, counts, survivors, seconds, len(rows))
    merged = dict(only.counts)
    merged["survived"] = 0
    for status, k in counts.items():
        merged[status] = merged.get(status, 0) + k
    gone = len(only.keys - keys)
    caught = sum(1 for r in rows if r["status"] in ("killed", "timeout"))
    note = (f"{only.run}; its {len(only.keys)} listed mutants run again on {time.strftime('%d %b %Y')}: {caught} "
            f"caught now" + (f", {gone} no longer in the file" if gone else "")
            + f" ({seconds / 60:.1f} min at load {_load()}, {children} worker(s))")
    return Outcome(C_TARGET, merged, survivors, seconds, only.mutants - gone, note=note)


# ----------------------------------------------------------------------------------------- the report
def section(o: Outcome, load: str, workers: int = 1) -> str:
    c = o.counts
    lines = [f"### {o.target.path}", "",
             f"<!-- score {o.target.name} {o.caught} {o.mutants} -->",
             f"**{100 * o.score:.1f} %** caught: {o.mutants} mutants, {c.get('killed', 0)} killed, "
             f"{c.get('timeout', 0)} timed out, {c.get('survived', 0)} survived, {c.get('no tests', 0)} not covered"
             + (f", {c.get('suspicious', 0)} suspicious" if c.get("suspicious") else "")
             + (f"; {o.note}." if o.note else f"; {o.seconds / 60:.1f} min at load {load} (nice -n {19 if o.target is C_TARGET else 10}, "
                                               f"{'one worker' if workers == 1 else f'{workers} workers'})."),
             "",
             "Tests: " + (", ".join(f"`{t}`" for t in o.target.tests) if o.target is not C_TARGET else
                          f"the {len(o.target.tests)} tests of `tests/test_engine.py` listed in C_TARGET "
                          "(benchmarks/mutation.py)") + (f" ({o.target.why_tests})" if o.target.why_tests else "") + ".",
             ""]
    if o.survivors:
        lines += ["| key | mutant | change | why it survives |", "|---|---|---|---|"]
        for key, name, diff, status in o.survivors:
            change = " / ".join(d.replace("|", "\\|").strip() for d in diff)[:300]
            why = NOTES.get(key, "**not yet explained**" if status == "survived" else f"**{status}**").replace("|", "\\|")
            shown = name if o.target is C_TARGET else name.rsplit(".", 1)[-1]
            lines.append(f"| `{key}` | {shown} | `{change}` | {why} |")
    else:
        lines.append("Every mutant was caught.")
    return "\n".join(lines) + "\n"


def update_doc(name: str, markdown: str) -> None:
    text = DOC.read_text() if DOC.exists() else _header()
    begin, end = f"<!-- mutation:{name} -->", f"<!-- /mutation:{name} -->"
    block = f"{begin}\n{markdown.rstrip()}\n{end}"
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.S)
    text = pattern.sub(lambda _m: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    rows = ["| module | mutants | caught | score |", "|---|---|---|---|"]
    for m in re.finditer(r"<!-- score (\S+) (\d+) (\d+) -->", text):
        caught, total = int(m.group(2)), int(m.group(3))
        rows.append(f"| {m.group(1)} | {total} | {caught} | {100 * caught / max(total, 1):.1f} % |")
    text = re.sub(r"<!-- summary -->.*?<!-- /summary -->", lambda _m: "<!-- summary -->\n" + "\n".join(rows)
                  + "\n<!-- /summary -->", text, flags=re.S)
    DOC.write_text(text)


def _header() -> str:
    return ("# Mutation testing\n\nWritten by `benchmarks/mutation.py` (mutmut 3 for the Python modules, its own "
            "operator mutants for the C engine); each module's section is replaced when the script runs it. "
            "Target: at least 90 % of the mutants caught in each module, every survivor explained.\n\n"
            "<!-- summary -->\n<!-- /summary -->\n")


def _load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def _fmu_dir() -> Path:
    """The FMUs the master's tests use, built once (the tests' own fixture would build them per mutant)."""
    out = Path(tempfile.mkdtemp(prefix="ffc-mutation-fmus-"))
    code = ("import sys; sys.path.insert(0, 'tests'); from pathlib import Path; import conftest; "
            f"conftest.build_test_fmus(Path({str(out)!r})); "
            f"conftest.native_available() and conftest.build_kestrel_fmus(Path({str(out)!r}))")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, env=_env(out, TARGETS[0]))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("modules", nargs="*", help="names of TARGETS (default: all), or plant_engine.c")
    ap.add_argument("--children", type=int, default=1, help="mutmut workers (default 1: the cores are shared)")
    ap.add_argument("--keep", action="store_true", help="keep the working copies (for mutmut browse)")
    ap.add_argument("--list", action="store_true", help="list the targets and exit")
    ap.add_argument("--c-limit", type=int, default=None, help="only the first N C mutants (a quick look)")
    ap.add_argument("--c-report", type=Path, default=None, metavar="LOG",
                    help="write the C section from an unfinished run's log (the mutants run only) and exit")
    ap.add_argument("--c-log", type=Path, default=None,
                    help="JSON lines of the C mutants' results, appended as they come; a run given the log of an "
                         "interrupted one keeps the results there and runs the rest")
    ap.add_argument("--survivors", action="store_true",
                    help="run again only the mutants docs/mutation.md lists for each module")
    args = ap.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))   # kill PID: the working copies are removed
    by_name = {t.name: t for t in TARGETS}
    if args.list:
        for t in [*TARGETS, C_TARGET]:
            print(f"{t.name:15s} {t.path:28s} {' '.join(t.tests)}")
        return 0
    if args.c_report is not None:
        o = report_c(args.c_report)
        update_doc(C_TARGET.name, section(o, _load(), args.children))
        print(f"{C_TARGET.name}: {100 * o.score:.1f} % of the {o.mutants} run caught; docs/mutation.md updated")
        return 0
    names = args.modules or [*by_name, C_TARGET.name]
    unknown = [n for n in names if n not in by_name and n != C_TARGET.name]
    if unknown:
        ap.error(f"unknown module(s) {unknown}; expected some of {[*by_name, C_TARGET.name]}")
    fmu_dir = None
    try:
        for name in names:
            load = _load()
            print(f"{name}: mutating (load {load}) ...", flush=True)
            if name == C_TARGET.name:
                o = run_c(keep=args.keep, limit=args.c_limit, children=args.children, log=args.c_log,
                          only=listed(name) if args.survivors else None)
            else:
                only = listed(name) if args.survivors else None
                if name == "master" and fmu_dir is None:
                    fmu_dir = _fmu_dir()
                o = run_python(by_name[name], children=args.children, keep=args.keep, fmu_dir=fmu_dir, only=only)
            update_doc(name, section(o, load, args.children))
            print(f"{name}: {100 * o.score:.1f} % of {o.mutants} caught, {len(o.survivors)} left "
                  f"({o.seconds / 60:.1f} min); docs/mutation.md updated", flush=True)
    finally:
        if fmu_dir is not None:
            shutil.rmtree(fmu_dir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
