"""ffcore.sampling: grid, Latin hypercube, case ids (robustness sweep issue, part 1)."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from ffcore.sampling import Interval, Levels, SamplingError, case_id, grid, latin_hypercube, levels


def test_grid_is_the_cartesian_product_last_parameter_fastest():
    pts = grid([Levels("a", (1.0, 2.0)), Levels("b", ("x", "y", "z"))])
    assert pts == [{"a": 1.0, "b": "x"}, {"a": 1.0, "b": "y"}, {"a": 1.0, "b": "z"},
                   {"a": 2.0, "b": "x"}, {"a": 2.0, "b": "y"}, {"a": 2.0, "b": "z"}]
    assert grid([]) == [{}]


def test_levels_include_both_ends_and_integers_do_not_repeat():
    assert levels("c", 0.0, 12.0, 4).values == (0.0, 4.0, 8.0, 12.0)
    assert levels("seed", 0, 9, 10, integer=True).values == tuple(range(10))
    with pytest.raises(SamplingError, match="repeat values"):
        levels("seed", 0, 3, 10, integer=True)


@pytest.mark.parametrize("args, message", [
    ((0.0, 1.0, 0), "gives an empty range"),
    ((2.0, 1.0, 3), "is empty; expected low < high"),
    ((1.0, 1.0, 3), "is empty; expected low < high"),
    ((0.0, 1.0, 1), "ambiguous"),
])
def test_empty_ranges_are_refused(args, message):
    with pytest.raises(SamplingError, match=message):
        levels("p", *args)


def test_bad_levels_and_intervals():
    with pytest.raises(SamplingError, match="empty list"):
        Levels("p", ())
    with pytest.raises(SamplingError, match="twice"):
        Levels("p", (1.0, 1.0))
    with pytest.raises(SamplingError, match="expected low < high"):
        Interval("p", 1.0, 1.0)
    with pytest.raises(SamplingError, match="swept twice"):
        grid([Levels("p", (1,)), Levels("p", (2,))])
    with pytest.raises(SamplingError, match="a grid needs levels"):
        grid([Interval("p", 0.0, 1.0)])


def test_latin_hypercube_hits_every_stratum_once_and_is_reproducible():
    n = 16
    dims = [Interval("a", -1.0, 3.0), Interval("b", 10.0, 20.0), Levels("c", ("u", "v", "w", "x"))]
    pts = latin_hypercube(dims, n, seed=7)
    for name, lo, hi in (("a", -1.0, 3.0), ("b", 10.0, 20.0)):
        x = np.array([p[name] for p in pts])
        assert np.all((x >= lo) & (x <= hi))
        # the defining property (McKay et al. 1979): one sample in each of the n equal strata
        assert sorted(np.floor((x - lo) / (hi - lo) * n).astype(int)) == list(range(n))
    # n = 16 samples over 4 levels: each level n / 4 times
    assert sorted(p["c"] for p in pts) == sorted(["u", "v", "w", "x"] * 4)
    assert latin_hypercube(dims, n, seed=7) == pts
    assert latin_hypercube(dims, n, seed=8) != pts


def test_latin_hypercube_integers_and_bad_requests():
    pts = latin_hypercube([Interval("seed", 0, 99, integer=True)], 10, seed=0)
    vals = [p["seed"] for p in pts]
    assert all(isinstance(v, int) and 0 <= v <= 99 for v in vals)
    assert sorted(v // 10 for v in vals) == list(range(10))
    with pytest.raises(SamplingError, match="samples = 0"):
        latin_hypercube([Interval("a", 0.0, 1.0)], 0, seed=0)
    with pytest.raises(SamplingError, match="at least one swept parameter"):
        latin_hypercube([], 3, seed=0)


def test_case_id_is_the_hash_of_canonical_json():
    # the canonical text written out by hand: sorted keys, no spaces, repr floats
    text = '{"settings":{"design":"aci","iterations":7},"values":{"coulomb_n":6.0,"noise_seed":3}}'
    expected = hashlib.sha256(text.encode()).hexdigest()[:16]
    assert case_id({"noise_seed": 3, "coulomb_n": 6.0}, {"iterations": 7, "design": "aci"}) == expected
    assert case_id({"coulomb_n": np.float64(6.0), "noise_seed": np.int64(3)},
                   {"design": "aci", "iterations": 7}) == expected
    assert case_id({"coulomb_n": 6.000000000000001, "noise_seed": 3}, {"design": "aci", "iterations": 7}) != expected
    with pytest.raises(SamplingError, match="non-finite"):
        case_id({"x": float("nan")}, {})


def test_sampling_is_pure():
    code = "import sys, ffcore.sampling; print(sorted(m for m in ('fmpy','pythonfmu','matplotlib','distributed') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
