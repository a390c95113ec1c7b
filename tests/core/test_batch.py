"""drake_vs.core.batch: the vectorised IBVS stepper against the scalar law and the Drake diagram."""
from pathlib import Path

import numpy as np
import pytest

from drake_vs.app import builders as setup
from drake_vs.core.batch import BatchFreeFlyingIbvs, batch_se3_exp, batch_servo_step
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.features.point import point_interaction_matrix
from drake_vs.core.gain import ConstantGain
from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.linalg import DampedLeastSquares
from drake_vs.core.se3 import se3_exp
from drake_vs.core.task import ServoLaw

SCENARIO = Path(__file__).resolve().parents[2] / "diagrams" / "ibvs_four_points.yaml"
CAMERA = CameraIntrinsics(640, 480, 800.0, 800.0, 319.5, 239.5)
INTERACTIONS = ("current", "desired", "mean")


def _hat(xy, Z, xy_star, Z_star, interaction):
    L = point_interaction_matrix(xy, Z)
    L_star = point_interaction_matrix(xy_star, Z_star)
    return {"current": L, "desired": L_star, "mean": 0.5 * (L + L_star)}[interaction]


def _configurations(rng, R, n, max_cond=1e3):
    """R random views of n points (normalised coordinates, depths in m), every L_hat well conditioned."""
    out = []
    while len(out) < R:
        xy = rng.uniform(-0.4, 0.4, (n, 2))
        Z = rng.uniform(0.5, 2.5, n)
        xy_star = rng.uniform(-0.4, 0.4, (n, 2))
        Z_star = rng.uniform(0.5, 2.5, n)
        if all(np.linalg.cond(_hat(xy, Z, xy_star, Z_star, i)) < max_cond for i in INTERACTIONS):
            out.append((xy, Z, xy_star, Z_star))
    return [np.array(a) for a in zip(*out)]


def _reference(xy, Z, xy_star, Z_star, gain, interaction, inverse=None):
    """The scalar law, one run at a time: PointIbvs.compute(...).twist."""
    law = ServoLaw(interaction=interaction, gain=ConstantGain(gain),
                   **({"inverse": inverse} if inverse is not None else {}))
    twists = []
    for r in range(len(xy)):
        task = PointIbvs(camera=CAMERA, desired_xy=xy_star[r], desired_depth=Z_star[r], law=law)
        twists.append(task.compute(xy[r], Z[r]).twist)
    return np.array(twists)


def _rel(a, b):
    return np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b, axis=-1)


# --- (a) the batched law equals the scalar law ------------------------------------------------

@pytest.mark.parametrize("interaction", INTERACTIONS)
@pytest.mark.parametrize("n", [4, 6])
def test_batch_servo_step_matches_point_ibvs(interaction, n):
    rng = np.random.default_rng(1000 * n + INTERACTIONS.index(interaction))
    xy, Z, xy_star, Z_star = _configurations(rng, 50, n)
    v = batch_servo_step(xy, Z, xy_star, Z_star, gain=0.7, interaction=interaction)
    ref = _reference(xy, Z, xy_star, Z_star, 0.7, interaction)
    assert v.shape == (50, 6)
    assert np.all(np.linalg.norm(ref, axis=1) > 1e-3)      # a twist worth comparing
    assert np.max(_rel(v, ref)) < 1e-9


def test_batch_servo_step_broadcasts_goal_and_per_run_gain():
    rng = np.random.default_rng(7)
    xy, Z, xy_star, Z_star = _configurations(rng, 20, 4)
    goal, goal_Z = xy_star[0], Z_star[0]
    gains = rng.uniform(0.1, 2.0, 20)
    v = batch_servo_step(xy, Z, goal, goal_Z, gain=gains, interaction="mean")
    for r in range(20):
        ref = _reference(xy[r:r + 1], Z[r:r + 1], goal[None], goal_Z[None], gains[r], "mean")[0]
        assert _rel(v[r], ref) < 1e-9
    # a run's twist does not depend on the other runs in the batch
    assert np.max(_rel(batch_servo_step(xy[5:6], Z[5:6], goal, goal_Z, gains[5], "mean")[0],
                       v[5])) < 1e-12


def test_batch_servo_step_rejects_bad_input():
    xy = np.zeros((2, 4, 2))
    with pytest.raises(ValueError, match="Z_star"):
        batch_servo_step(xy, np.ones((2, 4)), xy, interaction="desired")
    with pytest.raises(ValueError, match="interaction"):
        batch_servo_step(xy, np.ones((2, 4)), xy, interaction="sideways")
    with pytest.raises(ValueError, match="at least 3"):
        batch_servo_step(np.zeros((2, 2, 2)), np.ones((2, 2)), np.zeros((2, 2)))


# --- (b) the vectorised SE(3) exponential equals Drake's -------------------------------------

def test_batch_se3_exp_matches_se3_exp():
    rng = np.random.default_rng(3)
    tw = rng.normal(size=(200, 6))
    tw[:100, 3:] *= rng.uniform(0.0, 3.0, (100, 1))             # angles up to ~ 3 rad at dt = 1
    tw[100:110, 3:] = 0.0                                      # pure translations
    angles = [0.0, 1e-9, 3e-7, 9e-4, 1.1e-3, 9e-3, 1.1e-2, 0.05, 1.0, 2.0, 3.0, 3.14, np.pi]
    for i, angle in enumerate(angles):                            # across the small-angle
        u = rng.normal(size=3)                                    # branches of both versions
        tw[110 + i, 3:] = angle * u / np.linalg.norm(u)
    for dt in (1.0, 0.04):
        X = batch_se3_exp(tw, dt)
        assert X.shape == (200, 4, 4)
        ref = np.array([se3_exp(t, dt).GetAsMatrix4() for t in tw])
        np.testing.assert_allclose(X, ref, rtol=0, atol=1e-12)
        Rm = X[:, :3, :3]
        np.testing.assert_allclose(Rm @ Rm.transpose(0, 2, 1), np.broadcast_to(np.eye(3), Rm.shape),
                                   atol=1e-14)


# --- (c) the batched free-flying loop reproduces the Drake diagram ---------------------------

@pytest.fixture(scope="module")
def four_points_run():
    from drake_vs.app.builders import make_diagram, make_stop_rule
    from drake_vs.diagrams.simulation import simulate
    from drake_vs.app.scenario import load_scenario

    sc = load_scenario(str(SCENARIO))
    sim = simulate(make_diagram(sc), make_stop_rule(sc))
    return sc, sim.records


def _batch(sc, X_WC, **kw):
    xy_star, Z_star = setup.desired_features(sc)
    return BatchFreeFlyingIbvs(X_WC, setup.target_points_W(sc), xy_star, sc.platform.period,
                               sc.servo.gain.value, **kw)


def test_batch_free_flying_reproduces_drake_diagram(four_points_run):
    sc, records = four_points_run
    ref = records["diagnostics"][:100, 0]                    # ||s - s*|| at steps 0..99
    assert len(ref) == 100 and ref[-1] < 0.5 * ref[0]        # the run does converge
    X0 = setup.initial_X_WC(sc).GetAsMatrix4()
    batch = _batch(sc, np.repeat(X0[None], 3, axis=0))
    errs = []
    for _ in range(100):
        err, visible = batch.step()
        assert visible.shape == (3,) and visible.all()
        errs.append(err)
    errs = np.array(errs)                                     # (100 steps, 3 runs)
    np.testing.assert_allclose(errs, np.repeat(ref[:, None], 3, axis=1), rtol=1e-9, atol=0)
    # the command of step 99 and the pose after it match the diagram's log too
    np.testing.assert_allclose(batch.twist, np.repeat(records["twist"][99][None], 3, 0),
                               rtol=0, atol=1e-9 * np.abs(records["twist"][99]).max())
    np.testing.assert_allclose(batch.X_WC[:, :3, 3], np.repeat(records["pose"][100][None, 4:], 3, 0),
                               rtol=0, atol=1e-9)


def test_batch_runs_are_independent(four_points_run):
    sc, records = four_points_run
    ref = records["diagnostics"][:100, 0]
    X0 = setup.initial_X_WC(sc).GetAsMatrix4()
    X = np.repeat(X0[None], 3, axis=0)
    X[1, :3, 3] += [0.05, -0.03, 0.1]                        # a different run in the middle
    batch = _batch(sc, X)
    errs = np.array([batch.step()[0] for _ in range(100)])
    np.testing.assert_allclose(errs[:, [0, 2]], np.repeat(ref[:, None], 2, axis=1), rtol=1e-9, atol=0)
    assert np.max(np.abs(errs[:, 1] - ref) / ref) > 1e-2


def test_batch_holds_a_run_with_a_point_behind_the_camera(four_points_run):
    sc, _ = four_points_run
    X0 = setup.initial_X_WC(sc).GetAsMatrix4()
    X = np.repeat(X0[None], 2, axis=0)
    X[1, :3, 3] = 0.0                                        # camera at the target's centre
    X[1, :3, :3] = np.diag([1.0, -1.0, -1.0])                 # looking away from the points
    batch = _batch(sc, X)
    err, visible = batch.step()
    assert visible.tolist() == [True, False]
    assert np.isfinite(err[0]) and np.isnan(err[1])
    np.testing.assert_array_equal(batch.twist[1], np.zeros(6))
    np.testing.assert_array_equal(batch.X_WC[1], X[1])       # held still
    assert not np.allclose(batch.X_WC[0], X[0])              # the other run moved


# --- (d) damping ------------------------------------------------------------------------------

def test_damping_changes_the_twist_and_equals_damped_least_squares():
    rng = np.random.default_rng(11)
    xy, Z, xy_star, Z_star = _configurations(rng, 20, 4)
    v0 = batch_servo_step(xy, Z, xy_star, Z_star, gain=0.5)
    v1 = batch_servo_step(xy, Z, xy_star, Z_star, gain=0.5, damping=0.3)
    assert np.min(_rel(v1, v0)) > 1e-3                       # the effect is visible
    ref = _reference(xy, Z, xy_star, Z_star, 0.5, "current", DampedLeastSquares(0.3))
    assert np.max(_rel(v1, ref)) < 1e-9


def test_rank_deficient_runs_get_nan_unless_damped():
    rng = np.random.default_rng(5)
    xy, Z, xy_star, Z_star = _configurations(rng, 3, 4)
    xy[1] = xy[1, :1]                                        # run 1: four coincident points, rank 2
    Z[1] = Z[1, 0]
    v = batch_servo_step(xy, Z, xy_star, Z_star)
    assert np.isnan(v[1]).all() and np.isfinite(v[[0, 2]]).all()
    ref = _reference(xy, Z, xy_star, Z_star, 0.5, "current")
    assert np.max(_rel(v[[0, 2]], ref[[0, 2]])) < 1e-9     # the other runs are unaffected
    vd = batch_servo_step(xy, Z, xy_star, Z_star, damping=0.05)
    assert np.isfinite(vd).all()
    ref_d = _reference(xy, Z, xy_star, Z_star, 0.5, "current", DampedLeastSquares(0.05))
    assert np.max(_rel(vd, ref_d)) < 1e-9


def _collinear(rng, R, n=4):
    """R views of n points on a 3D line (so collinear in the image): L has rank < 6."""
    P0 = np.column_stack([rng.uniform(-0.2, 0.2, (R, 2)), rng.uniform(0.8, 1.5, R)])
    D = rng.normal(size=(R, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    P = P0[:, None, :] + rng.uniform(-0.2, 0.2, (R, n, 1)) * D[:, None, :]
    return P[..., :2] / P[..., 2:], P[..., 2]


def test_collinear_points_get_nan_unless_damped():
    rng = np.random.default_rng(17)
    xy, Z = _collinear(rng, 200)
    xy_star, Z_star = _configurations(rng, 200, 4)[2:]
    assert np.max(np.linalg.svd(point_interaction_matrix(xy, Z), compute_uv=False)[:, -1]) < 1e-12
    v = batch_servo_step(xy, Z, xy_star, Z_star)
    assert np.mean(np.isnan(v).all(axis=1)) > 0.95          # roundoff may hide a few, not more
    vd = batch_servo_step(xy, Z, xy_star, Z_star, damping=0.05)
    ref = _reference(xy, Z, xy_star, Z_star, 0.5, "current", DampedLeastSquares(0.05))
    assert np.max(_rel(vd, ref)) < 1e-9


def test_damped_batch_run_differs_from_undamped(four_points_run):
    sc, _ = four_points_run
    X0 = setup.initial_X_WC(sc).GetAsMatrix4()[None]
    plain, damped = _batch(sc, X0), _batch(sc, X0, damping=0.5)
    e0 = np.array([plain.step()[0][0] for _ in range(50)])
    e1 = np.array([damped.step()[0][0] for _ in range(50)])
    assert e0[0] == e1[0]                                    # same start
    assert np.all(np.diff(e1) < 0)                           # still converging
    assert np.max(np.abs(e1 - e0) / e0) > 1e-2               # but along another path


def test_batch_does_not_alias_the_callers_poses(four_points_run):
    sc, _ = four_points_run
    X0 = setup.initial_X_WC(sc).GetAsMatrix4()[None]        # Fortran-ordered, from Eigen
    before = X0.copy()
    batch = _batch(sc, X0)
    batch.step()
    np.testing.assert_array_equal(X0, before)
