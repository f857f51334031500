"""The registry of feedforward designs (ffcore.designs): a fifth design registered here, in the test alone,
appears in ``ffc design``, in ``ffc reproduce``'s Section II table and report, and in the controller FMU."""

import json
from dataclasses import replace

import numpy as np
import pytest

from ffcore import designs
from ffcore.designs import DesignFilter, DesignMethod
from ffcore.errors import DesignError
from ffcore.filters import DigitalFilter
from ffcore.spec import Spec

from ffc.cli import main

NAME = "static"


def _build(model, opts):
    # F = 1 / G(1): a static gain, no inversion of the dynamics
    return DesignFilter(DigitalFilter.from_factors(gain=1.0 / model.dc_gain), {"gain": 1.0 / model.dc_gain})


def _note(ff, ev, model):
    return f"static gain {ff.info['gain']:.4g} = 1 / G(1): the dynamics are not inverted"


@pytest.fixture
def fifth():
    entry = designs.register(DesignMethod(name=NAME, title="static gain 1 / G(1)", section="",
                                          paper_result="", options=(), build=_build, note=_note))
    try:
        yield entry
    finally:
        designs.unregister(NAME)
    assert NAME not in designs.names()


def test_the_paper_designs_are_registered_once():
    assert designs.names() == ("noncausal", "zpetc", "aci", "hinf")
    assert [designs.get(m).section for m in designs.names()] == ["II-A", "II-B", "II-C", "II-D"]
    with pytest.raises(DesignError, match="already registered"):
        designs.register(designs.get("aci"))
    with pytest.raises(DesignError, match="unknown; expected one of"):
        designs.get("nope")


def test_ffc_design_offers_it(fifth, capsys, d100):
    assert main(["design", "--method", NAME, "--json"]) == 0
    entry = json.loads(capsys.readouterr().out)["feedforward"][NAME]
    # y_des(0) = 0, so the first applied sample of y_des / G(1) is at k = 1: preview -1 sample
    assert entry["note"].startswith("static gain") and entry["preview_s"] == pytest.approx(-1e-5, rel=1e-12)
    # the command is y_des / G(1) (closed form of the static design) from its first non-zero sample
    from ffcore import design

    ff = design(NAME, d100, Spec().profile(), epsilon=1e-6)
    assert ff.reference[0] == 0.0 and ff.reference[1] > 0.0
    np.testing.assert_allclose(ff.command, ff.reference[1:] / d100.dc_gain, rtol=1e-12)
    assert entry["max_abs_command_m"] == pytest.approx(500e-6 / d100.dc_gain, rel=1e-12)


def test_reproduce_tables_and_report_have_it(fifth, paper_model, d100):
    from ffc.reproduce import report, section2

    spec = Spec()
    quiet = lambda _m: None  # noqa: E731
    s2 = section2.run(spec, paper_model, d100, progress=quiet, methods=("aci", NAME))
    s2_alt = section2.run(replace(spec, a_max_m_s2=3430.0), paper_model, d100, progress=quiet,
                          methods=("aci", NAME))
    results = section2.results(s2, s2_alt)
    assert set(results["feedforward"]) == {"aci", NAME}
    assert results["feedforward"][NAME]["note"].startswith("static gain")
    assert NAME in results["comparison_a_max"]["feedforward"]
    table = "\n".join(report.section2_lines(results))
    assert "| static gain 1 / G(1) | not in the paper |" in table
    assert "| approximate causal inverse, eq. (5) | 0.86 ms (7.5 % over 0.80) |" in table
    # every registered design by default
    assert tuple(section2.run(spec, paper_model, d100, progress=quiet, methods=None).designs)[:5] == \
        (*designs.names()[:4], NAME)


def test_controller_fmu_offers_it(fifth, monkeypatch, tmp_path):
    import importlib
    import sys

    from ffc.fmus import SRC

    from ffcore.modelfile import default_model_path

    monkeypatch.syspath_prepend(str(SRC))
    sys.modules.pop("ffcore_ilc_controller", None)
    slave_module = importlib.import_module("ffcore_ilc_controller")
    ctl = slave_module.ILCController(instance_name="test", resources=str(tmp_path))
    design_var = next(v for v in ctl.vars.values() if v.name == "design")
    assert design_var.description == f"Initial command: noncausal, zpetc, aci, hinf, {NAME} or zero"
    ctl.design = NAME
    ctl.model_file = str(default_model_path())
    ctl.exit_initialization_mode()
    s = ctl._session
    assert s.config.initial == NAME
    dc = s.dmodel.dc_gain
    # the trial starts at the command's first applied sample, y_des(dt) / G(1) (y_des(0) = 0 is not applied)
    y_des = Spec().profile().sample(s.dt, s.samples + 1).position[1:]
    np.testing.assert_allclose(s.initial_command, y_des / dc, rtol=1e-12, atol=1e-18)
