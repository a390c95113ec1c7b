"""The eye-in-hand photometric diagram: the arm servoing to a textured panel on the grey
images its 30 Hz camera renders::

    FrameCapture (station) ─color, depth─> GreyImage ─image, depth─> ServoController (photometric task,
        (capture at offset + k/fps, output_delay later)               sampled processing_delay after each frame)
                                                                            │ twist, valid
    MultibodyPlant (1 ms) <─ joint controller <─ ... the arm loop (:func:`AddArmLoop`) <─┘

The station is the point diagram's (:func:`~drake_vs.diagrams.station.MakeStation`) with the
panel welded at X_WO instead of a tag; the arm side is the same
:func:`~drake_vs.diagrams.eye_in_hand.AddArmLoop`.  The safety layer takes the capture time
of the image on the camera's outputs.
"""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from drake_vs.diagrams.eye_in_hand import AddArmLoop, AddMeshcatVisualizer, EyeInHandDiagram, EyeInHandSetup, servo_offset
from drake_vs.diagrams.station import MakeStation
from drake_vs.systems.grey_image import GreyImage
from drake_vs.systems.servo_controller import ServoController
from drake_vs.systems.servo_logger import ServoLogger


def MakeEyeInHandPhotometricDiagram(world: EyeInHandSetup, panel, controller: ServoController, *,
                                    light_changes=(), meshcat=None, occlusion=None) -> EyeInHandDiagram:
    """``world``: the eye-in-hand setup (its tag fields unused), ``panel``: the
    :class:`~drake_vs.perception.texture.PanelFiles` at ``world.X_WO``; ``controller``: a
    ServoController running a photometric task at the camera rate and offset."""
    sensor, camera = world.sensor, world.camera
    T = 1.0 / sensor.fps
    offset = servo_offset(sensor)
    builder = DiagramBuilder()
    station = MakeStation(builder, world.robot_config, world.q0, camera, sensor, tag=None, X_WO=world.X_WO,
                          add_camera=world.add_camera, panel=panel)
    grey = builder.AddNamedSystem("grey_image", GreyImage(camera.width, camera.height, light_changes, occlusion))
    builder.Connect(station.GetOutputPort("color_image"), grey.GetInputPort("color_image"))
    builder.Connect(station.GetOutputPort("depth_image"), grey.GetInputPort("depth_image"))
    servo = builder.AddNamedSystem("servo", controller)
    builder.Connect(grey.GetOutputPort("image"), servo.GetInputPort("image"))
    builder.Connect(grey.GetOutputPort("depth"), servo.GetInputPort("depth_image"))
    safety, integrator, monitor = AddArmLoop(builder, world, station, servo.GetOutputPort("twist"),
                                             servo.GetOutputPort("valid"), station.GetOutputPort("image_time"),
                                             T, offset)
    nq = station.control_plant.num_positions()
    logger = builder.AddNamedSystem("logger", ServoLogger(T, {
        "pose": 7, "twist": 6, "features": 0, "depths": 0, "visible": 0,
        "diagnostics": servo.GetOutputPort("diagnostics").size(), "q": 2 * nq, "capture_time": 1,
        "command": 6}, offset=offset))
    builder.Connect(safety.GetOutputPort("twist"), logger.GetInputPort("command"))
    builder.Connect(station.camera_pose.GetOutputPort("pose"), logger.GetInputPort("pose"))
    builder.Connect(servo.GetOutputPort("twist"), logger.GetInputPort("twist"))
    builder.Connect(servo.GetOutputPort("diagnostics"), logger.GetInputPort("diagnostics"))
    builder.Connect(station.plant.get_state_output_port(station.arm), logger.GetInputPort("q"))
    builder.Connect(station.GetOutputPort("image_time"), logger.GetInputPort("capture_time"))
    visualizer = AddMeshcatVisualizer(builder, station, meshcat, T)
    diagram = builder.Build()
    diagram.set_name("eye_in_hand_photometric")
    return EyeInHandDiagram(diagram=diagram, plant=station.plant, control_plant=station.control_plant,
                            arm=station.arm, sensor=station.capture, detector=None, controller=servo,
                            safety=safety, integrator=integrator, camera_pose=station.camera_pose,
                            logger=logger, intrinsics=camera, desired_xy=np.zeros((0, 2)), period=T,
                            servo_offset=offset, q0=station.q0, X_WO=world.X_WO, station=station,
                            limit_monitor=monitor, meshcat=meshcat, visualizer=visualizer)


__all__ = ["MakeEyeInHandPhotometricDiagram"]
