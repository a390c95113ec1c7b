"""The package's layers (README, "Architecture"): a module imports only its own layer or lower
ones, and the module import graph (function-level imports included) has no cycle; perception
imports no Drake scene building (pydrake.geometry, .multibody, .systems).

Inside the app layer: ``app/scenario/`` (it reads configuration, builds nothing) imports
nothing of the app but itself and ``app/errors.py``; ``app/output/`` (the files a run writes)
imports nothing from ``app/campaign/`` or the command modules; ``app/`` keeps at most
:data:`MAX_FLAT_APP_MODULES` flat modules.  The imports that break these rules today are listed
one by one in :data:`KNOWN_APP_VIOLATIONS`, to be removed."""
import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "drake_vs"
LAYERS = ("core", "perception", "systems", "diagrams", "app", "api")
#: the public facades at the package top, by the layer they stand in: the plugin API
#: (drake_vs.extend: the math, the registries and the image measurements, nothing above
#: perception) and the scripting API (drake_vs.api, above the app: nothing imports it)
FACADES = {"extend": "perception", "api": "api"}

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


def _imported(node: ast.AST, package: str) -> set[str]:
    """The drake_vs modules one ``import`` / ``from ... import`` statement imports."""
    found = set()
    if isinstance(node, ast.Import):
        found |= {a.name for a in node.names if a.name.split(".")[0] == "drake_vs"}
    elif isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
            base = ".".join(anchor + ([base] if base else []))
        if base.split(".")[0] != "drake_vs":
            return found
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


def import_sites(source: str, module: str, is_package: bool) -> set[tuple[str, str]]:
    """(where, imported module) for each drake_vs import in ``source``: ``where`` is the
    enclosing function or class (``Outer.inner``), or ``<module>`` for a top-level import."""
    package = _package_of(module, is_package)
    found = set()

    def visit(node, where):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                visit(child, child.name if where == "<module>" else f"{where}.{child.name}")
            else:
                found.update((where, i) for i in _imported(child, package))
                visit(child, where)

    visit(ast.parse(source), "<module>")
    return found


def import_graph(root: pathlib.Path = PACKAGE) -> dict[str, set[str]]:
    graph = {}
    for path in sorted(root.rglob("*.py")):
        name = module_name(path)
        graph[name] = imports_of(path.read_text(encoding="utf-8"), name, path.name == "__init__.py")
    return graph


def app_import_sites(root: pathlib.Path = PACKAGE) -> set[tuple[str, str, str]]:
    """(module, where, imported module) for every import inside the app layer of app modules."""
    sites = set()
    for path in sorted((root / "app").rglob("*.py")):
        name = module_name(path)
        sites |= {(name, where, i) for where, i in
                  import_sites(path.read_text(encoding="utf-8"), name, path.name == "__init__.py")
                  if _in(i, APP)}
    return sites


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
