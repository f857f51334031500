"""Section III reproduced on the built-in hardware-like stage (issue 3, part 3)."""

import numpy as np
import pytest

from ffc.common import Spec
from ffc.learning import first_within
from ffc.reproduce.section3 import run
from ffcore import load_model
from ffcore.metrics import settling
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant

from conftest import A_300G


@pytest.fixture(scope="module")
def runs(paper_model):
    spec = Spec(500e-6, 1e-6, 2.0, A_300G, 100e3)
    return run(spec, load_model(), PhysicalPlant(paper_model, HARDWARE_LIKE), iterations=10, progress=lambda _m: None)


def test_from_inverse_reaches_the_models_settling_time(runs):
    its = runs["from_inverse"].result.iterations
    k = first_within(runs["from_inverse"], 1e-6)
    assert k is not None and k <= 7
    assert its[0].settle_s is None or its[0].settle_s > 1.2e-3   # the inverse alone falls short on the stage
    for it in its[k:]:                                             # and no drift afterwards
        assert it.max_abs_error_m < 1e-6 and it.settle_s <= 0.86e-3 + 1e-12  # the paper: ILC recovers 0.86 ms


def test_zero_init_halfsine_tracks_within_1um(runs):
    r = runs["zero_init_halfsine"]
    k = first_within(r, 1e-6)
    assert k is not None and k <= 7
    it = r.result.iterations[7]
    assert it.max_abs_error_m < 1e-6
    # settles when the (shifted) reference itself enters the band, within a few samples
    ref_settle = settling(r.result.reference, 500e-6, 1e-6, r.dt).time_s
    assert it.settle_s == pytest.approx(ref_settle, abs=3 * r.dt)
    assert np.all(np.diff([i.rms_error_m for i in r.result.iterations[:6]]) < 0)
