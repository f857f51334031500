import subprocess
import sys


def test_import_ffcore_pulls_in_no_fmi_or_plotting():
    code = "import sys, ffcore, ffcore.hinf, ffcore.feedforward; print(sorted(m for m in ('fmpy','pythonfmu','matplotlib') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_slycot_is_loaded_only_by_an_hinf_design():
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
