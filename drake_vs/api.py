"""The scripting API: load a scenario, build its diagram, simulate it, compare schemes,
analyse the loop.  These names are re-exported at the package top (``drake_vs.run``, ...);
everything else in the package is internal and may move between versions.
"""
from __future__ import annotations

from drake_vs.app import builders, compare as _compare, latency, runner
from drake_vs.app.errors import ScenarioError
from drake_vs.app.scenario import loader
from drake_vs.diagrams import simulation

Scenario = loader.Scenario
RunResult = runner.RunResult


def load_scenario(path: str, overrides: list[str] | None = None) -> Scenario:
    """Read and check the scenario file ``path``, with ``overrides`` ("dotted.key=YAML value"
    strings, as ``drake-vs run --set``) layered on.  Returns the typed :class:`Scenario`;
    raises :class:`ScenarioError` naming the key of anything wrong."""
    return loader.load_scenario(path, overrides)


def parse_scenario(text: str, overrides: list[str] | None = None) -> Scenario:
    """As :func:`load_scenario`, from scenario YAML ``text``."""
    return loader.parse_scenario(text, overrides=overrides)


def build_diagram(scenario: Scenario, *, controller=None, meshcat=None):
    """The scenario's diagram (free-flying camera, eye-in-hand or eye-to-hand robot, as the
    scenario says).  ``controller``: a factory ``f(request) -> System`` replacing the servo
    law (ports: :mod:`drake_vs.app.custom_controller`); ``meshcat``: a live ``Meshcat``
    (robot).  Returns the wrapper whose ``diagram`` is the Drake ``Diagram`` and whose
    ``logger``, ``controller`` and ``period`` the simulation uses."""
    law = None
    if controller is not None:
        from drake_vs.app import custom_controller
        law = custom_controller.make_controller(controller, scenario)
    return runner.build(scenario, meshcat=meshcat, controller=law)


def simulate(system, scenario: Scenario) -> simulation.Simulation:
    """Simulate a diagram from :func:`build_diagram` until the scenario's stop rule ends it.
    Returns the :class:`~drake_vs.diagrams.simulation.Simulation`: ``records`` (the log's
    columns), ``status`` (the verdict) and the Drake ``simulator``."""
    return simulation.simulate(system, builders.make_stop_rule(scenario))


def run(scenario: Scenario | str, out_dir: str | None = None, *, plots: bool = True, controller=None,
        video: bool = False) -> RunResult:
    """Build, simulate and summarise ``scenario`` (a :class:`Scenario` or a file path), as
    ``drake-vs run`` does; with ``out_dir`` the run folder (log.csv, summary.json, plots,
    report.html) is written there.  Returns a :class:`RunResult`: ``summary`` (the
    summary.json dict), ``log`` (column -> array), ``files``, ``status`` and ``exit_code``."""
    return runner.run(scenario=scenario, out_dir=out_dir, make_plots=plots, controller=controller, video=video)


def compare(scenario: Scenario, schemes: list[str], out_dir: str | None = None) -> list[dict]:
    """Run ``scenario`` under each of ``schemes`` (names as ``drake-vs compare --schemes``:
    ibvs, pbvs, hybrid25d, partitioned, ...), each judged by one pixel threshold.  Returns
    one dict of metrics per scheme (status, steps and time to threshold, final errors, path
    length, ...); with ``out_dir`` the table and overlaid plots are written there."""
    return _compare.compare(scenario, schemes, out_dir)


def analyze(scenario: Scenario, *, sweep: bool = False) -> dict:
    """The sampled loop's latency budget and stability (the gain margin, the critical gain
    lambda*, the modal eigenvalues), as ``drake-vs analyze``; ``sweep`` adds the gain sweep
    checked by simulation (free-flying).  Returns the report as a dict."""
    return latency.analyze(scenario, sweep=sweep)


__all__ = ["Scenario", "RunResult", "ScenarioError", "load_scenario", "parse_scenario", "build_diagram",
           "simulate", "run", "compare", "analyze"]
