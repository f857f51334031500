"""Every command in README.md runs as written from a fresh clone, after the README's main command.

The README's fenced shell blocks (and its Python example) are extracted and run in order, each in a
fresh shell, in a folder laid out as a clone: the repository's ``models/``, ``examples/`` and ``tests/``
(read only), ``report/`` from the main command (the session's shared ``ffc reproduce`` run),
``dist/`` with the FMUs ``ffc build-fmus`` writes (the session's shared build; the blocks that build
them build them again), and ``../shared`` where the shared tools are. The test command and the main
command are run by CI itself and by the ``reproduce_report`` fixture. Blocks that take long are
marked ``slow`` and run with ``--run-slow`` (see SLOW).
"""

import os
import re
import shutil
import subprocess
import sys

import pytest

from conftest import REPO, shared_dir

FENCE = re.compile(r"(?:<!-- (main-command|test-command) -->\s*\n)?```(\w*)\n(.*?)```", re.S)

#: a block that contains one of these runs for tens of seconds on 2 shared cores: marked slow (measured, load 5:
#: the sweeps 160 s, the native FMUs 65 s, an FMU identification 50 s, the SSP run 45 s, building the FMUs
#: and eight trials 35 s, seven learning trials 30 s, the 200 kHz LP 30 s, the vendor servo's trials 25 s;
#: the others 5-20 s). Slow tests run with --run-slow (or FFC_RUN_SLOW=1): the suite's 10-minute budget
#: on 2 cores leaves no room for all of them
SLOW = (
    "ffc build-fmus",
    "build_script(",
    "ffc identify dist/",
    "ffc sweep",
    "ffc learn --iterations 7",
    "ffc optimal --sample-rate 200e3",
    "ffc export-ssp",
)

#: what some blocks must print (the README's own claims beside them)
EXPECT = {
    "ffc identify --data examples/measured.csv": ["ERA order 2", "300.0", "DC gain 1.0000"],
    "ffc optimal                       #": ["settling       0.840 ms (sample 84)", "0.830 ms is infeasible"],
    "ffc design --method aci --profile trapezoid": ["settling     0.860 ms"],
}


def blocks():
    """(id, language, text) of every README block a user runs after the main command, in order."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    out = []
    for m in FENCE.finditer(text):
        marker, lang, body = m.group(1), m.group(2), m.group(3)
        if marker or lang not in ("", "sh", "bash", "python"):
            continue
        first = next(line for line in body.splitlines() if line.strip())
        out.append((f"{len(out):02d} {first.strip()[:60]}", lang or "sh", body))
    return out


def params():
    return [pytest.param(lang, body, id=name,
                         marks=[pytest.mark.slow] if any(s in body for s in SLOW) else [])
            for name, lang, body in blocks()]


@pytest.fixture(scope="session")
def clone(tmp_path_factory, fmu_dir, reproduce_report):
    """A folder laid out as a fresh clone after the main command (see the module docstring)."""
    root = tmp_path_factory.mktemp("clone")
    repo = root / "repo"
    repo.mkdir()
    for name in ("models", "examples", "tests", "pyproject.toml", "README.md"):
        (repo / name).symlink_to(REPO / name)
    (repo / "report").symlink_to(reproduce_report.out)
    shutil.copytree(fmu_dir, repo / "dist")
    shared = shared_dir()
    if shared is not None:
        (root / "shared").symlink_to(shared)
    return repo


def test_the_readme_has_its_commands():
    names = [name for name, _, _ in blocks()]
    assert len(names) >= 12 and any("ffc design" in n for n in names) and any("ffc identify" in n for n in names)
    for key in EXPECT:   # every expectation still names a block
        assert any(key in body for _, _, body in blocks()), key


@pytest.mark.parametrize("lang, body", params())
def test_readme_block_runs_as_written(lang, body, clone, engine_cache):
    if "../shared" in body and not (clone.parent / "shared").exists():
        pytest.skip("the block uses ../shared (the shared tools), absent here")
    env = dict(os.environ, PATH=f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ.get('PATH', '')}",
               MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1", FFCORE_CACHE_DIR=str(engine_cache))
    cmd = [sys.executable, "-c", body] if lang == "python" else ["bash", "-euo", "pipefail", "-c", body]
    r = subprocess.run(cmd, cwd=clone, env=env, capture_output=True, text=True, timeout=1200,
                       stdin=subprocess.DEVNULL)
    assert r.returncode == 0, f"exit {r.returncode}\n--- stdout\n{r.stdout[-3000:]}\n--- stderr\n{r.stderr[-3000:]}"
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    for key, needles in EXPECT.items():
        if key in body:
            for needle in needles:
                assert needle in r.stdout, f"{needle!r} not printed by the block with {key!r}:\n{r.stdout[-3000:]}"
