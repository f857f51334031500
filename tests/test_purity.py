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
