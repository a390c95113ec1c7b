"""Drake's RgbdSensorAsync (full frames) versus our FrameCapture (region of interest) in
the eye-in-hand diagram.

Simulates 2 s of diagrams/eye_in_hand_ibvs.yaml with each camera arrangement and prints
the wall time per simulated second.  Run: .venv/bin/python benchmarks/bench_async_sensor.py
"""
import copy
import time

from pydrake.geometry import (ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera,
                              MakeRenderEngineVtk, RenderCameraCore, RenderEngineVtkParams)
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import RgbdSensorAsync

import drake_vs.diagrams.eye_in_hand as eye_in_hand
from drake_vs.diagrams import robot_model
from drake_vs.app.scenario import load_scenario




def _add_async_camera(builder, scene_graph, plant, arm, camera, sensor):
    scene_graph.AddRenderer(eye_in_hand.RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    frame = plant.GetFrameByName(robot_model.CAMERA_FRAME, arm)
    core = RenderCameraCore(eye_in_hand.RENDERER, camera.to_camera_info(), ClippingRange(0.01, 10.0),
                            RigidTransform())
    rgbd = builder.AddNamedSystem("rgbd_sensor_async", RgbdSensorAsync(
        scene_graph, plant.GetBodyFrameIdOrThrow(frame.body().index()), frame.GetFixedPoseInBodyFrame(),
        sensor.fps, sensor.capture_offset, sensor.output_delay, ColorRenderCamera(core, False),
        DepthRenderCamera(core, DepthRange(0.01, 10.0)), False))
    builder.Connect(scene_graph.get_query_output_port(), rgbd.get_input_port())

    class Ports:      # the port names MakeEyeInHandDiagram connects
        def GetOutputPort(self, name):
            return rgbd.GetOutputPort({"depth_image": "depth_image_32f"}.get(name, name))

        def HasInputPort(self, name):
            return False      # no region-of-interest hint: full frames
    return Ports()


def _wall_per_sim_second(sc, seconds=2.0):
    system = eye_in_hand.MakeEyeInHandDiagram(sc)
    sim = Simulator(system.diagram)
    sim.Initialize()
    t = time.perf_counter()
    sim.AdvanceTo(seconds)
    return (time.perf_counter() - t) / seconds


def main():
    sc = load_scenario("diagrams/eye_in_hand_ibvs.yaml")
    sc.meshcat = False
    ours = _wall_per_sim_second(copy.deepcopy(sc))
    original = eye_in_hand._add_camera
    eye_in_hand._add_camera = _add_async_camera
    try:
        drake_async = _wall_per_sim_second(copy.deepcopy(sc))
    finally:
        eye_in_hand._add_camera = original
    print(f"FrameCapture (ROI):        {ours:.3f} s wall per simulated s")
    print(f"RgbdSensorAsync:           {drake_async:.3f} s wall per simulated s")


if __name__ == "__main__":
    main()
