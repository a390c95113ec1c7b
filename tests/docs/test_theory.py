"""The theory pages and the module docstrings that point to them.

A module docstring says where its equations live as "Theory: docs/theory/<page>.md"; the page
must exist.  Nothing in the package or the docs may point outside the repository (the
``shared/reference`` folder of the development machine, a ``formulas.md`` that is not here).
"""
import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
THEORY = ROOT / "docs" / "theory"
PAGE_REF = re.compile(r"docs/theory/([A-Za-z0-9_.-]+\.md)")
FORBIDDEN = ("formulas.md", "shared/reference")
BINARY = {".png", ".jpg", ".jpeg", ".gif", ".svg", ".npz", ".npy", ".pt", ".mp4", ".ico",
          ".pdf", ".pyc", ".so", ".obj", ".mtl", ".sdf", ".zip", ".gz"}


def module_docstrings() -> dict[str, str]:
    """{path relative to the repository: module docstring} of every module of drake_vs/."""
    out = {}
    for path in sorted((ROOT / "drake_vs").rglob("*.py")):
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")), clean=False)
        if doc:
            out[str(path.relative_to(ROOT))] = doc
    return out


def missing_pages(docstrings: dict[str, str], theory: pathlib.Path) -> list[str]:
    """'module: page' for every theory page a docstring names that ``theory`` does not hold."""
    return [f"{module}: docs/theory/{page}" for module, doc in docstrings.items()
            for page in PAGE_REF.findall(doc) if not (theory / page).is_file()]


def forbidden_mentions(folder: pathlib.Path) -> list[str]:
    """'file: string' for every text file under ``folder`` (built output excluded) that
    mentions one of :data:`FORBIDDEN`."""
    hits = []
    for path in sorted(folder.rglob("*")):
        if not path.is_file() or path.suffix.lower() in BINARY or "_build" in path.parts \
                or "__pycache__" in path.parts:
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        hits += [f"{path.relative_to(folder.parent)}: {s}" for s in FORBIDDEN if s in text]
    return hits


def test_every_theory_page_a_docstring_names_exists():
    docs = module_docstrings()
    naming = [m for m, d in docs.items() if PAGE_REF.search(d)]
    # the long derivations moved out of some 30 module docstrings: their pointers are the point
    assert len(naming) >= 25, naming
    assert missing_pages(docs, THEORY) == []


def test_the_page_check_can_fail(tmp_path):
    (tmp_path / "present.md").write_text("# Present\n")
    docs = {"a.py": "Theory: docs/theory/present.md", "b.py": "Theory: docs/theory/absent.md"}
    assert missing_pages(docs, tmp_path) == ["b.py: docs/theory/absent.md"]


@pytest.mark.parametrize("folder", ["drake_vs", "docs"])
def test_nothing_points_outside_the_repository(folder):
    assert forbidden_mentions(ROOT / folder) == []


def test_the_mention_check_can_fail(tmp_path):
    folder = tmp_path / "pkg"
    folder.mkdir()
    (folder / "m.py").write_text('"""See ../shared/reference/x.pdf and formulas.md."""\n')
    (folder / "ok.md").write_text("# Fine\n")
    assert forbidden_mentions(folder) == ["pkg/m.py: formulas.md", "pkg/m.py: shared/reference"]


def test_every_theory_page_has_one_title_and_its_references():
    pages = sorted(THEORY.glob("*.md"))
    assert len(pages) >= 9, pages
    for page in pages:
        text = re.sub(r"^```.*?^```", "", page.read_text(encoding="utf-8"), flags=re.S | re.M)
        lines = text.splitlines()
        assert lines[0].startswith("# "), page.name
        assert sum(1 for line in lines if line.startswith("# ")) == 1, page.name
        assert "## References" in lines, page.name
