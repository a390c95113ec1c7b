"""The learned embedding's interaction matrix L_f = (df/dI) L_I against finite differences of
f over Drake renders under small camera twists (the chain the law uses)."""
import numpy as np
import pytest

pytest.importorskip("torch", reason="the learned features need the 'learned' extra (torch)")

from drake_vs.core import se3  # noqa: E402
from drake_vs.core.features.luminance import Luminance  # noqa: E402
from drake_vs.core.photometric import PhotometricTask  # noqa: E402
from drake_vs.core.task import ServoLaw  # noqa: E402
from drake_vs.perception.learned_embedding import EncoderSpec, LearnedEmbedding, build_network  # noqa: E402

from support import smooth_camera  # noqa: E402

CAMERA = smooth_camera()


def test_embedding_interaction_matrix_matches_finite_differences_of_renders(smooth_scene):
    # the steps of tests/diagrams/test_photometric.py (8-bit renders: a step must survive the
    # rounding); there L_I itself is within 10 % per column; f of L_I: 3-11 % measured over
    # encoder seeds 1-3 (vz the largest), 12 % allowed
    X_WC = se3.pose([0.02, -0.01, 1.0], np.radians([3, -2, 5])).inverse()
    I, Z = smooth_scene.render(X_WC)
    feature = Luminance(CAMERA, border=8)
    spec = EncoderSpec(feature.shape, k=8, pool=2)
    f = LearnedEmbedding(build_network(spec, seed=1), spec)
    region = feature.value(I)
    L_f = f.project(feature.interaction_matrix(I, Z), region)
    assert L_f.shape == (8, 6)
    for k, h in enumerate((3e-3, 3e-3, 2e-2, 3e-3, 3e-3, 2e-2)):
        e = np.zeros(6)
        e[k] = 1.0
        plus = f.value(feature.value(smooth_scene.render(X_WC @ se3.se3_exp(e, h))[0]))
        minus = f.value(feature.value(smooth_scene.render(X_WC @ se3.se3_exp(e, -h))[0]))
        fd = (plus - minus) / (2 * h)
        assert np.linalg.norm(L_f[:, k] - fd) <= 0.12 * np.linalg.norm(fd), (k, L_f[:, k], fd)


def test_the_photometric_task_takes_the_embedding_as_its_feature(smooth_scene):
    X_goal = se3.pose([0.0, 0.0, 1.0]).inverse()
    X_WC = se3.pose([0.01, 0.0, 1.02], np.radians([0, 1, 2])).inverse()
    feature = Luminance(CAMERA, border=8)
    spec = EncoderSpec(feature.shape, k=8, pool=2)
    f = LearnedEmbedding(build_network(spec, seed=2), spec)
    I_star, _ = smooth_scene.render(X_goal)
    task = PhotometricTask(feature, I_star, ServoLaw(interaction="current"), depth=1.0, basis=f)
    I, _ = smooth_scene.render(X_WC)
    terms = task.terms(image=I)
    np.testing.assert_allclose(terms.s, f.value(feature.value(I)))
    np.testing.assert_allclose(terms.s_star, f.value(feature.value(I_star)))
    np.testing.assert_allclose(terms.L, f.jacobian(feature.value(I)) @ feature.interaction_matrix(I, 1.0))
