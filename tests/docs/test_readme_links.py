"""README.md is read on its own (a repository host, PyPI): each relative link in it names a
file of the repository, and a link to a heading of a docs page names a heading it has (the
docs pages' own links are checked by the site build, tests/docs/test_site.py)."""
import os
import re

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _slug(heading: str) -> str:
    """GitHub's and MyST's anchor of a heading: lower case, punctuation dropped, spaces '-'."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: str) -> set[str]:
    with open(path, encoding="utf-8") as f:
        return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6} (.+)$", f.read(), re.M)}


def test_every_relative_link_in_the_readme_resolves():
    with open(os.path.join(REPO, "README.md"), encoding="utf-8") as f:
        text = f.read()
    links = [m.group(1) for m in LINK.finditer(text)]
    relative = [link for link in links if not re.match(r"[a-z]+:", link)]
    assert relative, "the README links into the docs"
    for link in relative:
        target, _, anchor = link.partition("#")
        path = os.path.join(REPO, target) if target else os.path.join(REPO, "README.md")
        assert os.path.exists(path), f"README links to {link}: no such file"
        if anchor and path.endswith(".md"):
            assert anchor in _anchors(path), f"README links to {link}: no such heading"


SOURCES = ("drake_vs", "diagrams", "benchmarks", "tutorials", "examples", "tests")
DOCS_PAGE = re.compile(r"docs/([\w/\-]+\.md)")


def _source_files():
    for top in SOURCES:
        for root, dirs, files in os.walk(os.path.join(REPO, top)):
            dirs[:] = [d for d in dirs if d not in ("__pycache__", "build") and not d.endswith(".egg-info")]
            for name in files:
                if name.endswith((".py", ".yaml", ".ipynb", ".md", ".toml")):
                    yield os.path.join(root, name)


def test_the_code_points_at_docs_pages_that_exist_not_at_readme_sections():
    """A pointer from the code, a scenario header or a help text into the documentation
    names a docs page that exists; the README is a short front page, so nothing points at one
    of its sections (models/README.md, the models' own notes, is a file of its own)."""
    stale, missing = [], []
    for path in _source_files():
        if os.path.dirname(path) == os.path.dirname(os.path.abspath(__file__)):
            continue                  # the docs tests themselves (they name pages to test with)
        with open(path, encoding="utf-8") as f:
            text = f.read()
        rel = os.path.relpath(path, REPO)
        for m in re.finditer(r"README[,:]? [\"']", text):
            stale.append(f"{rel}: ...{text[m.start():m.start() + 40]!r}")
        for m in DOCS_PAGE.finditer(text):
            if not os.path.exists(os.path.join(REPO, "docs", m.group(1))):
                missing.append(f"{rel}: docs/{m.group(1)}")
    assert not stale, "README section pointers: " + "; ".join(stale)
    assert not missing, "pointers to docs pages that do not exist: " + "; ".join(sorted(set(missing)))
