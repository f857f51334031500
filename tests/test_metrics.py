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


# ------------------------------------------------------------------ every field, every branch (closed forms)
def test_every_field_of_every_settling_outcome():
    inside = settling(np.array([1.0, 1.0]), 1.0, 0.5, 0.25)
    assert (inside.time_s, inside.index, inside.settled, inside.horizon_ok, inside.final_error_m) == (0.0, 0, True,
                                                                                                        True, 0.0)
    late = settling(np.array([0.0, 1.0, 0.25]), 1.0, 0.5, 0.25)
    assert (late.time_s, late.index, late.settled, late.horizon_ok, late.final_error_m) == (None, None, False, True,
                                                                                              0.75)
    ok = settling(np.array([0.0, 0.25, 1.0, 1.25]), 1.0, 0.5, 0.25)
    assert (ok.time_s, ok.index, ok.settled, ok.horizon_ok, ok.final_error_m) == (0.5, 2, True, True, 0.25)


def test_the_band_edge_is_outside_exactly():
    # 0.75 and 1.25 are exactly epsilon = 0.25 from 1.0 in binary floating point: outside (|y - y_d| < epsilon)
    assert settling(np.array([0.75, 1.0]), 1.0, 0.25, 1.0).index == 1
    assert settling(np.array([1.25, 1.0]), 1.0, 0.25, 1.0).index == 1
    assert settling(np.array([np.nextafter(0.75, 1.0), 1.0]), 1.0, 0.25, 1.0).index == 0


@pytest.mark.parametrize("eps", [0.0, -1.0])
def test_epsilon_must_be_positive(eps):
    with pytest.raises(SimulationError, match=f"epsilon must be positive, got {eps!r}"):
        settling(np.ones(3), 1.0, eps, 1.0)


def test_horizon_is_judged_only_with_both_rest_and_radius():
    r = 0.5
    need = required_tail_samples(r, 1.0, 0.25)            # ceil(log(400) / log(2)) = 9
    assert need == 9
    y = np.ones(12)
    assert settling(y, 1.0, 0.25, 1.0, rest_index=3).horizon_ok           # no radius: nothing to judge
    assert settling(y, 1.0, 0.25, 1.0, slowest_pole_radius=r).horizon_ok  # no rest index: nothing to judge
    assert settling(y, 1.0, 0.25, 1.0, rest_index=3, slowest_pole_radius=r).horizon_ok       # 12 - 3 = 9 samples
    assert not settling(y, 1.0, 0.25, 1.0, rest_index=4, slowest_pole_radius=r).horizon_ok   # 8 < 9
    late = settling(np.r_[np.ones(11), 0.0], 1.0, 0.25, 1.0, rest_index=4, slowest_pole_radius=r)
    assert not late.settled and not late.horizon_ok
    early = settling(np.r_[0.0, np.ones(11)], 1.0, 0.25, 1.0, rest_index=4, slowest_pole_radius=r)
    assert early.settled and not early.horizon_ok


def test_required_tail_samples_closed_forms():
    assert required_tail_samples(0.0, 1.0, 0.1) == 1          # no dynamics: one sample
    assert required_tail_samples(0.5, 0.0, 0.1) == 1          # nothing to decay
    assert required_tail_samples(0.5, 1e-9, 1.0) == 0         # already below epsilon / margin
    assert required_tail_samples(0.5, 1.0, 100.0) == 0        # ratio 1
    assert required_tail_samples(0.5, 1.0, 1.0, margin=4.0) == 2   # 4 -> 1 in two halvings
    with pytest.raises(SimulationError, match="pole radius 1.5 >= 1"):
        required_tail_samples(1.5, 1.0, 0.1)


def test_any_numbers_convertible_to_float_are_accepted():
    # a column of Decimals (e.g. from a CSV reader) is converted, not kept as Python objects
    from decimal import Decimal

    y = [Decimal("0.0"), Decimal("0.5"), Decimal("1.0"), Decimal("1.0")]
    assert settling(y, 1.0, 0.25, 0.5).time_s == 1.0
    t = tracking(y, [Decimal("0.0"), Decimal("0.5"), Decimal("1.0"), Decimal("0.5")])
    assert t.max_abs_error_m == 0.5 and t.rms_error_m == 0.25
    v, a = peak_rates(y, 0.5)
    assert (v, a) == (1.0, 2.0)


def test_messages_name_the_signal():
    with pytest.raises(SimulationError, match=r"^output has a non-finite value inf at sample 1$"):
        tracking(np.array([0.0, np.inf]), np.zeros(2))
    with pytest.raises(SimulationError, match=r"^output has a non-finite value nan at sample 0$"):
        settling(np.array([np.nan, 1.0]), 1.0, 0.1, 1.0)
    with pytest.raises(SimulationError, match=r"output has shape \(2,\) but reference \(3,\); expected equal shapes"):
        tracking(np.zeros(2), np.zeros(3))


def test_peak_rates_from_rest_closed_form():
    # y = 1 from sample 0 after rest: v = 1 / dt, a = 1 / dt^2 (the jump from the rest before sample 0)
    v, a = peak_rates(np.ones(3), 0.5)
    assert (v, a) == (2.0, 4.0)
    # a parabola y = k^2: v = (2k + 1) / dt peak at the end, a = 2 / dt^2 inside, the first step from rest
    v, a = peak_rates(np.arange(5.0) ** 2, 0.5)
    assert v == 14.0 and a == 8.0
