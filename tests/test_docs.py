"""The repository's documents: every relative link resolves, nothing cites a file outside the repository."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parent.parent
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
# a path the text names in backticks, e.g. `docs/design/fmi.md` or `ffc/fmu_src/`
NAMED = re.compile(r"`((?:docs|ffc|ffcore|tests|benchmarks|models)/[A-Za-z0-9_./-]*)`")


def documents():
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_every_relative_link_and_named_path_resolves():
    broken = []
    for doc in documents():
        text = doc.read_text(encoding="utf-8")
        for target in LINK.findall(text):
            if re.match(r"[a-z]+://|#|mailto:", target):
                continue
            path = (doc.parent / target.split("#")[0]).resolve()
            if not path.exists():
                broken.append(f"{doc.relative_to(ROOT)}: link {target}")
        for named in NAMED.findall(text):
            path = named.split("::")[0].rstrip(".,;:")
            if any(c in path for c in "*<>") or not path:
                continue
            if not (ROOT / path).exists():
                broken.append(f"{doc.relative_to(ROOT)}: names {named}")
    assert broken == []


def test_nothing_cites_a_file_outside_the_repository():
    outside = re.compile(r"shared/DESIGN\.md|(?<![\w/])DESIGN\.md|STYLE\.md|(?<![\w/])notes/\w+\.md")
    found = []
    for top in ("ffc", "ffcore", "tests", "benchmarks", "docs", "models"):
        for path in (ROOT / top).rglob("*"):
            if path.suffix in (".py", ".md", ".c", ".h", ".in", ".json", ".toml") and path.is_file():
                for m in outside.finditer(path.read_text(encoding="utf-8", errors="replace")):
                    found.append(f"{path.relative_to(ROOT)}: {m.group(0)}")
    for path in (ROOT / "README.md", ROOT / "pyproject.toml", ROOT / "build_fmus.py"):
        found += [f"{path.name}: {m.group(0)}" for m in outside.finditer(path.read_text(encoding="utf-8"))]
    assert found == []
