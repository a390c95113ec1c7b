"""drake-vs: visual servoing as Drake systems diagrams.

The scripting API (:mod:`drake_vs.api`, each name documented there)::

    import drake_vs
    scenario = drake_vs.load_scenario("diagrams/ibvs_four_points.yaml")
    result = drake_vs.run(scenario, "runs/four_points")
    print(result.status, result.summary["steps_to_threshold"])

:data:`__all__` lists them (``load_scenario``, ``run``, ``compare``, ``analyze``, ...; the
scenario's config blocks in ``drake_vs.config``, the loop's stability math in
``drake_vs.stability``); plugins use :mod:`drake_vs.extend`.  They are imported on first use
(``import drake_vs`` stays cheap).

Layers (a module imports only its own layer or lower ones; tests/test_layers.py):
:mod:`drake_vs.core` (numpy math) < :mod:`drake_vs.perception` < :mod:`drake_vs.systems`
(LeafSystems) < :mod:`drake_vs.diagrams` (station and builders) < :mod:`drake_vs.app`
(scenario, runs, CLI) < :mod:`drake_vs.api`.
"""
import importlib

__version__ = "0.2.0"

__all__ = ["load_scenario", "parse_scenario", "check_scenario", "scheme_name", "build_diagram", "simulate",
           "run", "compare", "format_comparison", "analyze", "latency_budget", "converges", "plot_stability",
           "Scenario", "RunResult", "ScenarioError", "config", "stability"]


def __getattr__(name: str):
    if name in __all__:
        return getattr(importlib.import_module("drake_vs.api"), name)
    raise AttributeError(f"module 'drake_vs' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
