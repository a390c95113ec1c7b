"""Every code block in the documentation (docs/**/*.md and README.md) is run or checked, so
no example can go stale.

- ```python blocks run, in order, one namespace per page in a process of its own (``REPO`` is
  the repository root),
  in a temporary working folder that holds the repository's diagrams/, models/, examples/
  tutorials/, tests/ and benchmarks/ (paths relative to the repository root work; nothing is
  written into it).
- ```console blocks: each ``$ `` line is a command (``\\`` continues it); ```bash / ```sh
  blocks: each line that is not a comment.  ``drake-vs ...`` runs (slow tier) and must exit
  0, or N where the line ends with ``# exit N`` (a shipped scenario's header command, which
  the golden test runs, is checked against its golden exit code instead, unless a later
  command reads what it writes); a line ending with ``# not run: REASON``
  (an interactive command: a viewer, a live server) is parsed by drake-vs's own argument
  parser and its scenario file must exist.  ``pip install`` names only extras that
  pyproject.toml has; ``python -m pytest``, ``python -m venv``, ``git clone``, ``cd``,
  ``source``, ``jupyter lab`` and ``sphinx-build`` are what CI itself does (the docs build:
  tests/docs/test_site.py); ``python FILE.py`` (a benchmark: minutes to hours, its figures in
  benchmarks/RESULTS.md) names a file that exists; any other command fails the test (no
  rule to check it).
  Lines without ``$ `` in a console block are output.
- ```yaml blocks: a complete scenario (it has ``name:`` or both ``initial:`` and ``goal:``)
  loads; a scenario fragment (its keys are scenario keys) fits the schema (keys, tags,
  types); a campaign (``scenario:`` and ``parameters:``) loads, its scenario relative to
  diagrams/; anything else must parse.
- ```toml blocks parse.  ```text blocks are output: not run.  Any other language fails.
- A page that installs a local package (``pip install examples/plugin``: a worked plugin)
  runs its commands, and checks its YAML, with that package installed into a folder of the
  test's (``pip install --target``, on PYTHONPATH), never into the test environment.
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
import json
import types

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})(?P<info>[^\n`]*)$")
SHARED = ("diagrams", "models", "examples", "tutorials", "tests", "benchmarks")
#: commands CI itself runs (or that need a person at a screen); see the module docstring
CI_COMMANDS = ("git", "cd", "source", "jupyter", "sphinx-build")


def pages() -> list[str]:
    out = [os.path.join(REPO, "README.md")]
    docs = os.path.join(REPO, "docs")
    for root, dirs, files in os.walk(docs):
        rel = os.path.relpath(root, docs)
        if rel.split(os.sep)[0] in ("_build", "reference"):   # generated at build time
            continue
        out += [os.path.join(root, f) for f in sorted(files) if f.endswith(".md")]
    return sorted(out)


def blocks(path: str) -> list[tuple[int, str, str]]:
    """(line, language, text) of each fenced block of a Markdown page."""
    out = []
    lines = open(path, encoding="utf-8").read().split("\n")
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, info = m.group("fence"), m.group("info").strip()
        start, body = i + 1, []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i][len(m.group("indent")):])
            i += 1
        i += 1
        if info.startswith("{"):          # a MyST directive (toctree, include, eval-rst, math)
            continue
        out.append((start, info.split()[0] if info else "", "\n".join(body)))
    return out


def _id(path: str) -> str:
    return os.path.relpath(path, REPO)


def _blocks_of(language: set[str]):
    return [pytest.param(p, id=_id(p)) for p in pages()
            if any(lang in language for _, lang, _ in blocks(p))]


KNOWN = {"python", "console", "bash", "sh", "shell", "yaml", "toml", "text", ""}


@pytest.mark.parametrize("path", [pytest.param(p, id=_id(p)) for p in pages()])
def test_every_block_has_a_rule(path):
    for line, lang, _ in blocks(path):
        assert lang in KNOWN and lang != "", (
            f"{_id(path)}:{line}: a ```{lang or '(no language)'} block: no rule runs it "
            f"(python, console, bash, yaml or text)")


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    for name in SHARED:
        os.symlink(os.path.join(REPO, name), tmp_path / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("path", _blocks_of({"python"}))
def test_python_blocks_run(path, workdir):
    """In a process of the page's own, as a reader runs them: a block that registers a
    feature (extending.md) must not leak it into the tests that follow."""
    items = [(f"{_id(path)}:{line}", text) for line, lang, text in blocks(path) if lang == "python"]
    done = _in_own_process("run_python", items, workdir, dict(os.environ))
    assert done.returncode == 0, done.stderr[-3000:]


def run_python(items: list[tuple[str, str]]) -> None:
    """Run the (where, text) blocks of one page in order, in one namespace."""
    page = types.ModuleType("drake_vs_docs_page")      # a module, as a dataclass needs one
    sys.modules[page.__name__] = page
    namespace = page.__dict__
    namespace["REPO"] = REPO
    for where, text in items:
        try:
            exec(compile(text, where, "exec"), namespace)
        except Exception as ex:  # noqa: BLE001 - the page and line are the message
            raise AssertionError(f"{where}: the block raised {type(ex).__name__}: {ex}") from ex


def _in_own_process(function: str, items, workdir, env) -> subprocess.CompletedProcess:
    """``function(items)`` of this module in a fresh interpreter, in ``workdir``."""
    with open(workdir / f"{function}.json", "w", encoding="utf-8") as f:
        json.dump(items, f)
    code = ("import json, runpy, sys; m = runpy.run_path(sys.argv[1]); "
            f"m[{function!r}](json.load(open(sys.argv[2])))")
    return subprocess.run([sys.executable, "-c", code, __file__, str(workdir / f"{function}.json")],
                          capture_output=True, text=True, env=env, cwd=workdir, timeout=600)


@pytest.mark.parametrize("path", _blocks_of({"toml"}))
def test_toml_blocks_parse(path):
    for line, lang, text in blocks(path):
        if lang == "toml":
            try:
                tomllib.loads(text)
            except tomllib.TOMLDecodeError as ex:
                raise AssertionError(f"{_id(path)}:{line}: {ex}") from None


# --- shell commands --------------------------------------------------------------------------

def commands(lang: str, text: str) -> list[str]:
    """The commands of a console (``$ `` lines) or bash block, continuations joined."""
    out, current = [], None
    for raw in text.split("\n"):
        line = raw.rstrip()
        if current is not None:
            current += " " + line.strip()
        elif lang == "console":
            if not line.startswith("$ "):
                continue
            current = line[2:].strip()
        else:
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            current = line.strip()
        if current.endswith("\\"):
            current = current[:-1].rstrip()
            continue
        out.append(current)
        current = None
    return out


def _parts(command: str) -> tuple[list[list[str]], str]:
    """The ``&&``-joined simple commands of a line and its trailing comment."""
    code, _, comment = command.partition(" #")
    return [shlex.split(p) for p in code.split("&&") if p.strip()], comment.strip()


def _extras() -> set[str]:
    with open(os.path.join(REPO, "pyproject.toml"), "rb") as f:
        return set(tomllib.load(f)["project"]["optional-dependencies"])


def _check_pip(argv: list[str], where: str) -> None:
    assert "install" in argv, f"{where}: pip {' '.join(argv[1:])}: only pip install is documented"
    extras = _extras()
    for arg in argv:
        m = re.fullmatch(r"(?:\.|drake-vs)?\[(.*)\]", arg.strip("'\""))
        if m:
            unknown = set(filter(None, m.group(1).split(","))) - extras
            assert not unknown, f"{where}: pip install names extras pyproject.toml lacks: {sorted(unknown)}"


def shell_steps(path: str):
    """(where, argv, expected exit or None (not run), note) of every documented command;
    raises for a command no rule covers."""
    for line, lang, text in blocks(path):
        if lang not in ("console", "bash", "sh", "shell"):
            continue
        for command in commands(lang, text):
            where = f"{_id(path)}:{line}: {command}"
            parts, comment = _parts(command)
            m = re.fullmatch(r"exit (\d+)", comment)
            expected = int(m.group(1)) if m else 0
            not_run = comment.startswith("not run:")
            for argv in parts:
                tool = os.path.basename(argv[0])
                if tool == "drake-vs":
                    yield where, argv[1:], None if not_run else expected
                elif tool == "pip" or (tool.startswith("python") and argv[1:3] == ["-m", "pip"]):
                    _check_pip(argv if tool == "pip" else argv[2:], where)
                elif tool.startswith("python") and len(argv) > 2 and argv[1] == "-m" \
                        and argv[2] in ("pytest", "venv"):
                    continue
                elif tool.startswith("python") and len(argv) > 1 and argv[1].endswith(".py"):
                    # a benchmark or a design script (minutes; its figures are in RESULTS.md)
                    assert os.path.exists(os.path.join(REPO, argv[1])), f"{where}: no file {argv[1]}"
                elif tool in CI_COMMANDS:
                    continue
                else:
                    raise AssertionError(f"{where}: no rule checks the command {tool!r}")


def local_installs(path: str) -> list[str]:
    """The local folders a page pip-installs (a worked plugin), relative to the repository."""
    out = []
    for line, lang, text in blocks(path):
        if lang in ("console", "bash", "sh", "shell"):
            for command in commands(lang, text):
                for argv in _parts(command)[0]:
                    if os.path.basename(argv[0]) == "pip" and "install" in argv:
                        out += [a for a in argv[argv.index("install") + 1:]
                                if not a.startswith(("-", ".")) and os.path.isdir(os.path.join(REPO, a))]
    return out


def site_with(path: str, folder) -> dict:
    """The environment of a page's commands: its local packages installed into ``folder``."""
    env = dict(os.environ, DRAKE_VS_DEBUG="")
    packages = local_installs(path)
    if packages:
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                        str(folder), *(os.path.join(REPO, p) for p in packages)], check=True,
                       capture_output=True)
        env["PYTHONPATH"] = str(folder)
    return env


def _drake_vs() -> list[str]:
    exe = os.path.join(os.path.dirname(sys.executable), "drake-vs")
    return [exe] if os.path.exists(exe) else [shutil.which("drake-vs") or "drake-vs"]


@pytest.mark.parametrize("path", _blocks_of({"console", "bash", "sh", "shell"}))
def test_shell_commands_are_known_and_parse(path):
    from drake_vs.app.cli import build_parser
    for where, argv, _ in shell_steps(path):
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as ex:
            if argv in (["--help"], ["--version"]) or "--help" in argv:
                continue
            raise AssertionError(f"{where}: drake-vs's parser refuses it (exit {ex.code})") from None
        scenario = getattr(args, "scenario", None) or getattr(args, "campaign", None)
        if scenario:
            assert os.path.exists(os.path.join(REPO, scenario)), f"{where}: no file {scenario}"


OUTPUT_FLAGS = ("--out", "--record", "--rosbag")


def golden_exits() -> dict[tuple, int]:
    """argv -> exit code of every shipped scenario's header command, which
    tests/app/test_scenario_headers.py runs (and whose results it pins)."""
    with open(os.path.join(REPO, "tests", "app", "golden_summaries.json"), encoding="utf-8") as f:
        scenarios = json.load(f)["scenarios"]
    out = {}
    for entry in scenarios.values():
        for c in entry["commands"]:
            argv = shlex.split(c["command"])
            if argv[0] == "drake-vs":
                out[tuple(argv[1:])] = c["exit_code"]
    return out


def run_plan(steps, golden: dict) -> list[tuple[str, list[str], int, bool]]:
    """(where, argv, expected exit, run it) of a page's commands.  A command that is a golden
    header command is run by the golden test already: its stated exit is checked against
    the golden one and it is not run again -- unless a later command that runs reads what it
    writes (its --out / --record / --rosbag path), or it trains a model (a later run's
    scenario reads it)."""
    plan, read_later = [], []
    for where, argv, expected in reversed([s for s in steps if s[2] is not None]):
        outputs = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in OUTPUT_FLAGS]
        needed = any(item == o or item.startswith(o.rstrip("/") + "/") for o in outputs for item in read_later)
        run = tuple(argv) not in golden or needed or (argv[0] == "train" and bool(read_later))
        if run:
            read_later += [a for a in argv if not a.startswith("-")]
        plan.append((where, argv, expected, run))
    return plan[::-1]


def test_the_run_plan_keeps_what_a_later_command_reads():
    golden = {("run", "a.yaml", "--out", "runs/a"): 0, ("run", "b.yaml", "--record", "runs/b.mcap"): 0,
              ("train", "m.yaml", "--out", "runs/m"): 0}
    steps = [("p:1", ["run", "a.yaml", "--out", "runs/a"], 0),
             ("p:2", ["run", "b.yaml", "--record", "runs/b.mcap"], 0),
             ("p:3", ["train", "m.yaml", "--out", "runs/m"], 0),
             ("p:4", ["replay", "runs/b.mcap", "--out", "runs/r"], 0)]
    assert [run for *_, run in run_plan(steps, golden)] == [False, True, True, True]
    assert [run for *_, run in run_plan(steps[:1], golden)] == [False]


@pytest.mark.slow
@pytest.mark.parametrize("path", _blocks_of({"console", "bash", "sh", "shell"}))
def test_drake_vs_commands_run(path, workdir):
    env = site_with(path, workdir / "site")
    golden = golden_exits()
    for where, argv, expected, run in run_plan(list(shell_steps(path)), golden):
        if not run:
            assert golden[tuple(argv)] == expected, (
                f"{where}: the page says exit {expected}, its golden run (tests/app/test_scenario_headers.py) "
                f"exits {golden[tuple(argv)]}")
            continue
        done = subprocess.run(_drake_vs() + argv, cwd=workdir, capture_output=True, text=True,
                              timeout=900, env=env)
        assert done.returncode == expected, (
            f"{where}: exit {done.returncode}, the page says {expected}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")


# --- YAML ----------------------------------------------------------------------------------

def _yaml_kind(tree) -> str:
    if not isinstance(tree, dict):
        return "other"
    if "parameters" in tree and "scenario" in tree:
        return "campaign"
    if "name" in tree or ("initial" in tree and "goal" in tree):
        return "scenario"
    from drake_vs.app.scenario.schema import Scenario
    import dataclasses
    if set(tree) <= {f.name for f in dataclasses.fields(Scenario)}:
        return "fragment"
    return "other"


def check_yaml(items: list[tuple[str, str]]) -> None:
    """Load each (where, text) YAML block by its kind (the module docstring's rules)."""
    from drake_vs.app.campaign.schema import parse_campaign
    from drake_vs.app.scenario import loader, read_tree, schema
    from drake_vs.app.scenario.ranges import check_ranges
    schema.refresh_extensions()
    for where, text in items:
        tree = read_tree(text, where)
        kind = _yaml_kind(tree)
        try:
            if kind == "scenario":
                loader.parse_scenario(text, where)
            elif kind == "fragment":
                loader._check(tree, schema.Scenario, "")
                check_ranges(loader.construct(tree, schema.Scenario))
            elif kind == "campaign":
                parse_campaign(text, os.path.join(REPO, "diagrams"), where)
        except Exception as ex:  # noqa: BLE001
            raise AssertionError(f"{where}: a {kind} block that does not load: {ex}") from ex


@pytest.mark.parametrize("path", _blocks_of({"yaml"}))
def test_yaml_blocks_load(path, workdir):
    items = [(f"{_id(path)}:{line}", text) for line, lang, text in blocks(path) if lang == "yaml"]
    if not local_installs(path):
        check_yaml(items)
        return
    # the page's plugin registers its tags: checked in a process of its own
    done = _in_own_process("check_yaml", items, workdir, site_with(path, workdir / "site"))
    assert done.returncode == 0, done.stderr[-3000:]
