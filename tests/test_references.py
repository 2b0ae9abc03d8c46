"""One bibliography: every ``[Key1999]`` cited in the code and the docs is an entry of
``metric_core.references``, every entry is cited, and ``docs/references.md`` is made from it.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from metric_core.references import KEY_PATTERN, REFERENCES, cited_keys, markdown

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted(
    p
    for folder in ("metric_core", "progressive", "benchmarks", "tests")
    for p in (ROOT / folder).rglob("*.py")
)
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BIBLIOGRAPHY = ROOT / "metric_core" / "references.py"
GENERATED = ROOT / "docs" / "references.md"


def _citations() -> dict[str, list[str]]:
    """Key -> where it is cited (the bibliography and its generated page are not citations)."""
    where: dict[str, list[str]] = {}
    for path in [*SOURCES, *DOCS]:
        if path in (BIBLIOGRAPHY, GENERATED, Path(__file__).resolve()):
            continue
        for key in cited_keys(path.read_text(encoding="utf-8")):
            where.setdefault(key, []).append(str(path.relative_to(ROOT)))
    return where


def test_every_cited_key_is_in_the_bibliography():
    unknown = {k: v for k, v in _citations().items() if k not in REFERENCES}
    assert not unknown, f"add these to metric_core/references.py (or fix the key): {unknown}"


def test_every_entry_is_cited():
    assert sorted(set(REFERENCES) - set(_citations())) == []


def test_the_keys_are_those_the_entries_carry():
    for key, ref in REFERENCES.items():
        assert ref.key == key and KEY_PATTERN.fullmatch(f"[{key}]") is not None
        assert cited_keys(f"[{key}]") == {key}
        assert ref.citation.rstrip().endswith(".")


def test_a_key_is_found_with_a_place_after_it():
    assert cited_keys("eq. (4) of [Rushmeier1995]; [Daly1993, Sect. 3]; [1]_; [x2020]") == {
        "Rushmeier1995",
        "Daly1993",
    }


def test_docs_references_md_is_current():
    assert GENERATED.read_text(encoding="utf-8") == markdown(), (
        "run: python -m metric_core.references > docs/references.md"
    )


def test_the_module_writes_the_markdown():
    out = subprocess.run(
        [sys.executable, "-m", "metric_core.references"], capture_output=True, text=True, check=True
    ).stdout
    assert out == markdown()


#: metric_core modules without a paper of their own.
_NO_PAPER = {"_validation.py", "io.py", "references.py"}


@pytest.mark.parametrize(
    "path",
    [p for p in sorted((ROOT / "metric_core").glob("*.py")) if p.name not in _NO_PAPER],
    ids=lambda p: p.name,
)
def test_each_metric_core_module_cites_its_paper_by_key(path):
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    assert "References\n----------" in doc, f"{path.name}: end the docstring with References"
    listed = cited_keys(doc.split("References\n----------", 1)[1])
    assert listed, f"{path.name}: its References section cites no [Key1999]"
    assert listed <= set(REFERENCES)
