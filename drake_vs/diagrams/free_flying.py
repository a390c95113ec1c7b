"""The free-flying-camera IBVS diagram: camera -> projector -> servo law -> camera.

    X_WC ──> PointFeatureProjector ──features/depths/visible──> IbvsController
     ^                                                               │ twist
     └──────────────────── FreeFlyingCamera <────────────────────────┘

All three run at the servo period T; the command computed at t_k from the view
at t_k is applied over [t_k, t_k+1) (no delay), or, with ``servo.delay_steps`` = d,
over [t_k+d, t_k+d+1) through a Drake ``ZeroOrderHold`` (d = 1) or
``DiscreteTimeDelay`` (d - 1 steps: sampled at the camera's instants it adds one).  A ``ServoLogger`` records one
row per servo step.  Build with :func:`MakeFreeFlyingDiagram`, simulate with
:func:`simulate`, or do both and write the results with :func:`drake_vs.app.runner.run`.
"""
from __future__ import annotations

import dataclasses

from pydrake.systems.framework import Diagram, DiagramBuilder
import numpy as np
from pydrake.systems.primitives import DiscreteTimeDelay, Gain, ZeroOrderHold

from drake_vs.app import builders as setup
from drake_vs.core.ibvs import PointIbvs
from drake_vs.app.scenario import Scenario
from drake_vs.systems import FreeFlyingCamera, IbvsController, PointFeatureProjector, ServoLogger
from drake_vs.systems.compensation import SmithPredictor, TargetMotionEstimator
from drake_vs.systems.pose_estimator import PnpPoseEstimator, TruePose


@dataclasses.dataclass
class FreeFlyingDiagram:
    diagram: Diagram
    camera: FreeFlyingCamera
    projector: PointFeatureProjector
    controller: IbvsController       # or a SchemeController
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
        "projector", PointFeatureProjector(task.camera, setup.target_points_W(scenario),
                                           scenario.target.motion))
    controller = builder.AddNamedSystem("servo", controller or setup.make_controller(scenario, T))
    if getattr(controller, "needs_pose", lambda: False)():
        if scenario.servo.pbvs.pose == "truth":
            pose = builder.AddNamedSystem("true_pose", TruePose(setup.make_pose(scenario.target.X_WO)))
            builder.Connect(camera.GetOutputPort("X_WC"), pose.GetInputPort("X_WC"))
        else:
            pose = builder.AddNamedSystem("pose_estimator", PnpPoseEstimator(
                task.camera, setup.target_points_O(scenario)))
            builder.Connect(projector.GetOutputPort("features"), pose.GetInputPort("features"))
            builder.Connect(projector.GetOutputPort("visible"), pose.GetInputPort("visible"))
        builder.Connect(pose.GetOutputPort("X_CO"), controller.GetInputPort("X_CO"))
        builder.Connect(pose.GetOutputPort("valid"), controller.GetInputPort("pose_valid"))
    logger = builder.AddNamedSystem("logger", ServoLogger(T, {
        "pose": 7, "twist": 6, "features": 2 * n, "depths": n, "visible": n,
        "diagnostics": controller.GetOutputPort("diagnostics").size()}))
    builder.Connect(camera.GetOutputPort("X_WC"), projector.GetInputPort("X_WC"))
    sv = scenario.servo
    for name in ("features", "depths", "visible"):
        if not (name == "features" and sv.predictor):
            builder.Connect(projector.GetOutputPort(name), controller.GetInputPort(name))
        builder.Connect(projector.GetOutputPort(name), logger.GetInputPort(name))
    if sv.predictor:
        predictor = builder.AddNamedSystem("predictor", SmithPredictor(n, T, max(1, sv.delay_steps)))
        builder.Connect(projector.GetOutputPort("features"), predictor.GetInputPort("features"))
        builder.Connect(projector.GetOutputPort("depths"), predictor.GetInputPort("depths"))
        builder.Connect(controller.GetOutputPort("twist"), predictor.GetInputPort("twist"))
        builder.Connect(predictor.GetOutputPort("features"), controller.GetInputPort("features"))
    d = scenario.servo.delay_steps
    applied = controller.GetOutputPort("twist")
    if d > 0:
        # The camera updates at the same instants as the delay's own state, and reads
        # its output before that update: a ZeroOrderHold delays by one sample, and
        # DiscreteTimeDelay(T, m) by m + 1 (measured: tests/test_latency.py).
        delay = builder.AddNamedSystem("command_delay", ZeroOrderHold(T, 6) if d == 1
                                       else DiscreteTimeDelay(T, d - 1, 6))
        builder.Connect(controller.GetOutputPort("twist"), delay.get_input_port())
        builder.Connect(delay.get_output_port(), camera.GetInputPort("twist"))
        applied = delay.get_output_port()
    else:
        builder.Connect(controller.GetOutputPort("twist"), camera.GetInputPort("twist"))
    builder.Connect(controller.GetOutputPort("twist"), logger.GetInputPort("twist"))
    if sv.feedforward != "none":
        scale = (np.tile([task.camera.fx, task.camera.fy], n) if task.units.value == "pixels"
                 else np.ones(2 * n))
        gain = builder.AddNamedSystem("feedforward_units", Gain(scale))
        if sv.feedforward == "true":
            builder.Connect(projector.GetOutputPort("target_rate"), gain.get_input_port())
        else:
            estimator = builder.AddNamedSystem("target_motion_estimator", TargetMotionEstimator(
                n, T, sv.feedforward_filter))
            builder.Connect(projector.GetOutputPort("features"), estimator.GetInputPort("features"))
            builder.Connect(projector.GetOutputPort("depths"), estimator.GetInputPort("depths"))
            builder.Connect(applied, estimator.GetInputPort("applied_twist"))
            builder.Connect(estimator.get_output_port(), gain.get_input_port())
        builder.Connect(gain.get_output_port(), controller.GetInputPort("error_rate"))
    builder.Connect(controller.GetOutputPort("diagnostics"), logger.GetInputPort("diagnostics"))
    builder.Connect(camera.GetOutputPort("pose"), logger.GetInputPort("pose"))
    diagram = builder.Build()
    diagram.set_name("free_flying_ibvs")
    return FreeFlyingDiagram(diagram, camera, projector, controller, logger, task, T)


# kept here for the free-flying API; shared with the robot diagram
from drake_vs.diagrams.simulation import Simulation, make_stop_rule, simulate  # noqa: E402,F401

__all__ = ["FreeFlyingDiagram", "MakeFreeFlyingDiagram", "Simulation", "make_stop_rule", "simulate"]
