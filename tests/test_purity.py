import subprocess
import sys


def test_import_ffcore_pulls_in_no_fmi_or_plotting():
    code = "import sys, ffcore, ffcore.hinf, ffcore.feedforward; print(sorted(m for m in ('fmpy','pythonfmu','matplotlib') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_command_line_parser_loads_no_numerics():
    # what keeps `ffc --help` and argument errors fast (benchmarks/bench_cli.py measures it)
    code = ("import sys; from ffc.cli import build_parser; build_parser(); "
            "import ffcore.spec, ffcore.designs; "
            "print(sorted(m for m in ('numpy', 'scipy', 'matplotlib', 'fmpy', 'pythonfmu', 'slycot') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_ffcore_loads_slycot_only_for_an_hinf_design():
    code = ("import sys, ffcore, ffcore.feedforward, ffcore.session, ffcore.designs; "
            "print('slycot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_importing_hinf_and_a_default_session_load_no_slycot():
    """slycot carries a second libgfortran; FMUs that never design hinf must not load it (docs/design/c_hosts.md)."""
    code = """
import sys
import ffcore, ffcore.hinf, ffcore.feedforward, ffcore.session
from ffcore import load_model
from ffcore.session import LearningSession, SessionConfig
LearningSession(SessionConfig(model=load_model()))   # what ILCController.fmu does with its defaults
before = 'slycot' in sys.modules
LearningSession(SessionConfig(model=load_model(), initial='hinf'))
print(before, 'slycot' in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]
