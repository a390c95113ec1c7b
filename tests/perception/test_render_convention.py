"""The half-pixel convention of CameraIntrinsics.from_camera_info, checked on Drake renders.

Fronto-parallel squares are rendered by RenderEngineVtk (label image).  A pixel is
covered when its centre is inside the projected square, so with pixel centres at
integer coordinates (OpenCV's convention) the covered columns run from ceil(u_left)
to floor(u_right).  The extents predicted through
``CameraIntrinsics.from_camera_info`` must match the render exactly, and those
predicted through CameraInfo's own principal point (0.5 px away) must not.
"""
import math

import numpy as np
from pydrake.geometry import (Box, ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera,
                              GeometryInstance, MakeRenderEngineVtk, PerceptionProperties,
                              RenderCameraCore, RenderEngineVtkParams, RenderLabel, Rgba, SceneGraph)
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from drake_vs.core.camera import CameraIntrinsics

INFO = CameraInfo(640, 480, math.radians(45))
CENTRES = [(0.0521, -0.03, 1.0), (-0.21, 0.12, 1.3), (0.3, 0.25, 2.0), (0.013, 0.027, 0.7)]
HALF = 0.05   # half side of each square, m


def _render_square_extents():
    builder = DiagramBuilder()
    sg = builder.AddSystem(SceneGraph())
    sg.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams(default_clear_color=[0, 0, 0])))
    source = sg.RegisterSource("squares")
    core = RenderCameraCore("vtk", INFO, ClippingRange(0.1, 10.0), RigidTransform())
    sensor = builder.AddSystem(RgbdSensor(sg.world_frame_id(), RigidTransform(),
                                          ColorRenderCamera(core, False),
                                          DepthRenderCamera(core, DepthRange(0.1, 10.0))))
    builder.Connect(sg.get_query_output_port(), sensor.query_object_input_port())
    ids = []
    for i, c in enumerate(CENTRES):
        g = GeometryInstance(RigidTransform(np.array(c)), Box(2 * HALF, 2 * HALF, 0.001), f"square{i}")
        props = PerceptionProperties()
        props.AddProperty("phong", "diffuse", Rgba(1, 1, 1, 1))
        props.AddProperty("label", "id", RenderLabel(i + 1))
        g.set_perception_properties(props)
        ids.append(sg.RegisterAnchoredGeometry(source, g))
    diagram = builder.Build()
    ctx = sensor.GetMyContextFromRoot(diagram.CreateDefaultContext())
    labels = sensor.label_image_output_port().Eval(ctx).data[:, :, 0]
    out = []
    for i in range(len(CENTRES)):
        v, u = np.nonzero(labels == i + 1)
        out.append((u.min(), u.max(), v.min(), v.max()))
    return np.array(out)


def _predicted_extents(camera):
    out = []
    for x, y, z in CENTRES:
        (u0, v0), (u1, v1) = camera.unnormalize(np.array([[x - HALF, y - HALF], [x + HALF, y + HALF]]) / z)
        out.append((math.ceil(u0), math.floor(u1), math.ceil(v0), math.floor(v1)))
    return np.array(out)


def test_projection_matches_render_to_the_pixel():
    rendered = _render_square_extents()
    ours = CameraIntrinsics.from_camera_info(INFO)
    naive = CameraIntrinsics(640, 480, INFO.focal_x(), INFO.focal_y(), INFO.center_x(), INFO.center_y())
    np.testing.assert_array_equal(rendered, _predicted_extents(ours))
    assert np.any(rendered != _predicted_extents(naive)), "the half-pixel shift must matter"
