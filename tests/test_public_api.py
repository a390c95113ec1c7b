"""The public scripting API (``drake_vs.__all__``, :mod:`drake_vs.api`): what the tutorial and
the examples may import, that every public name is there and documented, that ``import
drake_vs`` stays cheap, and a short script that uses nothing else.

Public: ``import drake_vs``, ``from drake_vs import NAME`` and ``drake_vs.NAME...`` with NAME
in ``drake_vs.__all__`` (and the attributes of those, e.g. ``drake_vs.config.AdaptiveGain``,
``drake_vs.stability.max_stable_gain_closed_form``).  A plugin package (examples/plugin) may
also use the plugin API, :mod:`drake_vs.extend`.  Everything else (``drake_vs.app``,
``drake_vs.core``, ...) is internal.
"""
import ast
import copy
import importlib.util
import inspect
import os
import pathlib
import re
import subprocess
import sys

import pytest

import drake_vs
from support import ROOT, scenario_path

EXAMPLES = pathlib.Path(ROOT) / "examples"
PLUGINS = [EXAMPLES / "plugin"]                     # plugin packages: drake_vs.extend allowed too
#: build artifacts of ``pip install examples/plugin`` (gitignored), not sources
SKIP_DIRS = {"build", "__pycache__", ".ipynb_checkpoints"}
PLUGIN_API = "drake_vs.extend"


# ---- (a) the tutorial and the examples import only public names -------------------------------

def _public_names(allowed_modules: tuple[str, ...]) -> dict[str, set[str]]:
    """module -> the names a ``from MODULE import ...`` may take."""
    names = {"drake_vs": set(drake_vs.__all__)}
    for module in allowed_modules:
        names[module] = set(importlib.import_module(module).__all__)
    return names


def _is_ours(module: str) -> bool:
    return module == "drake_vs" or module.startswith("drake_vs.")


def private_imports(source: str, allowed_modules: tuple[str, ...] = ()) -> list[tuple[int, str]]:
    """(line, dotted name) of each use of drake-vs beyond its public API in ``source``:
    imports of its internal modules (``import``, ``from ... import``, ``importlib.import_module``
    / ``__import__`` of a literal name), names not in ``drake_vs.__all__`` taken from the package
    (``from drake_vs import x``, ``drake_vs.x``), and private (``_x``) attributes of public
    ones.  ``allowed_modules``: modules also public here (a plugin's ``drake_vs.extend``)."""
    public = _public_names(allowed_modules)
    tree = ast.parse(source)
    found: list[tuple[int, str]] = []
    aliases: set[str] = set()            # local names bound to the drake_vs package itself

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if not _is_ours(a.name):
                    continue
                if not a.name in public:
                    found.append((node.lineno, a.name))
                elif a.asname is None or a.name == "drake_vs":
                    aliases.add(a.asname or "drake_vs")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and _is_ours(node.module):
            if not node.module in public:
                found.append((node.lineno, node.module))
                continue
            for a in node.names:
                if a.name != "*" and a.name not in public[node.module]:
                    found.append((node.lineno, f"{node.module}.{a.name}"))
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str) and _is_ours(node.args[0].value):
            f = node.func
            called = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if called in ("import_module", "__import__") and not node.args[0].value in public:
                found.append((node.lineno, node.args[0].value))

    allowed_sub = {m.split(".", 1)[1] for m in allowed_modules}
    inner_nodes = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    for node in ast.walk(tree):
        # each outermost attribute chain rooted at the package: drake_vs.a.b.c
        if not isinstance(node, ast.Attribute) or id(node) in inner_nodes:
            continue
        chain, inner = [], node
        while isinstance(inner, ast.Attribute):
            chain.append(inner.attr)
            inner = inner.value
        if not (isinstance(inner, ast.Name) and inner.id in aliases):
            continue
        chain.reverse()
        first = chain[0]
        dotted = ".".join(["drake_vs", *chain])
        if first.startswith("__") and first.endswith("__"):
            continue                                    # __version__, __all__, ...
        if first not in drake_vs.__all__ and first not in allowed_sub:
            found.append((node.lineno, dotted))
        elif any(part.startswith("_") and not part.startswith("__") for part in chain[1:]):
            found.append((node.lineno, dotted))
    return sorted(set(found))


def test_the_import_rule_can_fail():
    src = ("import os\n"
           "import drake_vs\n"
           "from drake_vs.app.runner import run\n"
           "import drake_vs.core.se3\n"
           "from drake_vs import run, simulate\n"
           "from drake_vs import builders\n"
           "x = drake_vs.app.builders.make_diagram\n"
           "y = drake_vs.config.AdaptiveGain\n"
           "z = drake_vs.stability._check_d\n"
           "import importlib\n"
           "m = importlib.import_module('drake_vs.diagrams.simulation')\n"
           "from drake_vs.extend import Feature\n")
    assert private_imports(src) == [(3, "drake_vs.app.runner"), (4, "drake_vs.core.se3"),
                                    (6, "drake_vs.builders"), (7, "drake_vs.app.builders.make_diagram"),
                                    (9, "drake_vs.stability._check_d"), (11, "drake_vs.diagrams.simulation"),
                                    (12, "drake_vs.extend")]
    # a plugin may use the plugin API, and only its public names
    plugin = "from drake_vs.extend import Feature, bounded\nfrom drake_vs.extend import Range, _x\n"
    assert private_imports(plugin, (PLUGIN_API,)) == [(2, "drake_vs.extend._x")]


def _generator():
    spec = importlib.util.spec_from_file_location("make_tutorial", os.path.join(ROOT, "tutorials", "make_tutorial.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _sources():
    """(where, source, allowed modules) of the tutorial's code cells and examples/**.py."""
    cells = [c for c in _generator().build().cells if c.cell_type == "code"]
    assert cells, "the tutorial has no code cells"
    for i, cell in enumerate(cells):
        yield f"tutorials/make_tutorial.py code cell {i}", cell.source, ()
    files = [p for p in sorted(EXAMPLES.rglob("*.py"))
             if not any(part in SKIP_DIRS or part.endswith(".egg-info")
                        for part in p.relative_to(EXAMPLES).parts[:-1])]
    assert files, "no examples/**/*.py found"
    for path in files:
        plugin = any(path.is_relative_to(p) for p in PLUGINS)
        yield str(path.relative_to(ROOT)), path.read_text(encoding="utf-8"), (PLUGIN_API,) if plugin else ()


def test_tutorial_and_examples_use_only_public_names():
    offending = [f"{where}, line {line}: {name}" for where, source, allowed in _sources()
                 for line, name in private_imports(source, allowed)]
    assert offending == [], "use the public API (drake_vs.__all__; plugins: drake_vs.extend):\n" + "\n".join(offending)


# ---- (b) every public name resolves and is documented; import drake_vs is cheap ---------------

#: public functions whose docstring does not (yet) say what they return, in words: drake_vs/api.py
#: is not this test's to edit; remove a name once its docstring says "Returns ..."
DOCSTRING_GAPS = set()


def test_all_is_the_api_modules():
    from drake_vs import api
    assert sorted(drake_vs.__all__) == sorted(api.__all__)
    assert len(set(drake_vs.__all__)) == len(drake_vs.__all__)
    assert set(drake_vs.__all__) <= set(dir(drake_vs))


def _doc_problem(name: str) -> str | None:
    """Why the docstring of public ``name`` is not enough, or None."""
    obj = getattr(drake_vs, name)
    doc = obj.__doc__                         # its own, not one inherited through getdoc
    if inspect.isclass(obj) and doc and doc.startswith(f"{obj.__name__}("):
        return "only the signature dataclasses generate"
    if not doc or not re.search(r"\w.*[.?]", doc, re.S):
        return "no docstring of at least one sentence"
    if inspect.ismodule(obj) or inspect.isclass(obj):
        return None
    if not callable(obj):
        return f"neither a function, a class nor a module: {type(obj)}"
    if not re.search(r"\breturn", doc, re.I):
        return "does not say what it returns"
    return None


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(
    strict=True, reason="docstring gap in drake_vs/api.py")) if n in DOCSTRING_GAPS else n
    for n in drake_vs.__all__])
def test_public_name_resolves_and_is_documented(name):
    obj = getattr(drake_vs, name)
    assert obj is not None
    problem = _doc_problem(name)
    assert problem is None, f"drake_vs.{name}: {problem}"


def test_import_drake_vs_does_not_import_pydrake():
    code = "import drake_vs, sys; assert 'pydrake' not in sys.modules, 'import drake_vs imported pydrake'"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr


# ---- (c) a script that uses only public names -------------------------------------------------

@pytest.fixture(scope="module")
def four_points_public():
    return drake_vs.load_scenario(scenario_path("ibvs_four_points.yaml"))


def test_script_run_and_simulate(four_points_public):
    result = drake_vs.run(copy.deepcopy(four_points_public))       # no out_dir: nothing written
    assert isinstance(result, drake_vs.RunResult)
    assert result.summary["status"] == "converged" and result.exit_code == 0
    assert result.summary["steps_to_threshold"] == 270
    assert result.files == []
    assert result.log["pixel_error_norm"][-1] == pytest.approx(result.summary["final_pixel_error_norm"])

    scenario = copy.deepcopy(four_points_public)
    sim = drake_vs.simulate(drake_vs.build_diagram(scenario), scenario)
    assert sim.status == result.status


def test_script_bad_scenario_text_names_the_key():
    with open(scenario_path("ibvs_four_points.yaml"), encoding="utf-8") as f:
        text = f.read()
    assert "gain: !ConstantGain {value: 0.5}" in text
    with pytest.raises(drake_vs.ScenarioError, match=r"servo\.gian: unknown key"):
        drake_vs.parse_scenario(text.replace("gain: !ConstantGain", "gian: !ConstantGain"))
    with pytest.raises(drake_vs.ScenarioError, match=r"servo\.gain\.value: must be in"):
        drake_vs.parse_scenario(text.replace("{value: 0.5}", "{value: -0.5}"))
    with pytest.raises(drake_vs.ScenarioError, match=r"stop\.max_steps"):
        drake_vs.parse_scenario(text, overrides=["stop.max_steps=lots"])
