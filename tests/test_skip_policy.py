"""No silent skips in CI (tests/skip_policy.py): under FFC_CI=1 a skip not in tests/allowed_skips.txt fails."""

import os
import pathlib
import subprocess
import sys
import textwrap

import pytest

from skip_policy import ALLOWED_SKIPS, load_allowed_skips

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent

CASES = textwrap.dedent('''
    import pytest

    def test_runs():
        assert True

    def test_skips_for_a_missing_compiler():
        pytest.skip("no C compiler ($CC, cc, gcc) to build the native FMU")

    def test_skips_for_the_absent_shared_folder():
        pytest.skip("no shared resources folder ($FFC_SHARED, /x/shared or /shared) for fmusim")

    @pytest.mark.skipif(True, reason="nm (binutils) not available")
    def test_skipif_mark():
        pass

    @pytest.mark.xfail(reason="known", strict=True)
    def test_xfail_is_not_a_skip():
        assert False
''')


def _pytest(tmp_path, ci: bool, *files):
    env = {k: v for k, v in os.environ.items() if k != "FFC_CI"}
    if ci:
        env["FFC_CI"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "skip_policy", "-p", "no:cacheprovider", "-q",
                           "-rA", "--rootdir", str(tmp_path), *files], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)


def test_unexpected_skips_fail_under_ci_and_stay_skips_outside(tmp_path):
    (tmp_path / "test_cases.py").write_text(CASES)
    ci = _pytest(tmp_path, True, "test_cases.py")
    assert ci.returncode == 1, ci.stdout
    # a skip in the call fails the test; one at setup (a skipif mark, a fixture) is an error of it
    assert "1 failed, 1 passed, 1 skipped, 1 xfailed, 1 error" in ci.stdout, ci.stdout
    assert "unexpected skip under FFC_CI=1: Skipped: no C compiler ($CC, cc, gcc)" in ci.stdout
    assert "unexpected skip under FFC_CI=1: Skipped: nm (binutils) not available" in ci.stdout
    assert "FFC_CI=1: 1 allowed skip(s)" in ci.stdout
    dev = _pytest(tmp_path, False, "test_cases.py")
    assert dev.returncode == 0 and "1 passed, 3 skipped, 1 xfailed" in dev.stdout, dev.stdout


def test_a_module_level_skip_fails_under_ci(tmp_path):
    (tmp_path / "test_mod.py").write_text("import pytest\npytest.importorskip('no_such_module_for_ffc')\n\n"
                                          "def test_x():\n    pass\n")
    ci = _pytest(tmp_path, True, "test_mod.py")
    assert ci.returncode != 0 and "unexpected skip under FFC_CI=1" in ci.stdout and "no_such_module_for_ffc" in ci.stdout


def test_every_allowed_skip_has_its_reason_and_malformed_lines_are_named(tmp_path):
    entries = load_allowed_skips()
    assert entries and all(len(why) > 20 for _, why in entries)
    # the shared-folder skip of conftest and ffc.hosts' wording for an absent shared folder are allowed ...
    assert any(p.search("no shared resources folder ($FFC_SHARED, /r/../shared or /r/../../shared) for fmusim")
               for p, _ in entries)
    assert any(p.search("fmusim is not on this machine (looked in $FFC_SHARED, <repo>/../shared or "
                        "<repo>/../../shared)") for p, _ in entries)
    # ... a tool missing from a shared folder that is there, a missing compiler and Ecos are not
    for message in ("fmusim is not on this machine (looked in /work/shared/tools/fmusim)",
                    "no C compiler to build the FMI 3.0 test servo", "Ecos is not installed (pip install ecospy tbb)"):
        assert not any(p.search(message) for p, _ in entries), message
    bad = tmp_path / "allowed.txt"
    bad.write_text("# comment\nno reason here\n")
    with pytest.raises(ValueError, match=r"allowed.txt:2: 'no reason here'; expected 'REGEX \| WHY'"):
        load_allowed_skips(bad)
    assert ALLOWED_SKIPS.is_file()


def test_ci_sets_the_policy_and_checks_for_a_compiler():
    run = (ROOT / ".ci" / "run").read_text()
    assert "export FFC_CI=1" in run and "find_c_compiler" in run
