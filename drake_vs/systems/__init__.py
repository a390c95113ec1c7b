"""Drake ``LeafSystem`` wrappers around the math layer."""
from drake_vs.systems.free_flying_camera import FreeFlyingCamera
from drake_vs.systems.feature_projector import PointFeatureProjector
from drake_vs.systems.ibvs_controller import IbvsController
from drake_vs.systems.servo_logger import ServoLogger

__all__ = ["FreeFlyingCamera", "PointFeatureProjector", "IbvsController", "ServoLogger"]
