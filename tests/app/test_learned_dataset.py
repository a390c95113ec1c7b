"""The learned features' data set: views around the goal, labels, augmentations, the cache."""
import numpy as np
import pytest

from drake_vs.app import builders
from drake_vs.app.errors import ScenarioError
from drake_vs.app.learned_dataset import Sampling, label, make_dataset, view_offsets
from drake_vs.app.scenario import load_scenario
from drake_vs.core import se3
from drake_vs.perception.augment import augment

from support import scenario_path


def test_views_labels_and_cache(tmp_path):
    sc = load_scenario(scenario_path("photometric_plane.yaml"))
    sampling = Sampling(views=6, translation=0.04, rotation_deg=4.0, seed=3)
    data = make_dataset(sc, sampling, str(tmp_path))
    assert data.regions.shape == (6, 220, 300) and data.labels.shape == (6, 6) and not data.from_cache
    X_goal = builders.desired_X_WC(sc)
    for X_WC, y in zip(data.views, data.labels):
        # the label is the goal camera seen from the view: X_C_Cd = X_WC^-1 X_goal
        from pydrake.math import RigidTransform
        X = RigidTransform(X_WC).inverse() @ X_goal
        np.testing.assert_allclose(y[:3], X.translation(), atol=1e-12)
        np.testing.assert_allclose(y[3:], se3.theta_u(X.rotation()), atol=1e-12)
    assert np.abs(data.labels[:, :3]).max() <= 0.04 * np.sqrt(3) + 1e-9
    again = make_dataset(sc, sampling, str(tmp_path))
    assert again.from_cache and again.path == data.path
    np.testing.assert_array_equal(again.regions, data.regions)
    other = make_dataset(sc, Sampling(views=6, translation=0.04, rotation_deg=4.0, seed=4), str(tmp_path))
    assert other.path != data.path and not np.array_equal(other.labels, data.labels)


def test_offsets_are_seeded_and_within_their_ranges():
    s = Sampling(views=50, translation=0.02, rotation_deg=3.0, seed=9)
    a, b = view_offsets(s), view_offsets(s)
    assert all(np.array_equal(x.GetAsMatrix4(), y.GetAsMatrix4()) for x, y in zip(a, b))
    t = np.array([x.translation() for x in a])
    assert np.abs(t).max() <= 0.02 and np.abs(t).max() > 0.015
    np.testing.assert_allclose(label(a[0])[:3], a[0].inverse().translation())


def test_augmentations_are_seeded_bounded_and_do_what_they_say():
    I = np.full((60, 80), 100.0)
    a = augment(I, np.random.default_rng(1), light=0.3, noise=0.0, light_offset=0.0, occluder_rate=0.0)
    b = augment(I, np.random.default_rng(1), light=0.3, noise=0.0, light_offset=0.0, occluder_rate=0.0)
    np.testing.assert_array_equal(a, b)
    assert 100 * 0.7 * 0.85 <= a.min() and a.max() <= 100 * 1.3 * 1.15      # gain and side ramp
    assert np.ptp(a[0]) > 0 and np.allclose(a[:, 0], a[0, 0])             # a horizontal ramp
    occluded = augment(I, np.random.default_rng(2), light=0.0, noise=0.0, light_offset=0.0,
                       occluder_rate=1.0, occluder_area=0.2)
    share = np.mean(occluded != 100.0)
    assert 0 < share <= 0.2 + 0.02
    noisy = augment(I, np.random.default_rng(3), light=0.0, light_offset=0.0, noise=5.0, occluder_rate=0.0)
    assert abs(np.std(noisy - I) - 5.0) < 0.3
    assert augment(np.full((4, 4), 250.0), np.random.default_rng(0), light=0.0, noise=50.0).max() <= 255


@pytest.mark.parametrize("kw, key", [(dict(views=1), "views"), (dict(rotation_deg=90.0), "rotation_deg"),
                                     (dict(light=1.0), "light"), (dict(occluder_area=0.9), "occluder_area")])
def test_bad_sampling_is_refused_with_its_key(kw, key):
    with pytest.raises(ScenarioError, match=f"sampling.{key}"):
        Sampling(**kw)


def test_a_point_scenario_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="photometric"):
        make_dataset(load_scenario(scenario_path("ibvs_four_points.yaml")), Sampling(views=2), str(tmp_path))


def test_corner_offsets_are_the_image_motion_of_the_region_corners():
    from pydrake.math import RigidTransform
    from drake_vs.app.learned_dataset import corner_offsets, corner_points_W
    sc = load_scenario(scenario_path("photometric_plane.yaml"))
    X_goal = builders.desired_X_WC(sc)
    cam = builders.make_camera(sc)
    P_W = corner_points_W(sc, X_goal)
    np.testing.assert_allclose(P_W[:, 2], 0.0, atol=1e-12)           # on the panel (z = 0 in the world)
    # seen from the goal at the region's corner pixels (border 10)
    P_C = (P_W - X_goal.translation()) @ X_goal.rotation().matrix()
    u = cam.fx * P_C[:, 0] / P_C[:, 2] + cam.cx
    v = cam.fy * P_C[:, 1] / P_C[:, 2] + cam.cy
    np.testing.assert_allclose(np.column_stack([u, v]), [[10, 10], [309, 10], [309, 229], [10, 229]], atol=1e-9)
    # a fronto-parallel plane 1 m away, the camera moved dx sideways: every x shifts by -dx / Z
    dx, dz = 0.03, -0.1
    views = np.array([(X_goal @ RigidTransform([dx, 0.0, 0.0])).GetAsMatrix4(), X_goal.GetAsMatrix4(),
                      (X_goal @ RigidTransform([0.0, 0.0, dz])).GetAsMatrix4()])
    off = corner_offsets(P_W, views, X_goal)
    np.testing.assert_allclose(off[0, 0::2], -dx / 1.0, atol=1e-12)
    np.testing.assert_allclose(off[0, 1::2], 0.0, atol=1e-12)
    np.testing.assert_allclose(off[1], 0.0, atol=1e-15)
    # backing away by |dz| scales the coordinates by Z / (Z - dz)
    xy = P_C[:, :2] / P_C[:, 2:3]
    np.testing.assert_allclose(off[2], (xy * (1.0 / (1.0 - dz)) - xy).ravel(), atol=1e-12)


def test_look_at_views_aim_at_the_fixation_point():
    s = Sampling(views=20, translation=0.03, rotation_deg=0.0, look_at=True, seed=5)
    for X in view_offsets(s, fixation_depth=1.0):
        p = X.inverse().multiply(np.array([0.0, 0.0, 1.0]))       # the fixation point in the view
        np.testing.assert_allclose(p[:2], 0.0, atol=1e-12)
        assert p[2] > 0.9
    jittered = view_offsets(Sampling(views=20, translation=0.03, rotation_deg=2.0, look_at=True, seed=5), 1.0)
    offsets = [X.inverse().multiply(np.array([0.0, 0.0, 1.0]))[:2] for X in jittered]
    assert 0 < np.abs(offsets).max() < np.tan(np.radians(2.0 * np.sqrt(3))) * 1.1
    with pytest.raises(ValueError, match="fixation depth"):
        view_offsets(s)


def test_occluders_are_placed_in_the_scene(tmp_path):
    sc = load_scenario(scenario_path("photometric_plane.yaml"))
    clean = make_dataset(sc, Sampling(views=8, light=0, light_offset=0, noise=0, occluder_rate=0, seed=2), str(tmp_path))
    boxed = make_dataset(sc, Sampling(views=8, light=0, light_offset=0, noise=0, occluder_rate=1.0, seed=2),
                         str(tmp_path))
    np.testing.assert_array_equal(boxed.views, clean.views)            # the same views, the boxes added
    changed = np.abs(boxed.regions - clean.regions) > 2.0
    share = changed.reshape(8, -1).mean(axis=1)
    # every view has a plate covering part of it (31 % to 100 % of 20 % of the image, less
    # what falls outside the region), never the whole region
    assert np.all(share > 0.005) and np.all(share < 0.35), share
    with pytest.raises(ScenarioError, match="sampling.occluders"):
        Sampling(occluders="sky")
