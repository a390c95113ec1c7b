"""Drake's RgbdSensorAsync (full frames) versus our FrameCapture (region of interest) in
the eye-in-hand diagram.

Simulates 2 s of diagrams/eye_in_hand_ibvs.yaml with each camera and prints the wall time
per simulated second.  Run: .venv/bin/python benchmarks/bench_async_sensor.py
"""
import dataclasses
import time

from pydrake.geometry import (ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera,
                              MakeRenderEngineVtk, RenderCameraCore, RenderEngineVtkParams)
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.sensors import RgbdSensorAsync

from drake_vs.app import builders
from drake_vs.app.scenario import load_scenario
from drake_vs.diagrams import station
from drake_vs.diagrams.eye_in_hand import MakeEyeInHandDiagram


def add_async_camera(builder, scene_graph, plant, arm, camera, sensor):
    """Drake's RgbdSensorAsync on the station's camera frame, with our port names."""
    scene_graph.AddRenderer(station.RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    frame = plant.GetFrameByName(station.CAMERA_FRAME, arm)
    core = RenderCameraCore(station.RENDERER, camera.to_camera_info(), ClippingRange(0.01, 10.0),
                            RigidTransform())
    sub = DiagramBuilder()
    rgbd = sub.AddSystem(RgbdSensorAsync(
        scene_graph, plant.GetBodyFrameIdOrThrow(frame.body().index()), frame.GetFixedPoseInBodyFrame(),
        sensor.fps, sensor.capture_offset, sensor.output_delay, ColorRenderCamera(core, False),
        DepthRenderCamera(core, DepthRange(0.01, 10.0)), False))
    sub.ExportInput(rgbd.get_input_port(), "query")
    for ours, theirs in (("color_image", "color_image"), ("depth_image", "depth_image_32f"),
                         ("image_time", "image_time")):
        sub.ExportOutput(rgbd.GetOutputPort(theirs), ours)
    camera_system: Diagram = builder.AddNamedSystem("rgbd_sensor_async", sub.Build())
    builder.Connect(scene_graph.get_query_output_port(), camera_system.GetInputPort("query"))
    return camera_system


def wall_per_sim_second(sc, add_camera=None, seconds=2.0) -> float:
    world = dataclasses.replace(builders.make_eye_in_hand_setup(sc), add_camera=add_camera)
    system = MakeEyeInHandDiagram(world, builders.make_servo_config(sc))
    sim = Simulator(system.diagram)
    sim.Initialize()
    t = time.perf_counter()
    sim.AdvanceTo(seconds)
    return (time.perf_counter() - t) / seconds


def main():
    sc = load_scenario("diagrams/eye_in_hand_ibvs.yaml")
    ours = wall_per_sim_second(sc)
    drake_async = wall_per_sim_second(sc, add_async_camera)
    print(f"FrameCapture (ROI):        {ours:.3f} s wall per simulated s")
    print(f"RgbdSensorAsync:           {drake_async:.3f} s wall per simulated s")


if __name__ == "__main__":
    main()
