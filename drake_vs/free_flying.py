"""The free-flying-camera IBVS diagram: camera -> projector -> servo law -> camera.

    X_WC ──> PointFeatureProjector ──features/depths/visible──> IbvsController
     ^                                                               │ twist
     └──────────────────── FreeFlyingCamera <────────────────────────┘

All three run at the servo period T; the command computed at t_k from the view
at t_k is applied over [t_k, t_k+1) (no delay).  A ``ServoLogger`` records one
row per servo step.  Build with :func:`MakeFreeFlyingDiagram`, simulate with
:func:`simulate`, or do both and write the results with :func:`drake_vs.runner.run`.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus

from drake_vs import setup
from drake_vs.ibvs import PointIbvs
from drake_vs.scenario import Scenario
from drake_vs.stop_rule import Status, StopRule
from drake_vs.systems import FreeFlyingCamera, IbvsController, PointFeatureProjector, ServoLogger


@dataclasses.dataclass
class FreeFlyingDiagram:
    diagram: Diagram
    camera: FreeFlyingCamera
    projector: PointFeatureProjector
    controller: IbvsController
    logger: ServoLogger
    task: PointIbvs
    period: float


def MakeFreeFlyingDiagram(scenario: Scenario, *, controller: IbvsController | None = None
                          ) -> FreeFlyingDiagram:
    """Build the diagram of ``scenario``; pass ``controller`` to swap the servo law.

    A replacement controller has the input ports ``features``, ``depths``,
    ``visible`` and the output ports ``twist`` and ``diagnostics`` of
    :class:`IbvsController`, with the same ``diagnostic_names()``.
    """
    T = scenario.period
    task = setup.make_task(scenario)
    n = task.num_points
    builder = DiagramBuilder()
    camera = builder.AddNamedSystem("camera", FreeFlyingCamera(T, setup.initial_X_WC(scenario)))
    projector = builder.AddNamedSystem(
        "projector", PointFeatureProjector(task.camera, setup.target_points_W(scenario)))
    controller = builder.AddNamedSystem("servo", controller or IbvsController(task, T))
    logger = builder.AddNamedSystem("logger", ServoLogger(T, {
        "pose": 7, "twist": 6, "features": 2 * n, "depths": n, "visible": n,
        "diagnostics": controller.GetOutputPort("diagnostics").size()}))
    builder.Connect(camera.GetOutputPort("X_WC"), projector.GetInputPort("X_WC"))
    for name in ("features", "depths", "visible"):
        builder.Connect(projector.GetOutputPort(name), controller.GetInputPort(name))
        builder.Connect(projector.GetOutputPort(name), logger.GetInputPort(name))
    builder.Connect(controller.GetOutputPort("twist"), camera.GetInputPort("twist"))
    builder.Connect(controller.GetOutputPort("twist"), logger.GetInputPort("twist"))
    builder.Connect(controller.GetOutputPort("diagnostics"), logger.GetInputPort("diagnostics"))
    builder.Connect(camera.GetOutputPort("pose"), logger.GetInputPort("pose"))
    diagram = builder.Build()
    diagram.set_name("free_flying_ibvs")
    return FreeFlyingDiagram(diagram, camera, projector, controller, logger, task, T)


def make_stop_rule(scenario: Scenario) -> StopRule:
    s = scenario.stop
    return StopRule(max_steps=s.max_steps, error_threshold=s.error_threshold,
                    pixel_error_threshold=s.pixel_error_threshold,
                    stop_at_threshold=s.stop_at_threshold, divergence_factor=s.divergence_factor)


@dataclasses.dataclass
class Simulation:
    """What :func:`simulate` returns: the log records and the stop rule's verdict."""
    records: dict[str, np.ndarray]
    stop: StopRule
    system: FreeFlyingDiagram

    @property
    def status(self) -> Status:
        return self.stop.status


def simulate(system: FreeFlyingDiagram, stop: StopRule) -> Simulation:
    """Run until the stop rule ends it (convergence, divergence or run length)."""
    simulator = Simulator(system.diagram)
    context = simulator.get_mutable_context()
    logger_context = system.logger.GetMyContextFromRoot(context)
    camera = system.task.camera
    pixel_scale = np.array([camera.fx, camera.fy])
    xy_star = system.task.desired_xy

    def monitor(root_context):
        if system.logger.num_records(logger_context) <= stop.steps:
            return EventStatus.Succeeded()
        diag = system.logger.latest(logger_context, "diagnostics")
        depths = system.logger.latest(logger_context, "depths")
        visible = system.logger.latest(logger_context, "visible")
        features = system.logger.latest(logger_context, "features").reshape(-1, 2)
        e_px = ((features - xy_star) * pixel_scale).ravel()
        status = stop.step(error_norm=float(diag[0]), pixel_error_norm=float(np.sqrt(e_px @ e_px)),
                           all_visible=bool(visible.min() > 0.5), all_in_front=bool(depths.min() > 0))
        if status is Status.RUNNING:
            return EventStatus.Succeeded()
        return EventStatus.ReachedTermination(system.diagram, stop.message)

    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo((stop.max_steps + 1) * system.period)
    return Simulation(system.logger.records(logger_context), stop, system)
