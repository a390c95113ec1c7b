"""The documentation site builds from the repository with no warning (Sphinx ``-W``: a broken
internal link, a page outside every toctree, a malformed docstring all fail), and its
generated reference pages hold what the code has."""
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           os.path.join(REPO, "docs"), str(out)], capture_output=True, text=True,
                          timeout=900, env=dict(os.environ, COLUMNS="100"))
    return done, out


@pytest.mark.slow
def test_the_site_builds_without_a_warning(site):
    done, out = site
    assert done.returncode == 0, done.stderr[-5000:]
    assert done.stderr.strip() == "", done.stderr[-5000:]
    for page in ("index", "getting_started", "reference/scenario", "reference/cli",
                 "reference/campaign", "reference/api", "benchmarks", "changelog"):
        assert (out / f"{page}.html").exists(), page


@pytest.mark.slow
def test_the_generated_references_hold_every_key_and_command(site):
    from drake_vs.app.cli import build_parser
    from drake_vs.app.scenario.reference import blocks
    done, out = site
    assert done.returncode == 0
    scenario = (out / "reference" / "scenario.html").read_text(encoding="utf-8")
    for b in blocks():
        if b.cls.__module__.startswith("drake_vs."):     # not a plugin another test registered here
            assert f'id="key-{b.cls.__name__.lower()}"' in scenario, b.cls.__name__
    cli = (out / "reference" / "cli.html").read_text(encoding="utf-8")
    import argparse
    commands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, sub in commands.choices.items():
        assert f"drake-vs {name}" in cli, name
        for action in sub._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help"):
                    assert option in cli, f"{name} {option}"
    api = (out / "reference" / "api" / "drake_vs.core.html").read_text(encoding="utf-8")
    assert 'id="drake_vs.core.se3.look_at"' in api       # autodoc ran: a function's own entry


@pytest.mark.slow
def test_the_site_is_self_contained_and_its_math_renders_offline(site, tmp_path):
    """No page loads a script, style sheet or font from the network (MathJax is copied into
    the site), and in headless Chromium a theory page's equations are typeset."""
    import re
    from browser import chromium  # noqa: F401 - skips without Chromium
    done, out = site
    assert done.returncode == 0
    for page in out.rglob("*.html"):
        text = page.read_text(encoding="utf-8")
        external = [v for v in re.findall(r'<(?:script|link|img)[^>]*(?:src|href)="([^"]*)"', text)
                    if re.match(r"(?:https?:)?//", v)]
        assert not external, f"{page.relative_to(out)} loads {external[:3]}"
    load_in_browser = __import__("browser")._report_tests.load_in_browser
    dom, console = load_in_browser(str(out / "theory" / "conventions.html"), str(tmp_path / "profile"))
    assert dom.count("<mjx-container") >= 10, "MathJax typeset no equation"
