"""Layer 3: Drake ``LeafSystem`` wrappers around the math (each documents its ports in a
``System YAML`` block).  Imports core and perception."""
from drake_vs.systems.free_flying_camera import FreeFlyingCamera
from drake_vs.systems.feature_projector import PointFeatureProjector
from drake_vs.systems.servo_controller import ServoController
from drake_vs.systems.servo_logger import ServoLogger

__all__ = ["FreeFlyingCamera", "PointFeatureProjector", "ServoController", "ServoLogger"]
