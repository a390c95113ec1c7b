"""The scripting API: load a scenario, build its diagram, simulate it, compare schemes,
analyse the loop.  These names are re-exported at the package top (``drake_vs.run``, ...);
everything else in the package is internal and may move between versions.
"""
from __future__ import annotations

from drake_vs.app import builders, compare as _compare, custom_controller, latency, runner
from drake_vs.app.errors import ScenarioError
from drake_vs.app.output import stability_plots
from drake_vs.app.scenario import loader
from drake_vs.app.scenario import schema as config  # noqa: F401 (public: the scenario's config blocks)
from drake_vs.core import stability  # noqa: F401 (public: the sampled loop's stability math)
from drake_vs.diagrams import simulation

#: the scenario (its blocks, e.g. ``config.DampedLeastSquares``, are in :mod:`drake_vs.config`)
Scenario = loader.Scenario
RunResult = runner.RunResult


def load_scenario(path: str, overrides: list[str] | None = None) -> Scenario:
    """Read and check the scenario file ``path``, with ``overrides`` ("dotted.key=YAML value"
    strings, as ``drake-vs run --set``) layered on.  Returns the typed :class:`Scenario`;
    raises :class:`ScenarioError` naming the key of anything wrong."""
    return loader.load_scenario(path, overrides)


def parse_scenario(text: str, overrides: list[str] | None = None) -> Scenario:
    """As :func:`load_scenario`, from scenario YAML ``text``: returns the typed
    :class:`Scenario` or raises :class:`ScenarioError` naming the key."""
    return loader.parse_scenario(text, overrides=overrides)


def check_scenario(scenario: Scenario) -> None:
    """Check a scenario you changed in Python (e.g. with ``dataclasses.replace``) as a file is
    checked when loaded: ranges, what the scheme honours, the geometry.  Raises
    :class:`ScenarioError` naming the key; returns None."""
    loader.validate(scenario)


def scheme_name(scenario: Scenario) -> str:
    """Returns the name of the scenario's scheme as ``compare`` takes it (ibvs, pbvs, ...)."""
    return loader.scheme_name(scenario.servo.scheme)


def build_diagram(scenario: Scenario, *, controller=None, meshcat=None):
    """The scenario's diagram (free-flying camera, eye-in-hand or eye-to-hand robot, as the
    scenario says).  ``controller``: a factory ``f(request) -> System`` replacing the servo
    law (ports: :mod:`drake_vs.app.custom_controller`); ``meshcat``: a live ``Meshcat``
    (robot).  Returns the wrapper whose ``diagram`` is the Drake ``Diagram`` and whose
    ``logger``, ``controller`` and ``period`` the simulation uses."""
    law = None
    if controller is not None:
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


def format_comparison(rows: list[dict]) -> str:
    """Returns the rows of :func:`compare` as a Markdown table (a string)."""
    return _compare.format_table(rows)


def analyze(scenario: Scenario, *, sweep: bool = False, linearize: bool = True) -> dict:
    """The sampled loop's latency budget and stability (the gain margin, the critical gain
    lambda*, the modal eigenvalues), as ``drake-vs analyze``; ``sweep`` adds the gain sweep
    checked by simulation (free-flying), ``linearize`` the simulated loop's eigenvalues.
    Returns the report as a dict; its ``_report`` entry is the
    :class:`~drake_vs.core.stability.StabilityReport` (for :func:`plot_stability`)."""
    return latency.analyze(scenario, sweep=sweep, linearize=linearize)


def latency_budget(scenario: Scenario):
    """Returns every stage of the loop from photon to motion (s): a ``LatencyBudget`` with
    ``stages``, the delay in samples ``d`` and ``table()`` (a text table)."""
    return latency.budget(scenario)


def converges(scenario: Scenario, gain: float, steps: int = 600) -> bool:
    """Does the free-flying loop of ``scenario`` converge with gain ``gain`` (1/s)?  Runs
    ``steps`` servo steps without stopping at the threshold; returns True or False."""
    return latency.converges(scenario, gain, steps)


def plot_stability(report, out_dir: str) -> dict[str, str]:
    """stability.png, root_locus.png and bode.png of a ``StabilityReport`` (``analyze(...)
    ["_report"]``) in ``out_dir``; returns name -> path."""
    return stability_plots.write_stability_plots(report, out_dir)


__all__ = ["Scenario", "RunResult", "ScenarioError", "config", "stability", "load_scenario", "parse_scenario",
           "check_scenario", "scheme_name", "build_diagram", "simulate", "run", "compare", "format_comparison",
           "analyze", "latency_budget", "converges", "plot_stability"]
