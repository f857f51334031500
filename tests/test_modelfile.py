import copy
import json
import math

import numpy as np
import pytest

from ffcore import ModelFileError, load_model, save_model
from ffcore.modelfile import default_model_path, parse_model

from conftest import TABLE_I_DC, table_i_roots


@pytest.fixture()
def raw():
    return json.loads(default_model_path().read_text())


def test_shipped_model_is_table_i():
    m = load_model()
    poles, zeros = table_i_roots()
    assert m.dc_gain == TABLE_I_DC
    np.testing.assert_allclose(np.sort_complex(m.poles), np.sort_complex(poles), rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(m.zeros), np.sort_complex(zeros), rtol=1e-12)
    # the gain that gives DC 0.9665 is negative, about -458.6 in rad/s units (docs/design/model.md)
    assert m.gain == pytest.approx(-458.59, abs=0.01)
    assert sum(z.real > 0 for z in m.zeros) == 7


def test_round_trip(tmp_path):
    m = load_model()
    path = save_model(m, tmp_path / "m.json")
    back = load_model(path)
    np.testing.assert_array_equal(back.poles, m.poles)
    np.testing.assert_array_equal(back.zeros, m.zeros)
    assert back.gain == m.gain and back.dc_gain == m.dc_gain


def _expect(raw, match):
    with pytest.raises(ModelFileError, match=match):
        parse_model(raw)


def test_missing_and_mistyped_fields(raw):
    r = copy.deepcopy(raw); del r["poles_rad_s"]; _expect(r, "'poles_rad_s' is missing")
    r = copy.deepcopy(raw); r["name"] = 3; _expect(r, "'name' must be a string")
    r = copy.deepcopy(raw); r["dc_gain"] = "0.9665"; _expect(r, "'dc_gain' must be a number")
    r = copy.deepcopy(raw); r["zeros_rad_s"] = {"re": 1}; _expect(r, "'zeros_rad_s' must be a list")
    r = copy.deepcopy(raw); r["schema"] = "other/2"; _expect(r, "'schema' must be")
    r = copy.deepcopy(raw); r["polse"] = []; _expect(r, "unknown field")
    r = copy.deepcopy(raw); r["poles_rad_s"][0] = {"re": -1.0}; _expect(r, r"poles_rad_s\[0\] must have exactly")
    r = copy.deepcopy(raw); del r["dc_gain"]; del r["gain_rad_s"]; _expect(r, "neither is present")


def test_non_finite_values(raw):
    r = copy.deepcopy(raw); r["dc_gain"] = math.nan; _expect(r, "'dc_gain' must be finite")
    r = copy.deepcopy(raw); r["zeros_rad_s"][8] = math.inf; _expect(r, r"zeros_rad_s\[8\] must be finite")
    # the JSON decoder accepts NaN literals: a file with one must fail the same way
    text = default_model_path().read_text().replace('"dc_gain": 0.9665', '"dc_gain": NaN')
    with pytest.raises(ModelFileError, match="finite"):
        parse_model(json.loads(text))


def test_unpaired_complex(raw):
    r = copy.deepcopy(raw); r["poles_rad_s"][1] = {"re": -11840.0, "im": -8000.0}
    _expect(r, "has no conjugate")


def test_unstable_pole(raw):
    r = copy.deepcopy(raw)
    r["poles_rad_s"][8] = {"re": 254.0, "im": 71992.0}
    r["poles_rad_s"][9] = {"re": 254.0, "im": -71992.0}
    _expect(r, r"254.0.*not in the open left half plane")


def test_dc_gain_mismatch(raw):
    r = copy.deepcopy(raw); r["gain_rad_s"] = -400.0
    _expect(r, "does not match the DC gain")
    r = copy.deepcopy(raw); del r["dc_gain"]
    assert parse_model(r).dc_gain == pytest.approx(TABLE_I_DC, rel=1e-12)


def test_improper(raw):
    r = copy.deepcopy(raw); r["zeros_rad_s"] += [1.0, 2.0]
    _expect(r, "no more zeros than poles")


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(ModelFileError, match=r"bad.json.*line 1"):
        load_model(bad)
    with pytest.raises(ModelFileError, match="cannot be read"):
        load_model(tmp_path / "missing.json")
