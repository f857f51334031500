import numpy as np
import pytest

from ffcore import SimulationError, settling, tracking
from ffcore.metrics import first_applied, peak_rates, required_tail_samples


def test_settling_definition():
    y = np.array([0.0, 0.5, 0.98, 1.02, 0.995, 1.0005, 0.9999, 1.0])
    s = settling(y, 1.0, 0.01, 0.1)
    assert s.settled and s.index == 4 and s.time_s == pytest.approx(0.4)


def test_counted_from_the_first_applied_sample():
    # the record starts at rest; a command whose first two samples are zero starts at sample 2
    u = np.array([0.0, 0.0, 0.3, 0.7, 1.0, 1.0, 1.0, 1.0])
    y = np.array([0.0, 0.0, 0.0, 0.5, 0.98, 1.002, 0.999, 1.0])
    assert first_applied(u) == 2 and first_applied(np.zeros(4)) == 0
    s = settling(y, 1.0, 0.01, 0.1, start=first_applied(u))
    assert s.index == 5 and s.time_s == pytest.approx(0.3)
    # tiny round-off at the start is not applied (relative to the command's peak)
    assert first_applied(np.array([1e-20, 0.0, 1.0])) == 2
    with pytest.raises(SimulationError, match="start = 9 must be a sample"):
        settling(y, 1.0, 0.01, 0.1, start=9)


def test_not_settled_is_explicit():
    y = np.array([0.0, 0.5, 1.0, 1.0, 0.9])
    s = settling(y, 1.0, 0.01, 0.1)
    assert not s.settled and s.time_s is None and s.index is None
    assert s.final_error_m == pytest.approx(0.1)


def test_boundary_is_outside():
    # |y - y_d| < epsilon is strict: a sample exactly on the band edge is outside
    s = settling(np.array([0.0, 0.99, 1.0]), 1.0, 0.01, 1.0)
    assert s.index == 2


def test_horizon_check():
    r = 0.999
    need = required_tail_samples(r, 500e-6, 1e-6)
    assert need == int(np.ceil(np.log(500e-6 * 100 / 1e-6) / -np.log(r)))
    y = np.ones(50)
    assert not settling(y, 1.0, 0.1, 1.0, rest_index=0, slowest_pole_radius=r).horizon_ok
    with pytest.raises(SimulationError, match="not stable"):
        required_tail_samples(1.0, 1.0, 0.1)


def test_nan_is_an_error():
    with pytest.raises(SimulationError, match="non-finite value nan at sample 2"):
        settling(np.array([0.0, 1.0, np.nan]), 1.0, 0.1, 1.0)


def test_tracking_and_rates():
    t = tracking(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 1.0]))
    assert t.max_abs_error_m == 1.0 and t.rms_error_m == pytest.approx(np.sqrt(1 / 3))
    v, a = peak_rates(np.array([0.0, 1.0, 3.0, 3.0]), 1.0)
    assert v == 2.0 and a == 2.0
