"""The README's quick start is what CI runs, and its scenarios exist."""
import os
import re

from support import ROOT


def _read(*parts):
    with open(os.path.join(ROOT, *parts), encoding="utf-8") as f:
        return f.read()


def test_ci_runs_the_readme_test_command():
    readme = _read("README.md")
    block = re.search(r"```bash\n(.*?)```", readme, re.S).group(1)
    commands = [line for line in block.splitlines() if line and not line.startswith("#")]
    assert len(commands) == 2, commands
    assert commands[1] in _read(".ci", "run")
    assert "drake-vs run diagrams/" in commands[0]


def test_scenarios_named_in_the_readme_exist():
    readme = _read("README.md")
    for name in set(re.findall(r"diagrams/([a-z_0-9]+\.yaml)", readme)):
        assert os.path.exists(os.path.join(ROOT, "diagrams", name)), name
