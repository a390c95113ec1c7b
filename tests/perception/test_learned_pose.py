"""The learned pose regressor's wrapper: outputs scaled to (t, theta u), the goal's bias removed."""
import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the learned features need the 'learned' extra (torch)")

from drake_vs.core import se3  # noqa: E402
from drake_vs.perception.learned_embedding import EncoderSpec, build_network  # noqa: E402
from drake_vs.perception.learned_pose import LearnedPose, pose_of  # noqa: E402

SPEC = EncoderSpec((96, 128), k=16, pool=2, arch="relu", per_image=True)
SCALE = [0.02, 0.03, 0.04, 0.05, 0.06, 0.07]


def _images():
    rng = np.random.default_rng(0)
    return rng.uniform(0, 255, SPEC.shape), rng.uniform(0, 255, SPEC.shape)


def test_pose_of_is_the_inverse_of_theta_u():
    label = np.array([0.01, -0.02, 0.03, 0.2, -0.1, 0.3])
    X = pose_of(label)
    np.testing.assert_allclose(X.translation(), label[:3], atol=1e-15)
    np.testing.assert_allclose(se3.theta_u(X.rotation()), label[3:], atol=1e-12)
    np.testing.assert_allclose(pose_of(np.zeros(6)).GetAsMatrix4(), np.eye(4), atol=0)


def test_label_is_the_network_output_scaled_less_its_output_at_the_goal():
    net = build_network(SPEC, 3, in_channels=2, outputs=6)
    desired, current = _images()
    raw = LearnedPose(net, SPEC, desired, SCALE, at_goal="keep")
    est = LearnedPose(net, SPEC, desired, SCALE)
    x = np.stack([(current - SPEC.mean) / SPEC.std, (desired - SPEC.mean) / SPEC.std])[None]
    with torch.no_grad():
        out = net(torch.from_numpy(x)).numpy()[0]
    np.testing.assert_allclose(raw.label(current), out * np.array(SCALE), rtol=1e-12)
    np.testing.assert_allclose(est.label(desired), 0.0, atol=0)          # the goal image: exactly zero
    np.testing.assert_allclose(est.label(current), raw.label(current) - raw.label(desired), atol=1e-15)
    X, seconds = est.estimate(current)
    assert seconds > 0
    np.testing.assert_allclose(X.translation(), est.label(current)[:3], atol=1e-15)


def test_bad_input_is_refused():
    net = build_network(SPEC, 3, in_channels=2, outputs=6)
    desired, _ = _images()
    with pytest.raises(ValueError, match="label scale"):
        LearnedPose(net, SPEC, desired, [0.0] * 6)
    with pytest.raises(ValueError, match="at_goal"):
        LearnedPose(net, SPEC, desired, SCALE, at_goal="zero")
