"""One table of defaults and interface names (ffcore.spec), read by every command, the sweep, the FMUs."""

import argparse
import pathlib
import re

import pytest

from ffcore import spec
from ffcore.plant import PARAM_INFO, PlantParams

from ffc.cli import build_parser

ROOT = pathlib.Path(__file__).resolve().parent.parent


def subparsers():
    """Every subcommand's parser, nested ones as "trial init"."""
    def children(parser, prefix=""):
        out = {}
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    out[prefix + name] = sub
                    out.update(children(sub, prefix + name + " "))
        return out

    return children(build_parser())


def test_the_paper_spec():
    # Wen & Potsaid, Section II: 500 um, 1 um, 2 m/s, 300 g (g_n = 9.80665 m/s^2 by definition), 100 kHz
    assert (spec.LENGTH_M, spec.EPSILON_M, spec.V_MAX_M_S, spec.SAMPLE_RATE_HZ) == (500e-6, 1e-6, 2.0, 100e3)
    assert spec.A_MAX_M_S2 == pytest.approx(300 * 9.80665, rel=1e-15)
    assert spec.PAPER_PRINTED_A_MAX_M_S2 == 3.43e9 * 1e-6   # the paper's printed "3.43e9 um/s^2"
    assert set(spec.PLANT_PARAMETERS) == set(PlantParams.names()) and PARAM_INFO is spec.PLANT_PARAMETERS


def test_every_command_says_the_same_about_the_spec_and_quiet():
    seen = set()
    for name, sub in subparsers().items():
        for a in sub._actions:
            q = spec.SPEC_BY_NAME.get(a.dest) or spec.TRIAL_BY_NAME.get(a.dest.removeprefix("set_"))
            if q is None and a.dest == "j_max":
                q = spec.TRIAL_BY_NAME["j_max_m_s3"]
            if q is None and a.dest.startswith("set_"):
                q = spec.SPEC_BY_NAME.get(a.dest.removeprefix("set_"))
            if q is not None and q.flag in a.option_strings:
                assert (a.metavar, a.help) == (q.metavar, q.help), (name, a.dest)
                seen.add((name, q.name))
            if "--quiet" in a.option_strings:
                assert a.help == "no progress lines", name
        if name not in ("export-modelica", "import-modelica", "export-fmu", "build-fmus", "cosim", "export-ssp",
                        "identify", "trial", "trial update", "trial status"):
            assert (name, "a_max_m_s2") in seen, name
    assert ("sweep", "a_max_m_s2") in seen and ("sweep", "tail_s") in seen and ("trial init", "tail_s") in seen
    assert "300 g = 2941.995" in spec.SPEC_BY_NAME["a_max_m_s2"].help


def _sources():
    for top in ("ffc", "ffcore"):
        for path in (ROOT / top).rglob("*.py"):
            yield path, path.read_text()


def test_the_numbers_and_names_are_written_once():
    literal = re.compile(r"9\.80665|\"(command_m|position_m|velocity_m_s|tracking_error_m)\"|500e-6, 2\.0")
    where = []
    for path, text in _sources():
        rel = path.relative_to(ROOT).as_posix()
        if rel in ("ffcore/spec.py", "ffcore/units.py"):
            continue
        for m in literal.finditer(text):
            line = text[:m.start()].count("\n") + 1
            where.append(f"{rel}:{line}: {m.group(0)}")
    # the learning-state file's key "command_m" is its own schema (ffcore.learning/1), and Modelica's g_n
    allowed = {"ffcore/session.py", "ffc/modelica/msl.py", "ffcore/__init__.py"}
    assert [w for w in where if w.split(":")[0] not in allowed] == []


def test_fmu_variables_come_from_the_table():
    from ffc.native.variables import plant_variables

    native = {v.name: v for v in plant_variables(PlantParams())}
    for v in spec.PLANT_VARIABLES:
        if v.type in ("Real", "Integer") and v.name in native:
            assert (native[v.name].description, native[v.name].unit, native[v.name].causality) == \
                (v.description, v.unit, v.causality)
    assert {"command_m", "position_m", "velocity_m_s", "trial"} <= set(native)


#: flags whose meaning is the command's own (what --out names, which model --name names, ...): the rest
#: must read the same in every command that has them
OWN_MEANING = {
    "--out": "names what the command writes",
    "--name": "a model name, an FMU identifier or a Modelica class",
    "--json": "what is printed",
    "--horizon": "design: simulated after the move; optimal: the LP's rest horizon",
    "--method": "design: a feedforward design; learn: an update law; export-fmu: the controller FMU's laws",
    "--controller": "cosim, sweep, export-ssp: the controller FMU; export-fmu: export the controller, not the plant",
    "--step": "identify: Fig. 4's step height; cosim: the communication step",
    "--seed": "identify: the bootstrap's; sweep: the Latin hypercube's",
    "--plant-param": "the built-in stage's parameters, or an FMU's",
    "--sample-rate": "identify: the master step / the record's rate",
    **{f: "trial update: the campaign's own value, given as a check" for f in ("--length", "--epsilon", "--v-max",
                                                                                  "--a-max")},
}


def test_a_shared_flag_reads_the_same_everywhere():
    seen = {}
    for name, sub in subparsers().items():
        for a in sub._actions:
            for flag in a.option_strings:
                if flag.startswith("--") and flag != "--help" and a.help != argparse.SUPPRESS:
                    seen.setdefault(flag, {}).setdefault((a.metavar, a.help, tuple(a.choices or ())), []).append(name)
    differing = {flag: list(texts.values()) for flag, texts in seen.items() if len(texts) > 1}
    assert set(differing) - set(OWN_MEANING) == set(), {f: differing[f] for f in set(differing) - set(OWN_MEANING)}
    for flag, o in spec.OPTIONS.items():   # the shared ones come from the table
        for (metavar, help_, _), names in seen[flag].items():
            if flag in OWN_MEANING and help_ != o.help:
                continue
            assert help_ == o.help and (o.metavar is None or metavar == o.metavar), (flag, names)
    # the sweep's defaults are everyone's: 10 iterations, the paper's a_max
    assert "(default 10)" in spec.OPTIONS["--iterations"].help


def test_export_modelica_has_one_switch_for_the_linear_stage():
    sub = subparsers()["export-modelica"]
    listed = [f for a in sub._actions if a.help != argparse.SUPPRESS for f in a.option_strings]
    assert "--linear" in listed and "--friction" not in listed
