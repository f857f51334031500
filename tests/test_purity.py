import subprocess
import sys


def test_import_ffcore_pulls_in_no_fmi_or_plotting():
    code = "import sys, ffcore, ffcore.hinf, ffcore.feedforward; print(sorted(m for m in ('fmpy','pythonfmu','matplotlib') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
