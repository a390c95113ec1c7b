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
