"""Docstrings and messages point to pages inside the repository, and those pages exist.

Every reference to a note (`docs/methods.md §4`, `docs/architecture.md`) must name a file
under docs/, and every section it cites must be a heading of that page.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FILES = sorted(p for d in ("src", "tests", "benchmarks") for p in (ROOT / d).rglob("*.py"))
NOTE = re.compile(r"(?<![\w/.])((?:methods|architecture|style|paper_map|SOURCE)\.md)\b")
SECTION = re.compile(r"docs/methods\.md,? §(\d+)")
OUTSIDE = re.compile(r"SOURCE\.md|testvectors|shared/")


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def methods_sections() -> set[str]:
    return set(re.findall(r"^## (\d+)\. ", _text(DOCS / "methods.md"), flags=re.MULTILINE))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_note_references_name_pages_under_docs(path):
    if path == Path(__file__):
        return
    text = _text(path)
    bare = NOTE.findall(text)
    assert not bare, f"{path.relative_to(ROOT)} names {bare} without docs/: point to docs/..."
    outside = OUTSIDE.findall(text)
    assert not outside, f"{path.relative_to(ROOT)} points outside the repository: {outside}"
    for name in re.findall(r"docs/([\w/]+\.md)", text):
        assert (DOCS / name).is_file(), f"{path.relative_to(ROOT)} cites missing docs/{name}"
    missing = set(SECTION.findall(text)) - methods_sections()
    assert not missing, f"{path.relative_to(ROOT)} cites docs/methods.md §{sorted(missing)}"


def test_the_checker_catches_an_outside_note():
    assert NOTE.findall("see methods.md §4") == ["methods.md"]
    assert NOTE.findall("see docs/methods.md §4") == []
    assert OUTSIDE.findall("(SOURCE.md in shared/data)")
    assert methods_sections() >= {str(i) for i in range(1, 10)}
