"""No silent skips in CI: with ``FFC_CI=1`` a skip that ``tests/allowed_skips.txt`` does not allow fails.

CI (``.ci/run``) sets ``FFC_CI=1``. A test that skips there although CI is expected to run it (no C
compiler found, a test extra missing, a tool the tests build not built) is reported as a failure
naming the skip's message; the skips CI may take are listed, each with its reason, in
``tests/allowed_skips.txt`` (``REGEX | WHY`` a line, REGEX searched in the skip's message). Outside CI
(``FFC_CI`` unset) skips stay skips. ``tests/conftest.py`` imports the hooks; ``-p skip_policy``
loads them alone (tests/test_skip_policy.py).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

__all__ = ["ALLOWED_SKIPS", "load_allowed_skips", "strict", "pytest_runtest_makereport", "pytest_make_collect_report",
           "pytest_terminal_summary"]

ALLOWED_SKIPS = Path(__file__).resolve().with_name("allowed_skips.txt")
_SEPARATOR = " | "


def load_allowed_skips(path: Path = ALLOWED_SKIPS) -> list[tuple[re.Pattern, str]]:
    """The (pattern, reason) entries of `path`; a malformed line is a ValueError naming it."""
    entries = []
    for n, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        pattern, sep, why = text.partition(_SEPARATOR)
        if not sep or not pattern.strip() or not why.strip():
            raise ValueError(f"{path}:{n}: {text!r}; expected 'REGEX | WHY' (the reason is required)")
        try:
            entries.append((re.compile(pattern.strip()), why.strip()))
        except re.error as exc:
            raise ValueError(f"{path}:{n}: {pattern.strip()!r} is not a regular expression: {exc}") from None
    return entries


def strict() -> bool:
    """True under CI (``FFC_CI=1``): unexpected skips fail."""
    return os.environ.get("FFC_CI", "") == "1"


def _message(report) -> str:
    lr = report.longrepr
    if isinstance(lr, tuple) and len(lr) == 3:     # (path, line, "Skipped: reason")
        return str(lr[2])
    return str(lr)


def _allowed(message: str) -> str | None:
    for pattern, why in load_allowed_skips():
        if pattern.search(message):
            return why
    return None


def _police(report) -> None:
    if not (strict() and report.skipped and not hasattr(report, "wasxfail")):
        return
    message = _message(report)
    if _allowed(message) is None:
        report.outcome = "failed"
        report.longrepr = (f"unexpected skip under FFC_CI=1: {message}\n"
                           f"CI must run this test: give it what it needs (.ci/run, the test extra), or add the "
                           f"skip with its reason to {ALLOWED_SKIPS.name} if CI may really skip it")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    _police(report)
    return report


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    report = yield
    _police(report)
    return report


def pytest_terminal_summary(terminalreporter):
    if not strict():
        return
    taken = [r for r in terminalreporter.stats.get("skipped", []) if not hasattr(r, "wasxfail")]
    terminalreporter.write_line(f"FFC_CI=1: {len(taken)} allowed skip(s) ({ALLOWED_SKIPS.name}); "
                                "every other skip fails")
