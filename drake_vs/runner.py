"""``run()``: build a scenario's diagram, simulate it and write the results to disk."""
from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from drake_vs import plots, results, se3, setup
from drake_vs.free_flying import MakeFreeFlyingDiagram, make_stop_rule, simulate
from drake_vs.scenario import Scenario, load_scenario
from drake_vs.stop_rule import Status

#: Process exit codes of ``drake-vs run``.
EXIT_CONVERGED = 0
EXIT_NOT_CONVERGED = 1
EXIT_BAD_SCENARIO = 2
EXIT_DIVERGED = 3


@dataclasses.dataclass
class RunResult:
    summary: dict
    log: dict[str, np.ndarray]
    files: list[str]

    @property
    def status(self) -> Status:
        return Status(self.summary["status"])

    @property
    def exit_code(self) -> int:
        if self.status is Status.CONVERGED:
            return EXIT_CONVERGED
        return EXIT_DIVERGED if self.status.diverged else EXIT_NOT_CONVERGED


def run(*, scenario: Scenario | str, out_dir: str | None = None, make_plots: bool = True) -> RunResult:
    """Simulate ``scenario`` (a :class:`Scenario` or a path); write files into ``out_dir`` if given."""
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    system = MakeFreeFlyingDiagram(scenario)
    sim = simulate(system, make_stop_rule(scenario))
    task = system.task
    header, rows = results.log_table(sim.records, task.camera, task.desired_xy,
                                     system.controller.diagnostic_names())
    log = {h: rows[:, i] for i, h in enumerate(header)}
    extra = {"scenario": scenario.name}
    X_goal = setup.desired_X_WC(scenario)
    if X_goal is not None and len(rows):
        X_end = se3.pose_from_vector(sim.records["pose"][-1])
        dp, dr = se3.pose_error(X_end, X_goal)
        extra.update(final_position_error=dp, final_rotation_error_deg=math.degrees(dr))
    summary = results.summarize(header, rows, status=sim.status.value, message=sim.stop.message,
                                steps_to_threshold=sim.stop.steps_to_threshold,
                                period=scenario.period, extra=extra)
    files: list[str] = []
    if out_dir is not None:
        results.ensure_dir(out_dir)
        log_path = os.path.join(out_dir, "log.csv")
        results.write_log_csv(log_path, header, rows)
        summary_path = os.path.join(out_dir, "summary.json")
        results.write_summary(summary_path, summary)
        files += [log_path, summary_path]
        if make_plots and len(rows):
            goal_uv = task.camera.unnormalize(task.desired_xy)
            files += plots.write_plots(out_dir, log, task.camera, goal_uv,
                                       setup.target_points_W(scenario),
                                       None if X_goal is None else X_goal.translation())
    return RunResult(summary=summary, log=log, files=files)
