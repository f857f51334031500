"""pytest plugin for benchmarks/mutation.py: run a mutant's tests fastest first.

mutmut passes a mutant's tests in no particular order and stops at the first failure (-x), so a mutant only
the last, slowest tests catch costs them all. Loaded through PYTEST_PLUGINS by the targets that ask for it
(Target.env), in mutmut's working copy: it sorts the selected tests by the durations mutmut recorded in its
stats run (mutants/mutmut-stats.json, the working directory of every mutant's run); without that file (the
stats run itself) it changes nothing.
"""

from __future__ import annotations

import json
from pathlib import Path


def pytest_collection_modifyitems(session, config, items):
    stats = Path("mutmut-stats.json")
    if not stats.is_file():
        return
    durations = json.loads(stats.read_text()).get("duration_by_test", {})
    items.sort(key=lambda item: durations.get(item.nodeid, 0.0))
