"""The README: its quick start is what CI runs and what the getting-started page says, it stays
short, and what it names (scenarios, pages, images) exists."""
import os
import re

from support import ROOT

#: the README's size limit (issue 28): the details live on the docs site
MAX_README_BYTES = 12 * 1024


def _read(*parts):
    with open(os.path.join(ROOT, *parts), encoding="utf-8") as f:
        return f.read()


def _quick_start():
    block = re.search(r"```bash\n(.*?)```", _read("README.md"), re.S).group(1)
    return [line for line in block.splitlines() if line and not line.startswith("#")]


def _console_commands(page):
    """The ``$ `` lines of a docs page's console blocks."""
    blocks = re.findall(r"```console\n(.*?)```", _read("docs", page), re.S)
    return [line[2:].strip() for block in blocks for line in block.splitlines() if line.startswith("$ ")]


def test_ci_runs_the_readme_test_command():
    commands = _quick_start()
    assert len(commands) == 2, commands
    assert commands[1] in _read(".ci", "run")
    assert "drake-vs run diagrams/" in commands[0]


def test_getting_started_runs_the_readme_main_job():
    # command 1 is `venv && pip install . && drake-vs run SCENARIO --out DIR`: the page runs the
    # same install and the same job, one command a line
    install, run = [part.strip() for part in _quick_start()[0].split("&&")][1:]
    page = _console_commands("getting_started.md")
    assert install.replace(".venv/bin/", "") in page, (install, page)
    assert run.replace(".venv/bin/", "") in page, (run, page)


def test_readme_is_short():
    size = len(_read("README.md").encode("utf-8"))
    assert size <= MAX_README_BYTES, f"README.md is {size} bytes; move the details to docs/"


def test_readme_links_resolve():
    readme = _read("README.md")
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", readme)
    local = [link for link in links if "://" not in link]
    assert any(link.startswith("docs/") and link.endswith(".md") for link in local), local
    for link in local:
        assert os.path.exists(os.path.join(ROOT, link)), link


def test_scenarios_named_in_the_readme_and_the_guides_exist():
    pages = ["README.md"] + [os.path.join("docs", name) for name in os.listdir(os.path.join(ROOT, "docs"))
                             if name.endswith(".md")]
    pages += [os.path.join("docs", "protocols", name) for name in os.listdir(os.path.join(ROOT, "docs", "protocols"))
              if name.endswith(".md")]
    for page in pages:
        for name in set(re.findall(r"diagrams/([a-z_0-9]+\.yaml)", _read(page))):
            assert os.path.exists(os.path.join(ROOT, "diagrams", name)), (page, name)
