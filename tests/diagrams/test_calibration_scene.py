"""The calibration scene (drake_vs.diagrams.calibration_scene): the station rendered at given joints."""
import numpy as np

from drake_vs.app import builders
from drake_vs.app.scenario import load_scenario
from drake_vs.diagrams.calibration_scene import CalibrationScene
from drake_vs.perception.detection import detect_tag_corners

from support import scenario_path


def test_renders_the_tag_from_the_joints_it_is_given():
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"))
    camera = builders.make_camera(sc)
    scene = CalibrationScene(builders.robot_config(sc), sc.initial.q, camera, sc.platform.sensor,
                             tag=sc.target.tag, X_WO=builders.make_pose(sc.target.X_WO))
    start = scene.render(sc.initial.q)
    assert start.shape[:2] == (camera.height, camera.width)
    assert detect_tag_corners(start, sc.target.tag.id).found
    goal = scene.render(sc.goal.q)                   # another view: the image follows the joints
    assert detect_tag_corners(goal, sc.target.tag.id).found
    assert np.abs(goal.astype(float) - start.astype(float)).mean() > 1.0
