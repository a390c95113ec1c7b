"""FrameCapture's region-of-interest rendering gives the full frame's pixels inside it."""
import numpy as np

from drake_vs.app.builders import make_diagram
from drake_vs.app.scenario import load_scenario
from drake_vs.systems.frame_capture import RoiRenderer

from support import scenario_path
import pytest

pytestmark = pytest.mark.slow     # whole-diagram runs


def test_roi_render_matches_the_full_frame():
    sc = load_scenario(scenario_path("eye_in_hand_ibvs.yaml"))
    system = make_diagram(sc)
    ctx = system.diagram.CreateDefaultContext()
    sg = system.diagram.GetSubsystemByName("scene_graph")
    query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx))
    capture = system.diagram.GetSubsystemByName("frame_capture")
    roi = capture._renderer
    full = RoiRenderer(roi.camera, roi.parent_id, roi.X_PC, roi.renderer, roi_margin=None)
    color_full, depth_full = full.render(query)
    hint = np.array([[300.0, 200.0], [360.0, 205.0], [355.0, 260.0], [298.0, 255.0]])
    (x0, y0, w, h), (dx0, dy0, dw, dh) = roi.windows(hint)
    assert w * h < 0.25 * roi.camera.width * roi.camera.height        # a real saving
    assert dw * dh < w * h                                             # the depth around the corners only
    assert x0 <= roi.camera.cx <= x0 + w and y0 <= roi.camera.cy <= y0 + h
    color, depth = roi.render(query, hint)
    inside = (slice(y0, y0 + h), slice(x0, x0 + w))
    depth_inside = (slice(dy0, dy0 + dh), slice(dx0, dx0 + dw))
    diff = np.abs(color[inside].astype(int) - color_full[inside].astype(int))
    assert diff.mean() < 0.05                                          # the same pixels
    np.testing.assert_allclose(depth[depth_inside], depth_full[depth_inside], atol=1e-5)
    outside = np.ones(color.shape[:2], bool)
    outside[inside] = False
    depth_outside = np.ones(color.shape[:2], bool)
    depth_outside[depth_inside] = False
    assert np.all(color[outside][:, :3] == 128) and np.all(np.isinf(depth[depth_outside]))
    assert roi.roi(None) == (0, 0, roi.camera.width, roi.camera.height)
    assert roi.roi(np.full(8, np.nan)) == (0, 0, roi.camera.width, roi.camera.height)


def test_the_tag_is_found_in_every_windowed_frame_of_an_exploring_arm():
    """broyden_robot's exploration turns and jerks the tag (+h, -2h, +h per joint): each
    frame renders only the window the last detection predicts, and the detector searches
    that window (and a pad of the blank around it: cut at the window's edge, ArUco missed
    the tag in 10 of the first 20 frames, measured), so no frame loses the tag."""
    from drake_vs.app.builders import make_stop_rule
    from drake_vs.diagrams.simulation import simulate
    sc = load_scenario(scenario_path("broyden_robot.yaml"), ["platform.meshcat=false", "stop.max_steps=20",
                                                             "stop.stop_at_threshold=false"])
    system = make_diagram(sc)
    windows = []
    renderer = system.diagram.GetSubsystemByName("frame_capture")._renderer
    render_at = renderer.render_at

    def spy(query, X_WC, hint=None, previous=None):
        out = render_at(query, X_WC, hint, previous)
        windows.append(renderer.last_window())
        return out
    renderer.render_at = spy
    sim = simulate(system, make_stop_rule(sc))
    visible = np.asarray(sim.records["visible"])
    full = (0, 0, renderer.camera.width, renderer.camera.height)
    assert visible.shape[0] == 20 and visible.min() == 1.0
    assert sum(w != full for w in windows) >= 15            # the frames were windows
