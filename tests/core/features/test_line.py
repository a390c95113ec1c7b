"""Image lines (rho, theta): value, orientation convention, L vs finite differences, plane
independence, and closed loops of FeatureTask on a square's edges and on one line."""
import numpy as np
import pytest

from drake_vs.core import se3
from drake_vs.core.feature_task import FeatureTask
from drake_vs.core.features.base import finite_difference_interaction_matrix, wrap_angle
from drake_vs.core.features.line import (ImageLine, line_interaction_matrix, polygon_edges,
                                         square_edges)
from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw

SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
GOAL = se3.pose([0.0, 0.0, 0.75])
START = se3.Pose([0.05, -0.05, 1.0], [5.0, -5.0, 30.0]).transform()


def _random_pose(rng):
    return se3.pose(rng.uniform([-0.1, -0.1, 0.6], [0.1, 0.1, 1.2]),
                    np.radians(rng.uniform(-25, 25, 3)))


def _random_line(rng):
    return ImageLine(rng.uniform(-0.15, 0.15, 3), rng.uniform(-0.15, 0.15, 3))


@pytest.mark.parametrize("seed", range(6))
def test_interaction_matrix_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    X_CO = _random_pose(rng)
    for f in square_edges(SQUARE) + [_random_line(rng)]:
        s = f.measure(X_CO)
        L = f.interaction_matrix(s, X_CO)
        L_fd = finite_difference_interaction_matrix(f, X_CO)
        assert L.shape == (2, 6)
        rel = np.abs(L - L_fd).max() / np.abs(L_fd).max()
        assert rel < 1e-5, (seed, rel)
        assert L[1, 5] == -1.0                      # theta against wz (Espiau et al. 1992)
        np.testing.assert_allclose(L_fd[1, 5], -1.0, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_interaction_matrix_does_not_depend_on_the_plane(seed):
    rng = np.random.default_rng(100 + seed)
    X_CO = _random_pose(rng)
    f = _random_line(rng)
    s = f.measure(X_CO)
    default = f.plane(X_CO)
    P = f.endpoints_C(X_CO)
    # the default plane contains the line, is perpendicular to the interpretation plane
    np.testing.assert_allclose(P @ default[:3] + default[3], 0.0, atol=1e-12)
    np.testing.assert_allclose(default[:3] @ np.cross(P[0], P[1]), 0.0, atol=1e-12)
    L = f.interaction_matrix(s, X_CO)
    for _ in range(3):
        other = f.plane(X_CO, direction_C=rng.normal(size=3))
        np.testing.assert_allclose(P @ other[:3] + other[3], 0.0, atol=1e-12)
        assert abs(other[3]) > 1e-3 and abs(abs(other[:3] @ default[:3]) - 1.0) > 1e-3
        np.testing.assert_allclose(f.interaction_matrix(s, X_CO, plane=other), L, atol=1e-9)
        np.testing.assert_allclose(f.interaction_matrix(s, X_CO, plane=-3.0 * other), L, atol=1e-9)
    with pytest.raises(ValueError, match="camera centre"):
        line_interaction_matrix(s[0], s[1], [1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("seed", range(5))
def test_value_against_the_projected_endpoints(seed):
    rng = np.random.default_rng(200 + seed)
    X_CO = _random_pose(rng)
    f = _random_line(rng)
    rho, theta = f.measure(X_CO)
    assert -np.pi < theta <= np.pi
    P = X_CO.multiply(f.points_O.T).T
    p = P[:, :2] / P[:, 2:3]
    normal = np.array([np.cos(theta), np.sin(theta)])
    np.testing.assert_allclose(p @ normal, rho, atol=1e-12)        # both images on the line
    d = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
    np.testing.assert_allclose(normal, [d[1], -d[0]], atol=1e-12)  # p1 -> p2 turned by -90 deg
    cross = p[0, 0] * p[1, 1] - p[1, 0] * p[0, 1]
    np.testing.assert_allclose(rho, cross / np.linalg.norm(p[1] - p[0]), atol=1e-12)
    # the reversed line is the other representation of the same image line
    r2, t2 = ImageLine(f.points_O[1], f.points_O[0]).measure(X_CO)
    np.testing.assert_allclose([r2, np.cos(t2), np.sin(t2)], [-rho, -normal[0], -normal[1]],
                               atol=1e-12)
    # and L of the other representation: L_rho negated, L_theta unchanged
    plane = f.plane(X_CO)
    L = line_interaction_matrix(rho, theta, plane)
    L2 = line_interaction_matrix(r2, t2, plane)
    np.testing.assert_allclose(L2, [-L[0], L[1]], atol=1e-12)


def test_square_at_the_goal_and_outward_normals():
    lines = square_edges(SQUARE)
    s = np.array([f.measure(GOAL) for f in lines])
    np.testing.assert_allclose(s[:, 0], 0.1 / 0.75, atol=1e-12)     # rho > 0: the origin inside
    np.testing.assert_allclose(wrap_angle(s[:, 1] - [-np.pi / 2, 0.0, np.pi / 2, np.pi]), 0.0,
                               atol=1e-12)
    assert len(polygon_edges(SQUARE, closed=False)) == 3
    with pytest.raises(ValueError):
        square_edges(SQUARE[:3])


def test_theta_wrap_and_continuity():
    f = square_edges(SQUARE)[3]                      # theta* = pi, on the wrap
    s_star = f.measure(GOAL)
    e_prev = None
    for a in np.radians(np.arange(-180.0, 181.0, 5.0)):     # the camera turned about its axis
        X = se3.pose([0.0, 0.0, 0.0], [0.0, 0.0, a]).inverse() @ GOAL
        s = f.measure(X)
        assert -np.pi < s[1] <= np.pi
        e = f.error(s, s_star)
        np.testing.assert_allclose(e[0], 0.0, atol=1e-12)
        # the image turns by -a about the principal point: theta - theta* = -a (wrapped)
        np.testing.assert_allclose(e[1], wrap_angle(-a), atol=1e-9)
        if e_prev is not None and abs(a) < np.pi - 1e-9:
            assert abs(wrap_angle(e[1] - e_prev[1])) < np.radians(5.01)
        e_prev = e
    np.testing.assert_allclose(f.error([0.1, -np.pi + 0.01], [0.1, np.pi - 0.01]), [0.0, 0.02],
                               atol=1e-12)


def test_continuous_through_rho_zero():
    """The line slides across the principal point: rho changes sign, theta does not jump."""
    f = square_edges(SQUARE)[1]                      # x = 0.1 edge, normal +x at the goal
    prev = None
    for tx in np.linspace(-0.05, 0.25, 61):         # camera moves right along x
        s = f.measure(se3.pose([-tx, 0.0, 0.75], [0.0, 0.0, 0.2]))
        if prev is not None:
            assert abs(s[0] - prev[0]) < 0.01 and abs(wrap_angle(s[1] - prev[1])) < 1e-9
        prev = s
    assert prev[0] < -0.1                            # rho went through 0 to negative values


def test_degenerate_lines_are_refused():
    with pytest.raises(ValueError, match="behind"):
        square_edges(SQUARE)[0].measure(se3.pose([0, 0, -1.0]))
    with pytest.raises(ValueError, match="camera centre"):
        ImageLine([0.0, 0.0, 0.5], [0.0, 0.0, 1.0]).measure(se3.pose([0, 0, 0.0]))
    with pytest.raises(ValueError, match="distinct"):
        ImageLine([0.0, 0.0, 0.5], [0.0, 0.0, 0.5])


def _run(task, X, steps=300, T=0.04):
    twists, errors = [], []
    for _ in range(steps):
        out = task.compute(X_CO=X)
        twists.append(out.twist)
        errors.append(out.error)
        X = se3.se3_exp(out.twist, T).inverse() @ X
    return X, np.array(twists), np.array(errors), out


def test_closed_loop_on_the_square_edges_reaches_the_goal():
    task = FeatureTask(square_edges(SQUARE), X_CdO=GOAL, law=ServoLaw(gain=ConstantGain(0.5)))
    assert task.terms(X_CO=START).details["rank"] == 6
    X, twists, errors, out = _run(task, START)
    dist, angle = se3.pose_error(X, GOAL)
    assert dist < 1e-3 and np.degrees(angle) < 0.1, (dist, np.degrees(angle))
    assert out.details["rank"] == 6
    assert np.abs(errors[:, 1::2]).max() < np.pi / 2   # theta errors wrapped (theta* = pi edge)


def test_closed_loop_on_one_line_rank_two_minimum_norm():
    line = square_edges(SQUARE)[0]
    task = FeatureTask([line], X_CdO=GOAL, law=ServoLaw(gain=ConstantGain(0.5)))
    terms = task.terms(X_CO=START)
    assert terms.details["rank"] == 2
    X, twists, errors, out = _run(task, START)
    norms = np.linalg.norm(errors, axis=1)
    assert norms[-1] < 1e-2 * norms[0]
    assert np.all(np.diff(norms) <= 1e-12)             # monotone decay
    speeds = np.linalg.norm(twists, axis=1)
    assert speeds.max() <= 1.01 * speeds[0] and speeds[-1] < 1e-2 * speeds[0]
    # minimum norm: the twist lies in the row space of L (nothing in its null space)
    L = line.interaction_matrix(line.measure(START), START)
    v0 = twists[0]
    np.testing.assert_allclose(v0, np.linalg.pinv(L) @ (L @ v0), atol=1e-12)
    dist, _ = se3.pose_error(X, START)
    assert dist < 0.1                                  # the camera stays near where it started
    np.testing.assert_allclose(line.measure(X), task.s_star, atol=5e-3)
