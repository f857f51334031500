"""The ERA algorithm (ffcore.era): impulse responses, Hankel SVD, realization, inverse ZOH."""

import subprocess
import sys

import numpy as np
import pytest

from ffcore.era import ImpulseResponse, hankel_svd, impulse_from_frf, impulse_from_records, realize, suggest_order, to_continuous
from ffcore.errors import IdentificationError
from ffcore.excitation import multisine
from ffcore.frf import from_excitation
from ffcore.sysid import identify_impulse

from conftest import TABLE_I_DC, assert_poles_match_table_i, match_roots, table_i_roots

FS = 100e3


@pytest.fixture(scope="module")
def clean_frf(d100):
    exc = multisine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, period_samples=8192, n_periods=2)
    return from_excitation(exc, d100.simulate(exc.u))


def test_time_domain_route(d100):
    rng = np.random.default_rng(5)
    u = np.concatenate([rng.standard_normal(40000), np.zeros(5000)])  # random input, then at rest
    imp = impulse_from_records(u, d100.simulate(u), FS, n_markov=4000)
    np.testing.assert_allclose(imp.markov, d100.markov(4000), atol=1e-8 * np.max(np.abs(imp.markov)))
    res = identify_impulse(imp, order=10)
    assert_poles_match_table_i(res.model, 1e-6)
    _, zeros = table_i_roots()
    for ref, got in match_roots(res.model.zeros, zeros):
        assert abs(got - ref) / abs(ref) < 1e-4
    assert np.isnan(res.fit_error) and np.isnan(res.zero_confidence[0].match_fraction)


def test_realization_matches_python_control(clean_frf):
    control = pytest.importorskip("control")
    frf = clean_frf
    h = impulse_from_frf(frf).markov
    ours = realize(hankel_svd(h, rows=60, cols=60, sample_rate_hz=FS), 10)
    ref, S = control.eigensys_realization(h[:130], 10, m=60, n=60, dt=True)
    np.testing.assert_allclose(np.sort_complex(ours.poles), np.sort_complex(np.linalg.eigvals(ref.A)), rtol=1e-8)
    np.testing.assert_allclose(hankel_svd(h, rows=60, cols=60, sample_rate_hz=FS).singular_values, S, rtol=1e-10)
    n = 50
    mk = [float(ref.D[0, 0])] + [float((ref.C @ np.linalg.matrix_power(ref.A, k - 1) @ ref.B)[0, 0]) for k in range(1, n)]
    np.testing.assert_allclose(ours.markov(n), mk, atol=1e-12)
    # the trap in docs/design/identification.md: dt=<float> scales B by dt but not D, so the DC gain is off by dt
    wrong, _ = control.eigensys_realization(h[:130], 10, m=60, n=60, dt=1 / FS)
    dc_wrong = float((wrong.C @ np.linalg.solve(np.eye(10) - wrong.A, wrong.B) + wrong.D)[0, 0])
    assert dc_wrong == pytest.approx(TABLE_I_DC / FS, rel=1e-4)
    assert to_continuous(ours).dc_gain == pytest.approx(TABLE_I_DC, rel=1e-6)


def test_suggest_order():
    assert suggest_order([1.0, 0.5, 0.4, 1e-9, 1e-10], max_order=4) == 3
    assert suggest_order([1.0, 0.5, 0.0, 0.0]) == 2


def test_too_few_samples_for_the_order():
    imp = ImpulseResponse(markov=np.ones(15), sample_rate_hz=FS, source="records", dc_extrapolated=False,
                          tail_ratio=1.0)
    with pytest.raises(IdentificationError, match=r"order 10 needs .* at least 21 impulse-response samples; got 15"):
        identify_impulse(imp, order=10)
    with pytest.raises(IdentificationError, match=r"needs 101 impulse-response samples h\[0..100\], got 15"):
        hankel_svd(np.ones(15), rows=50, cols=50, sample_rate_hz=FS)
    with pytest.raises(IdentificationError, match="n_markov = 4000 needs at least 8000"):
        impulse_from_records(np.ones(5000), np.ones(5000), FS, n_markov=4000)


def test_nan_in_data_is_named():
    h = np.ones(200)
    h[17] = np.nan
    with pytest.raises(IdentificationError, match="non-finite sample nan at index 17"):
        hankel_svd(h, rows=50, cols=50, sample_rate_hz=FS)
    u = np.ones(20000)
    u[42] = np.nan
    with pytest.raises(IdentificationError, match="u has a non-finite sample nan at index 42"):
        impulse_from_records(u, np.ones(20000), FS, n_markov=100)


def test_sysid_modules_stay_pure():
    code = ("import sys, ffcore.excitation, ffcore.frf, ffcore.era, ffcore.sysid; "
            "print(sorted(m for m in ('fmpy', 'pythonfmu', 'matplotlib', 'control') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
