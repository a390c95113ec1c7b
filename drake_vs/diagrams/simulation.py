"""Simulating a servo diagram until its stop rule ends the run (shared by all diagrams)."""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_vs.diagrams.stop_rule import Status, StopRule


@dataclasses.dataclass
class Simulation:
    """What :func:`simulate` returns: the log records and the stop rule's verdict."""
    records: dict[str, np.ndarray]
    stop: StopRule
    system: object
    simulator: Simulator

    @property
    def status(self) -> Status:
        return self.stop.status


def simulate(system, stop: StopRule, *, realtime_rate: float = 0.0) -> Simulation:
    """Run ``system`` (a diagram wrapper with ``diagram``, ``logger``, ``intrinsics``,
    ``desired_xy``, ``period`` and ``servo_offset``) until ``stop`` ends it."""
    simulator = Simulator(system.diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    logger = system.logger
    logger_context = logger.GetMyContextFromRoot(context)
    camera = system.intrinsics
    pixel_scale = np.array([camera.fx, camera.fy])
    xy_star = system.desired_xy

    def monitor(root_context):
        if logger.num_records(logger_context) <= stop.steps:
            return EventStatus.Succeeded()
        row = logger.last_row(logger_context)
        diag, depths, visible = row["diagnostics"], row["depths"], row["visible"]
        true_depths = row.get("true_depths", depths)
        features = row["features"].reshape(-1, 2)
        e_px = ((features - xy_star) * pixel_scale).ravel()
        in_front = bool(np.all(~(depths <= 0)))       # NaN (unmeasured) depth is not "behind"
        status = stop.step(error_norm=float(diag[0]), pixel_error_norm=float(np.sqrt(e_px @ e_px)),
                           all_visible=bool(visible.min() > 0.5), all_in_front=in_front,
                           max_depth=float(true_depths.max()))
        if status is Status.RUNNING:
            return EventStatus.Succeeded()
        return EventStatus.ReachedTermination(system.diagram, stop.message)

    simulator.set_monitor(monitor)
    simulator.Initialize()
    offset = system.servo_offset
    simulator.AdvanceTo(offset + (stop.max_steps + 1) * system.period)
    return Simulation(logger.records(logger_context), stop, system, simulator)
