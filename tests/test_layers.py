"""The package's layers (docs/extending.md, "The package's layers"): a module imports only its own layer or lower
ones, and the module import graph (function-level imports included) has no cycle; perception
imports no Drake scene building (pydrake.geometry, .multibody, .systems).

Inside the app layer: ``app/scenario/`` (it reads configuration, builds nothing) imports
nothing of the app but itself and ``app/errors.py``; ``app/output/`` (the files a run writes)
imports nothing from ``app/campaign/`` or the command modules; ``app/`` keeps at most
:data:`MAX_FLAT_APP_MODULES` flat modules.  The imports that break these rules today are listed
one by one in :data:`KNOWN_APP_VIOLATIONS`, to be removed.

An import below a module's top level (inside a function, a method or a class body) is of an
optional heavy dependency (:data:`LAZY_DEPENDENCIES`) or listed, with its reason, in
:data:`KNOWN_LAZY_IMPORTS`; every other import is at the top of its module."""
import ast
import pathlib
import tomllib

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "drake_vs"
LAYERS = ("core", "perception", "systems", "diagrams", "app", "api")
#: the public facades at the package top, by the layer they stand in: the plugin API
#: (drake_vs.extend: the math, the registries, the image measurements and the depth
#: sources' base, nothing above diagrams) and the scripting API (drake_vs.api, above the
#: app: nothing imports it)
FACADES = {"extend": "diagrams", "api": "api"}

# --- inside the app layer ----------------------------------------------------------------------
APP = "drake_vs.app"
SCENARIO, OUTPUT, CAMPAIGN = f"{APP}.scenario", f"{APP}.output", f"{APP}.campaign"
# what app/scenario/ may import from the app: itself and the error type
SCENARIO_MAY_IMPORT = (SCENARIO, f"{APP}.errors")
# the command modules (a subcommand of the CLI each, and the CLI); with app/campaign/, what
# app/output/ must not import
COMMANDS = tuple(f"{APP}.{m}" for m in ("cli", "entry", "runner", "compare", "train", "latency",
                                         "calibrate_camera", "calibrate_hand_eye"))
MAX_FLAT_APP_MODULES = 15          # app/*.py, __init__.py included
# Known violations, to be removed (not a precedent): (module, where, imported module), one entry
# per function that holds the import.  The scenario loader's checks build a camera, the robot's
# joint limits and the photometric panel through the builders (imported inside the functions).
KNOWN_APP_VIOLATIONS = {
    (f"{SCENARIO}.loader", "_validate_camera_model", f"{APP}.builders"),   # builders.make_law_camera
    (f"{SCENARIO}.loader", "validate", f"{APP}.builders"),                 # make_camera, check_geometry, ...
    (f"{SCENARIO}.loader", "validate", f"{APP}.photometric_setup"),        # photometric_setup.check
    (f"{SCENARIO}.loader", "_validate_robot", f"{APP}.builders"),          # builders.robot_joint_limits
}


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(module: str) -> int:
    parts = module.split(".")
    layer = FACADES.get(parts[1], parts[1]) if len(parts) >= 2 else None
    if layer not in LAYERS:
        return -1 if module == "drake_vs" else len(LAYERS)   # the package root; models data
    return LAYERS.index(layer)


def _imported(node: ast.AST, package: str, ours: bool = True) -> set[str]:
    """The drake_vs modules one ``import`` / ``from ... import`` statement imports (``ours``
    False: every module, ``from a.b import c`` of another package naming a.b)."""
    found = set()
    if isinstance(node, ast.Import):
        found |= {a.name for a in node.names if not ours or a.name.split(".")[0] == "drake_vs"}
    elif isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
            base = ".".join(anchor + ([base] if base else []))
        if base.split(".")[0] != "drake_vs":
            return found if ours else {base}
        for a in node.names:        # "from drake_vs.core import se3" imports drake_vs.core.se3
            sub = f"{base}.{a.name}"
            found.add(sub if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists()
                      or (PACKAGE.parent / sub.replace(".", "/")).is_dir() else base)
    return found


def _package_of(module: str, is_package: bool) -> str:
    return module if is_package else module.rpartition(".")[0]


def imports_of(source: str, module: str, is_package: bool) -> set[str]:
    """drake_vs modules imported anywhere in ``source`` (absolute or relative)."""
    found = set()
    package = _package_of(module, is_package)
    for node in ast.walk(ast.parse(source)):
        found |= _imported(node, package)
    return found


def import_sites(source: str, module: str, is_package: bool, ours: bool = True) -> set[tuple[str, str]]:
    """(where, imported module) for each drake_vs import in ``source`` (``ours`` False: each
    import): ``where`` is the enclosing function or class (``Outer.inner``), or ``<module>`` for
    a top-level import (one under a top-level ``if`` or ``try`` included)."""
    package = _package_of(module, is_package)
    found = set()

    def visit(node, where):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                visit(child, child.name if where == "<module>" else f"{where}.{child.name}")
            else:
                found.update((where, i) for i in _imported(child, package, ours))
                visit(child, where)

    visit(ast.parse(source), "<module>")
    return found


def import_graph(root: pathlib.Path = PACKAGE) -> dict[str, set[str]]:
    graph = {}
    for path in sorted(root.rglob("*.py")):
        name = module_name(path)
        graph[name] = imports_of(path.read_text(encoding="utf-8"), name, path.name == "__init__.py")
    return graph


def package_import_sites(root: pathlib.Path = PACKAGE, ours: bool = True) -> set[tuple[str, str, str]]:
    """(module, where, imported module) for every drake_vs import (``ours`` False: every import)
    in the package (see :func:`import_sites`)."""
    sites = set()
    for path in sorted(root.rglob("*.py")):
        name = module_name(path)
        sites |= {(name, where, i) for where, i in
                  import_sites(path.read_text(encoding="utf-8"), name, path.name == "__init__.py", ours)}
    return sites


def app_import_sites(root: pathlib.Path = PACKAGE) -> set[tuple[str, str, str]]:
    """(module, where, imported module) for every import inside the app layer of app modules."""
    return {s for s in package_import_sites(root) if _in(s[0], APP) and _in(s[2], APP)}


def upward_imports(graph) -> list[str]:
    return [f"{m} (layer {LAYERS[layer_of(m)]}) imports {i} (layer {LAYERS[layer_of(i)]})"
            for m, deps in graph.items() for i in sorted(deps)
            if layer_of(m) >= 0 and layer_of(i) > layer_of(m) and layer_of(i) < len(LAYERS)]


def cycles(graph) -> list[list[str]]:
    """Every cycle found by a depth-first search (each reported once, by its first node)."""
    found, state = [], {}

    def visit(node, stack):
        state[node] = "open"
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if dep not in graph:
                continue
            if state.get(dep) == "open":
                found.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, stack)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    return found


def test_every_module_is_in_a_layer():
    loose = [m for m in import_graph() if m != "drake_vs" and layer_of(m) >= len(LAYERS)]
    assert not loose, f"modules outside the layer packages {LAYERS}: {loose}"


def test_no_upward_import():
    assert upward_imports(import_graph()) == []


def test_no_import_cycle():
    assert cycles(import_graph()) == []


def test_the_check_fails_on_an_upward_and_a_circular_import(tmp_path):
    """The checks above can fail: a copy of the package with one core module importing the app,
    and a systems module importing a core module that imports it back."""
    graph = import_graph()
    graph["drake_vs.core.camera"] = graph["drake_vs.core.camera"] | {"drake_vs.app.runner"}
    assert any("drake_vs.core.camera (layer core) imports drake_vs.app.runner" in v
               for v in upward_imports(graph))
    graph = import_graph()
    graph["drake_vs.core.task"] = graph["drake_vs.core.task"] | {"drake_vs.core.gain"}
    graph["drake_vs.core.gain"] = graph["drake_vs.core.gain"] | {"drake_vs.core.task"}
    assert cycles(graph)
    # and from real source text, relative imports included
    src = "from ..app import runner\nfrom drake_vs.diagrams.simulation import simulate\n"
    deps = imports_of(src, "drake_vs.core.camera", False)
    assert {"drake_vs.app.runner", "drake_vs.diagrams.simulation"} <= deps


def app_rule_breaks(sites) -> list[str]:
    """The imports of ``sites`` (:func:`app_import_sites`) that break the app's internal rules."""
    breaks = []
    for module, where, imported in sorted(sites):
        if _in(module, SCENARIO) and not any(_in(imported, p) for p in SCENARIO_MAY_IMPORT):
            breaks.append(f"{module} ({where}) imports {imported}: app/scenario/ reads configuration "
                          f"and imports only {SCENARIO_MAY_IMPORT} from the app")
        if _in(module, OUTPUT) and (_in(imported, CAMPAIGN) or any(_in(imported, c) for c in COMMANDS)):
            breaks.append(f"{module} ({where}) imports {imported}: app/output/ imports no campaign "
                          f"or command module")
    return breaks


def test_app_subpackages_keep_their_import_rules():
    sites = app_import_sites()
    assert app_rule_breaks(sites - KNOWN_APP_VIOLATIONS) == []


def test_the_known_app_violations_are_still_there():
    """An entry that no longer matches an import is stale: remove it from the list."""
    assert KNOWN_APP_VIOLATIONS - app_import_sites() == set()


def test_app_keeps_few_flat_modules():
    flat = sorted(p.name for p in (PACKAGE / "app").glob("*.py"))
    assert len(flat) <= MAX_FLAT_APP_MODULES, \
        f"{len(flat)} modules directly in drake_vs/app (at most {MAX_FLAT_APP_MODULES}): put new ones in a subpackage: {flat}"


def test_the_app_rules_can_fail():
    """An output module importing the campaign command or the runner, and the scenario loader
    importing the builders outside the listed functions, are reported."""
    sites = app_import_sites() | {(f"{OUTPUT}.plots", "<module>", f"{CAMPAIGN}.command"),
                                  (f"{OUTPUT}.report", "write_report", f"{APP}.runner"),
                                  (f"{SCENARIO}.loader", "load_scenario", f"{APP}.builders"),
                                  (f"{SCENARIO}.schema", "<module>", f"{OUTPUT}.folder")}
    breaks = app_rule_breaks(sites - KNOWN_APP_VIOLATIONS)
    assert len(breaks) == 4, breaks
    assert any(b.startswith(f"{SCENARIO}.loader (load_scenario) imports {APP}.builders") for b in breaks)
    # and from real source text: the function that holds a lazy import is named
    src = "import os\ndef f():\n    from drake_vs.app import builders\nclass C:\n    def g(self):\n" \
          "        from ..output import folder\n"
    assert import_sites(src, f"{SCENARIO}.loader", False) == {("f", f"{APP}.builders"),
                                                              ("C.g", f"{OUTPUT}.folder")}


# --- imports inside functions ------------------------------------------------------------------
#: the optional heavy dependencies, pyproject.toml's extras ``campaign`` (dask[distributed],
#: pandas, pyarrow) and ``learned`` (torch): imported only inside the functions that use them, so
#: that without the extra everything else runs (test_the_lazy_dependencies_are_the_extras)
LAZY_DEPENDENCIES = ("dask", "distributed", "pandas", "pyarrow", "torch", "foxglove", "mcap", "mcap_ros2", "rosbags",
                     "skimage")
#: an extra's distribution whose import name differs
DISTRIBUTION_MODULES = {"foxglove-sdk": "foxglove", "mcap-ros2-support": "mcap_ros2", "scikit-image": "skimage"}
#: the other imports inside a function: (module, where, imported module or a package of it),
#: each with its reason.  ``drake-vs --help`` imports the CLI and the modules its parser is built
#: from (calibrate_camera, calibrate_hand_eye, campaign.command, train, and through them the
#: builders and the diagrams: pydrake, OpenCV; ~0.4 s): what only a command needs (a run, the
#: plots, scipy's optimizers, python-control) is imported where that command needs it.
KNOWN_LAZY_IMPORTS = KNOWN_APP_VIOLATIONS | {   # the scenario loader's, above: an import cycle
    # the console script: a Ctrl-C while the package imports ends with exit code 130, no traceback
    (f"{APP}.entry", "main", f"{APP}.cli"),
    # each command's own modules, off the path of drake-vs --help (the times measured on top of it)
    (f"{APP}.cli", "_cmd_run", f"{APP}.runner"),                          # +0.44 s (matplotlib, the plots)
    (f"{APP}.cli", "_cmd_compare", f"{APP}.compare"),                     # +0.46 s (the runner)
    (f"{APP}.cli", "_cmd_analyze", f"{APP}.latency"),                     # +0.21 s (scipy.optimize)
    (f"{APP}.cli", "_cmd_analyze", f"{OUTPUT}.stability_plots"),          # +0.65 s (matplotlib, scipy)
    (f"{APP}.cli", "_cmd_analyze", "drake_vs.core.stability"),            # +0.56 s (scipy.optimize, .signal)
    (f"{CAMPAIGN}.command", "run_one", f"{APP}.runner"),                  # +0.44 s
    (f"{CAMPAIGN}.command", "run_campaign", f"{CAMPAIGN}.plots"),         # matplotlib, +0.14 s
    (f"{APP}.calibrate_camera", "plot_coverage", "matplotlib"),           # +0.14 s
    (f"{APP}.train", "plot_training", "matplotlib"),                      # +0.14 s
    (f"{CAMPAIGN}.summary", "success_interval", "scipy.stats"),           # +0.42 s
    (f"{APP}.builders", "make_feature_filter", "drake_vs.core.feature_filter"),          # scipy.linalg, +0.12 s
    ("drake_vs.diagrams.servo", "AddFeatureFilter", "drake_vs.systems.feature_filter"),  # the same
    ("drake_vs.perception.line_detection", "match_lines", "scipy.optimize"),             # +0.2 s
    # python-control (0.7 s, with matplotlib) is for the cross-checks and plots only: importing
    # drake_vs.core.stability loads neither (tests/core/test_stability.py)
    ("drake_vs.core.stability", "python_control", "control"),
}


def function_import_sites(root: pathlib.Path = PACKAGE) -> set[tuple[str, str, str]]:
    """(module, where, imported module) for every import below a module's top level."""
    return {s for s in package_import_sites(root, ours=False) if s[1] != "<module>"}


def _listed(site, entry) -> bool:
    return site[:2] == entry[:2] and _in(site[2], entry[2])


def lazy_import_breaks(sites, known=KNOWN_LAZY_IMPORTS) -> list[str]:
    """The imports of ``sites`` (:func:`function_import_sites`) that break the rule."""
    return [f"{module} ({where}) imports {imported} inside a function: import it at the top of the "
            f"module (or list it, with its reason, in KNOWN_LAZY_IMPORTS)"
            for module, where, imported in sorted(sites)
            if not any(_in(imported, d) for d in LAZY_DEPENDENCIES)
            and not any(_listed((module, where, imported), e) for e in known)]


def stale_lazy_imports(sites, known=KNOWN_LAZY_IMPORTS) -> list[tuple[str, str, str]]:
    """The entries of ``known`` that match no import of ``sites``."""
    return sorted(e for e in known if not any(_listed(s, e) for s in sites))


def test_imports_inside_functions_are_optional_dependencies_or_listed():
    assert lazy_import_breaks(function_import_sites()) == []


def test_the_known_lazy_imports_are_still_there():
    """An entry that no longer matches an import is stale: remove it from the list."""
    assert stale_lazy_imports(function_import_sites()) == []


def test_the_lazy_dependencies_are_the_extras():
    extras = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text(encoding="utf-8"))
    requirements = [r for e in ("campaign", "learned", "interop", "protocols")
                    for r in extras["project"]["optional-dependencies"][e]]
    modules = set()
    for r in requirements:          # "dask[distributed]>=2024.8": dask and distributed
        name, _, rest = r.partition("[")
        name = name.split(">")[0].split("=")[0].split("<")[0].strip()
        modules |= {DISTRIBUTION_MODULES.get(name, name)} | ({rest.split("]")[0]} if rest else set())
    assert sorted(modules) == sorted(LAZY_DEPENDENCIES)


def test_the_lazy_import_rule_can_fail():
    """A function-level import of numpy is refused, of an optional dependency taken, of a listed
    module taken only in the listed function; an entry matching no import is reported."""
    src = ("import os\ndef f():\n    import numpy\n    from torch.func import jacrev\n"
           "class C:\n    import math\n    def g(self):\n        from .output import plots\n"
           "def _cmd_run(args):\n    from drake_vs.app import runner\n    import matplotlib.pyplot as plt\n")
    sites = {(f"{APP}.cli", where, i) for where, i in import_sites(src, f"{APP}.cli", False, ours=False)}
    assert sites == {(f"{APP}.cli", "<module>", "os"), (f"{APP}.cli", "f", "numpy"),
                     (f"{APP}.cli", "f", "torch.func"), (f"{APP}.cli", "C", "math"),
                     (f"{APP}.cli", "C.g", f"{OUTPUT}.plots"), (f"{APP}.cli", "_cmd_run", f"{APP}.runner"),
                     (f"{APP}.cli", "_cmd_run", "matplotlib.pyplot")}
    breaks = lazy_import_breaks({s for s in sites if s[1] != "<module>"})
    assert [b.split(" inside")[0] for b in breaks] == [
        f"{APP}.cli (C) imports math", f"{APP}.cli (C.g) imports {OUTPUT}.plots",
        f"{APP}.cli (_cmd_run) imports matplotlib.pyplot", f"{APP}.cli (f) imports numpy"]
    # a stale entry: the package without the runner import of cli._cmd_run
    gone = (f"{APP}.cli", "_cmd_run", f"{APP}.runner")
    assert stale_lazy_imports(function_import_sites() - {gone}) == [gone]
    assert stale_lazy_imports(function_import_sites() | {gone}) == []


# --- perception builds no scene ----------------------------------------------------------------
#: what no module under drake_vs/perception imports (function-level imports included):
#: perception measures images and computes geometry; registering geometry, bodies or visuals
#: (SceneGraph, MultibodyPlant: drake_vs/diagrams/scene.py) and Drake systems are the upper
#: layers'.  Direct imports only: perception's core imports reach pydrake.multibody.math
#: (core.se3's SpatialVelocity) and pydrake.systems.sensors (core.camera's CameraInfo).
PERCEPTION_MAY_NOT_IMPORT = ("pydrake.geometry", "pydrake.multibody", "pydrake.systems")


def pydrake_imports(source: str) -> set[str]:
    """The pydrake modules an ``import`` / ``from ... import`` anywhere in ``source`` names
    (``from pydrake import geometry`` names pydrake.geometry)."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "pydrake"}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module \
                and node.module.split(".")[0] == "pydrake":
            found.add(node.module)
            if node.module == "pydrake":
                found |= {f"pydrake.{a.name}" for a in node.names}
    return found


def perception_scene_imports(root=PACKAGE) -> list[str]:
    return [f"{path.relative_to(root.parent)} imports {m}" for path in sorted((root / "perception").rglob("*.py"))
            for m in sorted(pydrake_imports(path.read_text(encoding="utf-8")))
            if any(_in(m, p) for p in PERCEPTION_MAY_NOT_IMPORT)]


def test_perception_builds_no_scene():
    assert perception_scene_imports() == []


def test_the_perception_rule_can_fail():
    src = ("import numpy\nfrom pydrake.math import RigidTransform\ndef f():\n"
           "    from pydrake.geometry import Mesh\nimport pydrake.multibody.tree\nfrom pydrake import systems\n")
    found = pydrake_imports(src)
    assert found == {"pydrake", "pydrake.math", "pydrake.geometry", "pydrake.multibody.tree", "pydrake.systems"}
    assert sorted(m for m in found if any(_in(m, p) for p in PERCEPTION_MAY_NOT_IMPORT)) == \
        ["pydrake.geometry", "pydrake.multibody.tree", "pydrake.systems"]
