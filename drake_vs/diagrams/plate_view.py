"""The free-flying camera's view of the printed plate, and the features measured on it.

    FreeFlyingCamera ──X_WC──> PoseCamera ──color_image──> FeatureDetector ──features──> law
                  (SceneGraph: target.plate)        X_CO (true pose) ─┘  └─measurements─┘

With ``servo.scheme: !Features {measure: image}`` on the free-flying camera the region
features (!Moments polygons, !Ellipse discs) are printed on ``target.plate`` (a !Sphere is
a black ball standing over it) -- the same
plate texture as the robot's (:mod:`drake_vs.perception.plate`), anchored at the target pose
X_WO -- rendered by RenderEngineVtk at the camera's pose each servo step and measured by the
:class:`~drake_vs.systems.feature_detector.FeatureDetector` the robot uses, matched to the
predictions of the true pose (``pose: truth``) or of PnP on the target's points (``pnp``).
:func:`MeasureGoalView` measures s* on the view rendered at the goal pose (``desired:
image``).  Image points of a mixed task are the target points' projections (the free-flying
camera has no tag to detect).
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.diagrams.scene import RENDERER, AddAnchoredScene, plate_balls, textured_quad
from drake_vs.diagrams.station import PlateConfig
from drake_vs.perception.plate import write_plate_model
from drake_vs.systems.feature_detector import FeatureDetector
from drake_vs.systems.frame_capture import RoiRenderer
from drake_vs.systems.pose_camera import PoseCamera


def AddPlateScene(builder: DiagramBuilder, plate: PlateConfig, X_WO: RigidTransform) -> SceneGraph:
    """A SceneGraph with a VTK render engine, the plate's quad anchored at X_WO and its balls."""
    files = write_plate_model(plate.size, plate.center, plate.polygons, plate.discs)
    return AddAnchoredScene(builder, [textured_quad(files.obj, RigidTransform(X_WO), "plate")]
                            + plate_balls(X_WO, plate.spheres), "plate")


def AddPlateView(builder: DiagramBuilder, camera: CameraIntrinsics, plate: PlateConfig, X_WO: RigidTransform,
                 X_WC) -> PoseCamera:
    """The plate's scene and a :class:`PoseCamera` rendering it at the pose on ``X_WC`` (an
    output port of a RigidTransform)."""
    scene_graph = AddPlateScene(builder, plate, X_WO)
    view = builder.AddNamedSystem("plate_camera", PoseCamera(RoiRenderer(camera, None, None, RENDERER, None)))
    builder.Connect(X_WC, view.GetInputPort("X_WC"))
    builder.Connect(scene_graph.get_query_output_port(), view.GetInputPort("query"))
    return view


def AddPlateFeatureDetector(builder: DiagramBuilder, task, camera: CameraIntrinsics, object_points, view, *,
                            X_CO, pose_valid, points, pixel: str = "square") -> FeatureDetector:
    """A :class:`FeatureDetector` of the measured ``task`` on ``view``'s colour image, matched
    to the pose on ``X_CO`` / ``pose_valid`` and reading the image ``points`` (ports)."""
    detector = builder.AddNamedSystem("feature_detector", FeatureDetector(task.features, camera, object_points,
                                                                          pixel=pixel))
    builder.Connect(view.GetOutputPort("color_image"), detector.GetInputPort("color_image"))
    builder.Connect(X_CO, detector.GetInputPort("X_CO"))
    builder.Connect(pose_valid, detector.GetInputPort("pose_valid"))
    builder.Connect(points, detector.GetInputPort("points"))
    return detector


def MeasureGoalView(task, camera: CameraIntrinsics, plate: PlateConfig, X_WO: RigidTransform,
                    X_WC_goal: RigidTransform, object_points, *, pixel: str = "square"):
    """(s*, measurements) of the measured ``task`` on the plate rendered at ``X_WC_goal``,
    matched to the true goal pose; ValueError when a feature is not found."""
    builder = DiagramBuilder()
    pose = builder.AddSystem(ConstantValueSource(AbstractValue.Make(RigidTransform(X_WC_goal))))
    view = AddPlateView(builder, camera, plate, X_WO, pose.get_output_port())
    X_CO = RigidTransform(X_WC_goal).inverse() @ RigidTransform(X_WO)
    P = X_CO.multiply(np.asarray(object_points, dtype=float).reshape(-1, 3).T).T
    xy = (P[:, :2] / P[:, 2:3]).reshape(-1)
    sources = [builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_CO))),
               builder.AddSystem(ConstantVectorSource([1.0])), builder.AddSystem(ConstantVectorSource(xy))]
    detector = AddPlateFeatureDetector(builder, task, camera, object_points, view,
                                       X_CO=sources[0].get_output_port(), pose_valid=sources[1].get_output_port(),
                                       points=sources[2].get_output_port(), pixel=pixel)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    return detector.measured_all(detector.GetMyContextFromRoot(simulator.get_context()))


__all__ = ["AddPlateScene", "AddPlateView", "AddPlateFeatureDetector", "MeasureGoalView"]
