"""tutorials/drake_vs_tutorial.ipynb: committed as its generator writes it, and it runs.

The notebook is executed by nbclient in a ``python3`` kernel of the interpreter running the
tests (ipykernel, from the test extra, installs that kernelspec into the environment's
share/jupyter; jupyter_client starts a spec whose command is ``python`` with this
``sys.executable``).  JUPYTER_PATH puts this environment's kernelspecs first, so a
``python3`` kernelspec in the user's home (another interpreter) cannot shadow it.
"""
import ast
import importlib.metadata
import importlib.util
import json
import os
import re
import sys
import tomllib

import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

from support import ROOT

TUTORIALS = os.path.join(ROOT, "tutorials")
NOTEBOOK = os.path.join(TUTORIALS, "drake_vs_tutorial.ipynb")
CELL_TIMEOUT = 300          # s per cell; the whole notebook: 28 s of CPU time (48 s on two busy cores)
STATUS_PREFIX = "TUTORIAL_STATUS "


def _generator():
    spec = importlib.util.spec_from_file_location("make_tutorial", os.path.join(TUTORIALS, "make_tutorial.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_notebook_is_the_generators_and_has_no_outputs():
    committed = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(committed)
    built = _generator().build()
    assert [(c.cell_type, c.source) for c in committed.cells] == [(c.cell_type, c.source) for c in built.cells], \
        "tutorials/drake_vs_tutorial.ipynb differs from make_tutorial.py: run .venv/bin/python tutorials/make_tutorial.py"
    for cell in committed.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, "commit the notebook with empty outputs"


def _requirement_name(req: str) -> str:
    return re.split(r"[\s\[<>=!~;]", req, maxsplit=1)[0].lower().replace("_", "-")


def test_the_notebook_extra_installs_what_the_notebook_says_and_imports():
    """The set-up the notebook states works as written: the extra it names exists and holds
    JupyterLab, nbconvert and every distribution the notebook's code imports (beyond the
    package's own dependencies and the standard library)."""
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        project = tomllib.load(f)["project"]
    intro = nbformat.read(NOTEBOOK, as_version=4).cells[0].source
    assert 'pip install -e ".[notebook]"' in intro and "jupyter lab tutorials/drake_vs_tutorial.ipynb" in intro
    assert ".[test]" not in intro
    extra = {_requirement_name(r) for r in project["optional-dependencies"]["notebook"]}
    assert {"jupyterlab", "nbconvert", "ipykernel"} <= extra
    installed = extra | {_requirement_name(r) for r in project["dependencies"]}
    providers = importlib.metadata.packages_distributions()
    imported = set()
    for cell in nbformat.read(NOTEBOOK, as_version=4).cells:
        if cell.cell_type == "code":
            for node in ast.walk(ast.parse(cell.source)):
                if isinstance(node, ast.Import):
                    imported |= {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    imported.add(node.module.split(".")[0])
    third_party = imported - set(sys.stdlib_module_names) - {"drake_vs"}
    assert third_party >= {"matplotlib", "IPython"}
    for module in third_party:
        dists = {d.lower().replace("_", "-") for d in providers.get(module, [])}
        assert dists & installed, f"the notebook imports {module} ({dists}): not in the notebook extra"


def _stream_text(cell) -> str:
    return "".join(o.get("text", "") for o in cell.get("outputs", []) if o.output_type == "stream")


@pytest.mark.slow
def test_tutorial_runs_and_its_checks_hold(tmp_path, monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", os.path.join(sys.prefix, "share", "jupyter"))
    monkeypatch.setenv("DRAKE_VS_TUTORIAL_OUT", str(tmp_path))     # results here, not in the repository
    monkeypatch.setenv("MPLBACKEND", "Agg")                          # no display
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                            resources={"metadata": {"path": TUTORIALS}})
    try:
        client.execute()
    except CellExecutionError as ex:
        pytest.fail(f"a tutorial cell failed:\n{ex}")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, [f"{o.ename}: {o.evalue}" for o in errors]

    tables = [o["data"]["text/markdown"] for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "display_data" and "text/markdown" in o.get("data", {})]
    assert tables and not any(re.search(r"\|\s*(None|nan)\s*\|", t) for t in tables), tables   # no raw None
    lines = [line for line in _stream_text(nb.cells[-1]).splitlines() if line.startswith(STATUS_PREFIX)]
    assert len(lines) == 1, _stream_text(nb.cells[-1])
    status = json.loads(lines[0][len(STATUS_PREFIX):])
    assert status["prefix"] == sys.prefix, "the kernel ran another interpreter than the tests"
    assert status["out"] == str(tmp_path)
    failed = [name for name, ok in status["checks"].items() if not ok]
    assert status["ok"] and not failed, f"tutorial checks failed: {failed}"
    assert set(status["checks"]) >= {"free_flying_converged", "laws_converged", "robot_converged",
                                     "latency_bound_holds", "schemes_converged"}
    # every section wrote its results into the temporary folder
    for sub, name in [("four_points", "summary.json"), ("robot", "joints.png"),
                      ("latency", "stability.png"), ("compare", "comparison.md")]:
        assert (tmp_path / sub / name).is_file(), f"{sub}/{name}"
