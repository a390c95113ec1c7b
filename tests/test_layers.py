"""The package's layers (README, "Architecture"): a module imports only its own layer or lower
ones, and the module import graph (function-level imports included) has no cycle."""
import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "drake_vs"
LAYERS = ("core", "perception", "systems", "diagrams", "app")


def module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(module: str) -> int:
    parts = module.split(".")
    if len(parts) < 2 or parts[1] not in LAYERS:
        return -1 if module == "drake_vs" else len(LAYERS)   # the package root; models data
    return LAYERS.index(parts[1])


def imports_of(source: str, module: str, is_package: bool) -> set[str]:
    """drake_vs modules imported anywhere in ``source`` (absolute or relative)."""
    found = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "drake_vs"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            if base.split(".")[0] != "drake_vs":
                continue
            for a in node.names:        # "from drake_vs.core import se3" imports drake_vs.core.se3
                sub = f"{base}.{a.name}"
                found.add(sub if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists()
                          or (PACKAGE.parent / sub.replace(".", "/")).is_dir() else base)
    return found


def import_graph(root: pathlib.Path = PACKAGE) -> dict[str, set[str]]:
    graph = {}
    for path in sorted(root.rglob("*.py")):
        name = module_name(path)
        graph[name] = imports_of(path.read_text(encoding="utf-8"), name, path.name == "__init__.py")
    return graph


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
