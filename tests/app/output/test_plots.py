"""The classic plots (drake_vs.app.output.plots), asserted on the matplotlib objects, not on pixels."""
import os
import types

import matplotlib.pyplot as plt
import numpy as np
import pytest

from drake_vs.app.output import plots
from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics

CAMERA = CameraIntrinsics(width=640, height=480, fx=800.0, fy=800.0, cx=319.5, cy=239.5)
GOAL_UV = np.array([[220.0, 140.0], [420.0, 140.0], [420.0, 340.0], [220.0, 340.0]])
TARGET_W = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])


def synthetic_log(N=60, *, n=4, m=8, nq=0, target=False, true_image=False, period=0.04, t0=0.0):
    """A log dict with the columns of a real ``log.csv`` (drake_vs.app.output.results.log_table):
    the points converge to GOAL_UV, the camera moves from (0.3, -0.2, -1.0) to (0, 0, -0.75)
    while turning about its optical axis."""
    t = t0 + period * np.arange(N)
    s = 1.0 - np.exp(-3.0 * np.arange(N) / max(N - 1, 1))           # 0 -> ~1
    log = {"t": t, "step": np.arange(N, dtype=float)}
    start_uv = GOAL_UV + np.array([[60.0, -30.0], [80.0, 10.0], [40.0, 50.0], [-20.0, 30.0]])
    uv = start_uv[None] + s[:, None, None] * (GOAL_UV - start_uv)[None]
    pixel = np.linalg.norm((uv - GOAL_UV[None]).reshape(N, -1), axis=1)
    log["error_norm"] = pixel / 800.0
    log["pixel_error_norm"] = pixel
    if true_image:
        log["true_pixel_error_norm"] = pixel * 0.9 + 0.2
    for i, c in enumerate(("vx", "vy", "vz", "wx", "wy", "wz")):
        log[c] = 0.01 * (i + 1) * np.exp(-3.0 * s)
    p0, p1 = np.array([0.3, -0.2, -1.0]), np.array([0.0, 0.0, -0.75])
    p = p0[None] + s[:, None] * (p1 - p0)[None]
    for i, c in enumerate("xyz"):
        log[f"X_WC_{c}"] = p[:, i]
    # theta-u of the camera: looking along +z world (at the target), tilted, turning about its optical axis
    R = [se3.rotation_from_theta_u([0.3, 0, 0]).multiply(se3.rotation_from_theta_u([0, 0, 0.8 * (1 - x)]))
         for x in s]
    rv = np.array([se3.theta_u(r) for r in R])
    for i, c in enumerate("xyz"):
        log[f"X_WC_r{c}"] = rv[:, i]
    e = (uv - GOAL_UV[None]).reshape(N, -1) / 800.0
    for i in range(m):
        log[f"e{i}"] = e[:, i % e.shape[1]]
    for i in range(n):
        log[f"u{i}"], log[f"v{i}"] = uv[:, i, 0], uv[:, i, 1]
    for i in range(n):
        log[f"depth{i}"] = np.full(N, 0.75)
    for i in range(n):
        log[f"depth_used{i}"] = np.full(N, 0.75)
    for i in range(nq):
        log[f"q{i}"] = 0.2 * i + 0.5 * s
    for i in range(nq):
        log[f"qdot{i}"] = np.gradient(log[f"q{i}"], period) if N > 1 else np.zeros(N)
    for i in range(n):
        log[f"visible{i}"] = np.ones(N)
    for c in ("condition_number", "gain", "saturation_scale", "valid", "scheme"):
        log[c] = np.ones(N)
    if target:
        log["X_WO_x"] = 0.02 * t
        log["X_WO_y"] = np.zeros(N)
        log["X_WO_z"] = np.zeros(N)
    return log


def with_dropped_frames(log, rows=(3, 4), inf_row=None):
    """``log`` with NaN where rows of features (and their errors) were dropped; an inf camera
    sample at ``inf_row``."""
    out = {k: np.array(v, dtype=float, copy=True) for k, v in log.items()}
    for k in out:
        if k[0] in "uve" and k[1:].isdigit() or k in ("pixel_error_norm", "error_norm"):
            out[k][list(rows)] = np.nan
    if inf_row is not None:
        out["X_WC_z"][inf_row] = -np.inf
        out["X_WC_x"][inf_row + 1] = np.nan
    return out


def lines(fig, gid):
    return [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == gid]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


# ------------------------------------------------------------------ error.png

def test_error_threshold_line_and_time_marker():
    log = synthetic_log(t0=0.5)
    fig = plots.figure_error(log, threshold_px=0.5, time_to_threshold=1.2)
    a_px, a_task, a_comp = fig.axes
    assert a_px.get_yscale() == "log" and a_task.get_yscale() == "log"
    thr = lines(fig, "pixel_threshold")
    assert len(thr) == 1 and thr[0].axes is a_px
    assert np.allclose(thr[0].get_ydata(), 0.5)
    # the threshold is on the stacked norm of 4 points: the label says so, and its RMS
    assert "0.5 px" in thr[0].get_label() and "4 points" in thr[0].get_label()
    assert "0.25 px RMS" in thr[0].get_label()
    marks = lines(fig, "time_to_threshold")
    assert {m.axes for m in marks} == {a_px, a_task, a_comp}
    for m in marks:                      # drawn at t[0] + time_to_threshold
        assert np.allclose(m.get_xdata(), 1.7)
    texts = [t for ax in fig.axes for t in ax.texts if t.get_gid() == "time_to_threshold_label"]
    assert texts and texts[0].get_text() == "after 1.2 s"         # the summary's time to threshold
    # the task error in its own panel, in task units
    assert lines(fig, "error_norm")[0].axes is a_task
    assert "task" in a_task.get_ylabel()
    assert "px" in a_px.get_ylabel()
    for ax in fig.axes:
        assert ax.get_ylabel()
    assert a_comp.get_xlabel() == "t (s)"
    assert fig.get_layout_engine() is not None        # no clipped labels


def test_error_nothing_drawn_without_threshold():
    fig = plots.figure_error(synthetic_log())
    assert not lines(fig, "pixel_threshold") and not lines(fig, "time_to_threshold")
    assert not lines(fig, "error_threshold")


def test_error_task_threshold_and_rms_threshold():
    fig = plots.figure_error(synthetic_log(), threshold_px=0.5, error_threshold=0.002, threshold_rms=True)
    assert np.allclose(lines(fig, "error_threshold")[0].get_ydata(), 0.002)
    thr = lines(fig, "pixel_threshold")[0]
    assert np.allclose(thr.get_ydata(), 0.5 * 2.0)          # 0.5 px RMS over 4 points: norm 1 px
    assert "0.5 px RMS per point" in thr.get_label()


def test_error_true_image_curve_when_present_and_different():
    fig = plots.figure_error(synthetic_log(true_image=True), threshold_px=2.0)
    assert lines(fig, "true_pixel_error_norm")
    assert "true image" in lines(fig, "pixel_threshold")[0].get_label()
    log = synthetic_log()
    log["true_pixel_error_norm"] = log["pixel_error_norm"].copy()
    assert not lines(plots.figure_error(log), "true_pixel_error_norm")


# ------------------------------------------------------------------ image_trajectories.png

def test_image_points_numbered_end_over_goal_legend_outside():
    log = synthetic_log()
    fig = plots.figure_image_trajectories(log, CAMERA, GOAL_UV)
    ax = fig.axes[0]
    numbers = {t.get_text(): t for t in ax.texts}
    assert set(numbers) == {"1", "2", "3", "4"}
    for i in range(4):                   # each number at its point's start
        assert np.allclose(numbers[str(i + 1)].xy, (log[f"u{i}"][0], log[f"v{i}"][0]))
        end, = lines(fig, f"end{i}")
        goal, = lines(fig, f"goal{i}")
        assert end.get_zorder() > goal.get_zorder()
        assert end.get_markerfacecolor() != "none"
        assert end.get_markersize() < goal.get_markersize()
        assert np.allclose(end.get_xydata(), [[log[f"u{i}"][-1], log[f"v{i}"][-1]]])
    assert ax.get_legend() is None and fig.legends          # the legend is outside the axes
    assert ax.get_xlabel() == "u (px)" and ax.get_ylabel() == "v (px)"


def test_image_markers_skip_dropped_frames():
    log = with_dropped_frames(synthetic_log(), rows=(0, 59))
    fig = plots.figure_image_trajectories(log, CAMERA, GOAL_UV)
    start, = lines(fig, "start0")
    end, = lines(fig, "end0")
    assert np.allclose(start.get_xydata(), [[log["u0"][1], log["v0"][1]]])
    assert np.allclose(end.get_xydata(), [[log["u0"][58], log["v0"][58]]])


# ------------------------------------------------------------------ camera_trajectory.png

def _ranges(ax3):
    return np.array([np.diff(ax3.get_xlim())[0], np.diff(ax3.get_ylim())[0], np.diff(ax3.get_zlim())[0]])


def _contains(ax3, P):
    P = P[np.all(np.isfinite(P), axis=1)]
    for lim, col in zip((ax3.get_xlim(), ax3.get_ylim(), ax3.get_zlim()), P.T):
        assert lim[0] <= col.min() and col.max() <= lim[1]


def test_camera_trajectory_equal_scale_frames_views():
    log = synthetic_log()
    fig = plots.figure_camera_trajectory(log, TARGET_W, goal_position=[0, 0, -0.75])
    ax3 = next(ax for ax in fig.axes if ax.name == "3d")
    r = _ranges(ax3)
    assert np.allclose(r, r[0])
    assert np.allclose(ax3.get_box_aspect() / ax3.get_box_aspect()[0], 1.0)
    P = np.column_stack([log["X_WC_x"], log["X_WC_y"], log["X_WC_z"]])
    _contains(ax3, P)
    _contains(ax3, TARGET_W)
    assert ax3.get_xlabel() and ax3.get_ylabel() and ax3.get_zlabel()
    # top (x-y) and side (x-z) views
    views = [ax for ax in fig.axes if ax.name != "3d"]
    assert sorted((ax.get_xlabel(), ax.get_ylabel()) for ax in views) == [("x (m)", "y (m)"), ("x (m)", "z (m)")]
    # camera frames: the first one at the start, its axes the columns of R_WC from theta-u
    zs = [ln for ln in ax3.get_lines() if ln.get_gid() == "frame_z"]
    assert 3 <= len(zs) <= plots.FRAME_SAMPLES
    x, y, z = zs[0].get_data_3d()
    seg = np.array([x[1] - x[0], y[1] - y[0], z[1] - z[0]])
    R = se3.rotation_from_theta_u([log["X_WC_rx"][0], log["X_WC_ry"][0], log["X_WC_rz"][0]]).matrix()
    assert np.allclose([x[0], y[0], z[0]], P[0])
    assert np.allclose(seg / np.linalg.norm(seg), R[:, 2])
    xs = [ln for ln in ax3.get_lines() if ln.get_gid() == "frame_x"]
    x, y, z = xs[0].get_data_3d()
    seg = np.array([x[1] - x[0], y[1] - y[0], z[1] - z[0]])
    assert np.allclose(seg / np.linalg.norm(seg), R[:, 0])         # theta-u, not roll-pitch-yaw
    assert not lines(fig, "target_path")


def test_camera_trajectory_target_path_in_all_views():
    log = synthetic_log(target=True, N=200)
    fig = plots.figure_camera_trajectory(log, TARGET_W)
    tp = lines(fig, "target_path")
    assert len(tp) == 3 and {ln.axes for ln in tp} == set(fig.axes)
    ax3 = next(ax for ax in fig.axes if ax.name == "3d")
    assert "target" in tp[0].get_label() or any("target" in ln.get_label() for ln in tp)
    _contains(ax3, np.column_stack([log["X_WO_x"], log["X_WO_y"], log["X_WO_z"]]))
    r = _ranges(ax3)
    assert np.allclose(r, r[0])


# ------------------------------------------------------------------ compare_*.png

def _run(log, status="converged"):
    return types.SimpleNamespace(log=log, summary={"status": status})


def test_comparison_limits_from_finite_data_and_labels():
    a = with_dropped_frames(synthetic_log(), inf_row=10)
    b = synthetic_log(N=30)
    b["X_WC_z"] = b["X_WC_z"] - 0.3
    figs = plots.figures_comparison([("ibvs", _run(a)), ("partitioned", _run(b, "not_converged"))],
                                    CAMERA, TARGET_W, GOAL_UV, threshold_px=0.5)
    assert set(figs) == set(plots.COMPARE_FILES)
    cam = figs["compare_camera.png"]
    ax3 = next(ax for ax in cam.axes if ax.name == "3d")
    finite = np.vstack([np.column_stack([r["X_WC_x"], r["X_WC_y"], r["X_WC_z"]]) for r in (a, b)] + [TARGET_W])
    finite = finite[np.all(np.isfinite(finite), axis=1)]
    lo, hi = finite.min(axis=0), finite.max(axis=0)
    span = float(np.max(hi - lo))
    for lim, l, h in zip((ax3.get_xlim(), ax3.get_ylim(), ax3.get_zlim()), lo, hi):
        assert np.all(np.isfinite(lim))
        assert lim[0] <= l and h <= lim[1]
        assert lim[1] - lim[0] <= span * 1.1 + 1e-9           # the data's range (+ margin), one scale
    r = _ranges(ax3)
    assert np.allclose(r, r[0])
    # no line point outside the box (the inf sample is a gap)
    for ln in ax3.get_lines():
        x, y, z = (np.asarray(c, dtype=float) for c in ln.get_data_3d())
        for lim, c in zip((ax3.get_xlim(), ax3.get_ylim(), ax3.get_zlim()), (x, y, z)):
            c = c[np.isfinite(c)]
            assert np.all((c >= lim[0] - 1e-9) & (c <= lim[1] + 1e-9))
    assert lines(cam, "start_ibvs") and lines(cam, "start_partitioned")
    for fig in figs.values():
        for ax in fig.axes:
            if not ax.axison:
                continue                    # a spare panel of the grid
            assert ax.get_xlabel() and ax.get_ylabel(), ax.get_title()
            if ax.name == "3d":
                assert ax.get_zlabel()
    image_axes = [ax for ax in figs["compare_image.png"].axes if ax.axison]
    assert [ax.get_xlabel() for ax in image_axes] == ["u (px)", "u (px)"]
    assert all(lines(figs["compare_image.png"], f"start{i}") for i in range(4))
    err = figs["compare_error.png"].axes[0]
    assert err.get_xlabel() == "t (s)" and "px" in err.get_ylabel()
    assert np.allclose(lines(figs["compare_error.png"], "pixel_threshold")[0].get_ydata(), 0.5)


def test_plot_comparison_writes_files(tmp_path):
    runs = [("ibvs", _run(synthetic_log(target=True))), ("pbvs", _run(synthetic_log(N=1)))]
    paths = plots.plot_comparison(str(tmp_path), runs, CAMERA, TARGET_W, GOAL_UV)
    assert [os.path.basename(p) for p in paths] == list(plots.COMPARE_FILES)
    assert all(os.path.getsize(p) > 0 for p in paths)


# ------------------------------------------------------------------ joints.png

def test_joint_limits_drawn_at_the_limits():
    log = synthetic_log(nq=6)
    limits = types.SimpleNamespace(position_lower=-np.arange(1.0, 7.0), position_upper=np.arange(1.0, 7.0),
                                   velocity_upper=np.full(6, 3.0))
    limits.position_upper[5] = np.inf            # an unbounded joint: no line
    fig = plots.figure_joints(log, limits)
    a_q, a_v = fig.axes
    for i in range(6):
        lo, = lines(fig, f"position_lower{i}")
        assert lo.axes is a_q and np.allclose(lo.get_ydata(), -(i + 1.0))
        assert lo.get_linestyle() == "--"
        vu, = lines(fig, f"velocity_upper{i}")
        vl, = lines(fig, f"velocity_lower{i}")
        assert vu.axes is a_v and np.allclose(vu.get_ydata(), 3.0) and np.allclose(vl.get_ydata(), -3.0)
    for i in range(5):
        assert np.allclose(lines(fig, f"position_upper{i}")[0].get_ydata(), i + 1.0)
    assert not lines(fig, "position_upper5")
    assert a_q.get_ylabel() and a_v.get_ylabel() and a_v.get_xlabel() == "t (s)"
    # position limits only (no velocity_upper): no velocity lines; none without limits
    fig = plots.figure_joints(log, types.SimpleNamespace(position_lower=-np.ones(6), position_upper=np.ones(6)))
    assert lines(fig, "position_upper0") and not lines(fig, "velocity_upper0")
    assert not lines(plots.figure_joints(log), "position_upper0")


def test_joint_limits_from_the_station_type():
    from drake_vs.diagrams.station import JointLimits
    lim = JointLimits(-np.ones(6), np.ones(6), -2 * np.ones(6), 2 * np.ones(6), 10 * np.ones(6))
    fig = plots.figure_joints(synthetic_log(nq=6), lim)
    assert np.allclose(lines(fig, "velocity_lower2")[0].get_ydata(), -2.0)


# ------------------------------------------------------------------ robustness and files

@pytest.mark.parametrize("log", [synthetic_log(N=1, nq=6, target=True, true_image=True),
                                 with_dropped_frames(synthetic_log(nq=6, target=True, true_image=True),
                                                     rows=(0, 5, 59), inf_row=20),
                                 with_dropped_frames(synthetic_log(N=1), rows=(0,)),
                                 {k: v[:0] for k, v in synthetic_log(N=2, nq=6).items()}],
                         ids=["one_row", "dropped_frames", "one_row_dropped", "no_rows"])
def test_every_plot_copes(log, tmp_path):
    limits = types.SimpleNamespace(position_lower=-np.ones(6), position_upper=np.ones(6))
    paths = plots.write_plots(str(tmp_path), log, CAMERA, GOAL_UV, TARGET_W, [0, 0, -0.75],
                              threshold_px=0.5, time_to_threshold=0.0, error_threshold=1e-3)
    if "q0" in log:
        paths.append(plots.plot_joints(log, str(tmp_path / "joints.png"), limits=limits))
    paths += plots.plot_comparison(str(tmp_path), [("a", _run(log)), ("b", _run(log))], CAMERA, TARGET_W, GOAL_UV)
    assert all(os.path.getsize(p) > 0 for p in paths)
    fig = plots.figure_camera_trajectory(log, TARGET_W)
    ax3 = next(ax for ax in fig.axes if ax.name == "3d")
    assert np.all(np.isfinite([ax3.get_xlim(), ax3.get_ylim(), ax3.get_zlim()]))


def test_write_plots_real_run(tmp_path):
    from drake_vs.app import builders as setup, runner
    from drake_vs.app.scenario import load_scenario
    here = os.path.dirname(os.path.abspath(__file__))
    sc = load_scenario(os.path.join(here, "..", "..", "..", "diagrams", "ibvs_four_points.yaml"))
    result = runner.run(scenario=sc, out_dir=None)
    log = result.log
    camera = setup.make_camera(sc)
    X_goal = setup.desired_X_WC(sc)
    paths = plots.write_plots(str(tmp_path), log, camera, camera.unnormalize(setup.desired_features(sc)[0]),
                              setup.target_points_W(sc), X_goal.translation(),
                              threshold_px=sc.stop.pixel_error_threshold, error_threshold=sc.stop.error_threshold,
                              time_to_threshold=result.summary["time_to_threshold"])
    assert [os.path.basename(p) for p in paths] == list(plots.PLOT_FILES)
    assert all(os.path.getsize(p) > 1000 for p in paths)
    # the synthetic logs above carry the columns of a real one that the plots read
    read = {"t", "error_norm", "pixel_error_norm", "vx", "vy", "vz", "wx", "wy", "wz"}
    read |= {f"X_WC_{c}" for c in ("x", "y", "z", "rx", "ry", "rz")}
    read |= {f"{a}{i}" for a in "uv" for i in range(4)} | {f"e{i}" for i in range(8)}
    assert read <= set(log) and read <= set(synthetic_log())
    fig = plots.figure_error(log, error_threshold=sc.stop.error_threshold,
                             time_to_threshold=result.summary["time_to_threshold"])
    assert np.allclose(lines(fig, "time_to_threshold")[0].get_xdata(),
                       log["t"][result.summary["steps_to_threshold"]])
