"""Photometric VS with Drake renders in the loop: L_I against finite differences of rendered
images, the grey-image system and its light changes, the robot's desired image, and whole
runs (slow): the robot converges, PCA trains once and then reads its cache, and a light
change breaks brightness constancy and is reported as such."""
import json
import os

import cv2
import numpy as np
import pytest

from drake_vs.app import cli, runner
from drake_vs.app.scenario import load_scenario
from drake_vs.core import se3
from drake_vs.core.features.luminance import Luminance
from drake_vs.diagrams.photometric import TexturedScene
from drake_vs.perception.texture import write_panel_model
from drake_vs.systems.grey_image import GreyImage

from support import scenario_path, smooth_camera

CAMERA = smooth_camera()


def test_luminance_interaction_matrix_matches_finite_differences_of_renders(smooth_scene):
    # Renders are 8-bit: a step must move the image by a fraction of a pixel that survives the
    # rounding, and no more than the texture is linear over.  Measured relative errors (norm
    # over the region, this pose): vx, vy, wx, wy 6 % at h = 3e-3; vz, wz (motion grows from 0
    # at the centre) 39 % at 3e-3, 15 % at 1e-2, 9 % at 2e-2.  Tolerance: 10 % per column.
    X_WC = se3.pose([0.02, -0.01, 1.0], np.radians([3, -2, 5])).inverse()
    I, Z = smooth_scene.render(X_WC)
    feature = Luminance(CAMERA, border=8)
    L = feature.interaction_matrix(I, Z)
    for k, h in enumerate((3e-3, 3e-3, 2e-2, 3e-3, 3e-3, 2e-2)):
        e = np.zeros(6)
        e[k] = 1.0
        plus = feature.value(smooth_scene.render(X_WC @ se3.se3_exp(e, h))[0])
        minus = feature.value(smooth_scene.render(X_WC @ se3.se3_exp(e, -h))[0])
        fd = (plus - minus) / (2 * h)
        assert np.linalg.norm(L[:, k] - fd) <= 0.10 * np.linalg.norm(fd), k


def test_grey_image_converts_once_and_applies_light_changes():
    from pydrake.systems.sensors import ImageRgba8U
    system = GreyImage(4, 3, light_changes=[(1.0, 0.5), (2.0, 2.0)])
    context = system.CreateDefaultContext()
    image = ImageRgba8U(4, 3)
    image.mutable_data[:] = 200
    system.GetInputPort("color_image").FixValue(context, image)
    for t, expected in ((0.0, 200.0), (1.0, 100.0), (1.5, 100.0), (2.0, 255.0)):   # 400 clips at 255
        context.SetTime(t)
        grey = system.GetOutputPort("image").Eval(context)
        assert grey.dtype == np.float32 and grey.shape == (3, 4)
        assert np.allclose(grey, expected, atol=0.6), t
    with pytest.raises(ValueError, match="light change"):
        GreyImage(4, 3, light_changes=[(1.0, -1.0)])


def test_the_robot_sees_at_the_goal_what_the_desired_image_shows(tmp_path):
    # the desired image comes from the panel alone (TexturedScene); the station renders the
    # whole workcell: at the goal the panel fills the region, so the two must agree
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource
    from drake_vs.app import builders, photometric_setup
    from drake_vs.diagrams.station import MakeStation
    sc = load_scenario(scenario_path("photometric_robot.yaml"))
    world = builders.make_eye_in_hand_setup(sc)
    panel = photometric_setup.panel_files(sc, str(tmp_path))
    q = np.asarray(sc.goal.q, dtype=float)
    builder = DiagramBuilder()
    station = MakeStation(builder, world.robot_config, q, world.camera, world.sensor, X_WO=world.X_WO, panel=panel)
    hold = builder.AddSystem(ConstantVectorSource(np.concatenate([q, np.zeros(q.size)])))
    builder.Connect(hold.get_output_port(), station.GetInputPort("desired_state"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(world.sensor.output_delay + 1e-3)
    context = simulator.get_context()
    port = station.GetOutputPort("color_image")
    color = port.Eval(port.get_system().GetMyContextFromRoot(context)).data
    seen = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGBA2GRAY).astype(float)
    scene = TexturedScene(world.camera, panel, world.X_WO)
    desired, _ = scene.render(builders.desired_X_WC(sc))
    region = Luminance(world.camera, sc.servo.scheme.border)
    assert np.sqrt(np.mean((region.value(seen) - region.value(desired)) ** 2)) < 1.0


@pytest.mark.slow
def test_robot_converges_with_rendered_images_in_the_loop(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["run", scenario_path("photometric_robot.yaml"), "--out", str(out), "--quiet"]) == \
        runner.EXIT_CONVERGED
    s = json.loads((out / "summary.json").read_text())
    assert s["final_position_error"] < 1e-3 and s["final_rotation_error_deg"] < 0.1
    assert s["limits_exceeded"] == []
    assert (out / "joints.png").exists() and (out / "images.png").exists()


@pytest.mark.slow
def test_pca_trains_once_then_reads_its_cache(tmp_path):
    path = scenario_path("subspace_plane.yaml")
    first = runner.run(scenario=path, out_dir=str(tmp_path / "a"), make_plots=False)
    assert first.summary["subspace"]["from_cache"] is False
    assert first.status.value == "converged"
    assert first.summary["final_position_error"] < 1e-3 and first.summary["final_rotation_error_deg"] < 0.1
    assert os.path.exists(first.summary["subspace"]["cache"])
    again = runner.run(scenario=path, out_dir=str(tmp_path / "b"), make_plots=False)
    assert again.summary["subspace"]["from_cache"] is True
    assert np.array_equal(again.log["X_WC_x"], first.log["X_WC_x"])


@pytest.mark.slow
def test_dct_converges_from_the_reference_start():
    sc = load_scenario(scenario_path("subspace_plane.yaml"), ["servo.scheme.subspace=!Dct {k: 32}"])
    r = runner.run(scenario=sc, make_plots=False)
    assert r.status.value == "converged"
    assert r.summary["final_position_error"] < 1e-3 and r.summary["final_rotation_error_deg"] < 0.1


@pytest.mark.slow
def test_a_light_change_is_reported_not_hidden():
    # the light dims to 70 % after the servo has converged (at 7 s, iteration 176): brightness
    # constancy fails, the error cannot return to zero, and the run says not converged
    sc = load_scenario(scenario_path("photometric_plane.yaml"), ["target.texture.light_changes=[[8.0, 0.7]]"])
    r = runner.run(scenario=sc, make_plots=False)
    assert r.status.value == "not_converged"
    e = r.log["image_error_rms"]
    t = r.log["t"]
    assert e[(t > 7.5) & (t < 8.0)].max() < 0.5 < 10.0 < e[-1]


def test_the_default_headlight_darkens_a_tilted_panel(tmp_path):
    # the renderer's default light is a headlight: Lambertian shading by the angle between the
    # panel's normal and the view axis; L_I assumes constant brightness (docs/direct_vs.md)
    path = str(tmp_path / "grey.png")
    rng = np.random.default_rng(0)
    cv2.imwrite(path, np.clip(200 + rng.normal(0, 3, (64, 64)), 0, 255).astype(np.uint8))
    scene = TexturedScene(CAMERA, write_panel_model(path, (2.0, 2.0), str(tmp_path)), se3.pose([0, 0, 0]))
    means = []
    for tilt in (0, 15, 30, 45):
        X_CO = se3.pose([0, 0, 1.0]) @ se3.pose([0, 0, 0], np.radians([tilt, 0, 0]))
        I, _ = scene.render(X_CO.inverse())
        means.append(float(I[50:70, 70:90].mean()))
    ratios = np.array(means) / means[0]
    assert np.all(np.diff(ratios) < 0)
    assert np.allclose(ratios, [1.0, 0.97, 0.87, 0.71], atol=0.02), ratios


def test_grey_image_occlusion_covers_its_share_from_its_start():
    from drake_vs.systems.grey_image import GreyImage
    from pydrake.systems.sensors import ImageRgba8U
    system = GreyImage(320, 240, occlusion=(1.0, 0.2, 7.0))
    context = system.CreateDefaultContext()
    color = ImageRgba8U(320, 240)
    color.mutable_data[:] = 200
    system.GetInputPort("color_image").FixValue(context, color)
    context.SetTime(0.5)
    assert np.all(system.GetOutputPort("image").Eval(context) == 200)
    context.SetTime(1.0)
    I = system.GetOutputPort("image").Eval(context)
    box = I == 7.0
    assert box.mean() == pytest.approx(0.2, abs=0.005)
    assert box[-1, -1] and not box[0, 0] and np.all(I[~box] == 200)
    with pytest.raises(ValueError, match="area in"):
        GreyImage(4, 3, occlusion=(0.0, 1.5, 0.0))
