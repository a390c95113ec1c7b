"""Hand-eye calibration and eye-to-hand servoing (issue 13): the figures of RESULTS.md.

1. OpenCV's seven methods (drake_vs.core.hand_eye_calibration) on synthetic pose pairs with
   an exact answer: noise-free 10 poses, and 0.1 deg / 1 mm on every robot and target pose
   with 20 poses over SEEDS seeds (median, 95th percentile, largest error), both set-ups.
2. ``drake-vs calibrate hand-eye`` (rendered tag views, PnP) on diagrams/eye_in_hand_ibvs.yaml
   and diagrams/eye_to_hand_wrong_extrinsics.yaml: per-method errors, rotation spread, wall time.
3. Servo runs: eye_to_hand_ibvs.yaml; eye_to_hand_wrong_extrinsics.yaml as shipped and with the
   calibrated camera pose; eye-in-hand to the flange goal at goal.q with the desired image
   predicted through the calibrated X_FC and through a 5 deg / 1 cm wrong one.

    .venv/bin/python benchmarks/hand_eye.py [--write]     # --write: update benchmarks/RESULTS.md
"""
from __future__ import annotations

import argparse
import datetime
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import OtherLoad, cpu_model, sh, write_section  # noqa: E402

from drake_vs.core import hand_eye_calibration as H  # noqa: E402
from drake_vs.core.se3 import rotation_from_theta_u  # noqa: E402

SEEDS = 100
X_FC = RigidTransform(RollPitchYaw(0.1, -0.05, 1.57), [0.03, -0.08, 0.05])
X_BT = RigidTransform(RollPitchYaw(0.0, 0.0, -1.57), [0.55, 0.0, 0.2])
X_BC = RigidTransform(RollPitchYaw(-2.3, 0.1, 1.2), [1.1, 0.3, 0.9])
X_FT = RigidTransform(RollPitchYaw(0.05, 3.0, 0.2), [0.0, 0.02, 0.06])


def views(rng, n):
    """Camera poses X_TC looking at the target: tilt up to 35 deg, roll up to 45 deg, 0.3-0.55 m."""
    out = []
    for _ in range(n):
        az, el = rng.uniform(0, 2 * math.pi), math.radians(35.0) * rng.uniform(0.3, 1.0)
        R = (RotationMatrix.MakeZRotation(az) @ RotationMatrix.MakeYRotation(el) @ RotationMatrix.MakeZRotation(-az)
             @ RotationMatrix.MakeXRotation(math.pi)
             @ RotationMatrix.MakeZRotation(math.radians(45.0) * rng.uniform(-1, 1)))
        d, look = rng.uniform(0.3, 0.55), np.r_[rng.uniform(-0.05, 0.05, 2), 0.0]
        out.append(RigidTransform(R, look - d * R.matrix()[:, 2]))
    return out


def data(setup, rng, n):
    if setup == "eye_in_hand":
        X_BCs = [X_BT @ v for v in views(rng, n)]
        return [X @ X_FC.inverse() for X in X_BCs], [X.inverse() @ X_BT for X in X_BCs], X_FC
    X_CT = [v.inverse() for v in views(rng, n)]
    return [X_BC @ X @ X_FT.inverse() for X in X_CT], X_CT, X_BC


def perturb(rng, X, deg=0.1, m=0.001):
    u, v = rng.normal(size=3), rng.normal(size=3)
    return X @ RigidTransform(rotation_from_theta_u(math.radians(deg) * u / np.linalg.norm(u)),
                              m * v / np.linalg.norm(v))


def synthetic() -> list[str]:
    lines = ["| set-up | method | noise-free 10 poses: rot (rad), trans (m) | 0.1 deg / 1 mm, 20 poses: median / 95th pct / "
             f"max rot (deg) over {SEEDS} seeds | same, trans (mm) | trials within 0.2 deg and 2 mm | "
             "solve time (ms, 20 poses) |", "|---|---|---|---|---|---|---|"]
    for setup in H.SETUPS:
        X_BF, X_CT, X_true = data(setup, np.random.default_rng(1), 10)
        exact = H.solve_all(X_BF, X_CT, setup)
        errs = {m: [] for m in H.METHODS}
        times = {m: [] for m in H.METHODS}
        for seed in range(SEEDS):
            rng = np.random.default_rng(100 + seed)
            X_BF, X_CT, _ = data(setup, rng, 20)
            X_BF, X_CT = [perturb(rng, X) for X in X_BF], [perturb(rng, X) for X in X_CT]
            for m in H.METHODS:
                t0 = time.perf_counter()
                s = H.solve(X_BF, X_CT, m, setup)
                times[m].append(time.perf_counter() - t0)
                r, t = H.pose_error(s.X, X_true)
                errs[m].append((r, 1e3 * t))
        for m in H.METHODS:
            r0, t0 = H.pose_error(exact[m].X, X_true)
            r, t = np.array(errs[m]).T
            stats = lambda a: f"{np.median(a):.3f} / {np.percentile(a, 95):.3f} / {a.max():.3f}"   # noqa: E731
            lines.append(f"| {setup} | {m} | {math.radians(r0):.1e}, {t0:.1e} | {stats(r)} | {stats(t)} | "
                         f"{int(np.sum((r < 0.2) & (t < 2.0)))}/{SEEDS} | {1e3 * np.median(times[m]):.2f} |")
    return lines


def calibrations(out: str) -> tuple[list[str], dict]:
    from drake_vs.app import calibrate_hand_eye
    from drake_vs.app.scenario import load_scenario
    lines, uses = [], {}
    for name in ("eye_in_hand_ibvs.yaml", "eye_to_hand_wrong_extrinsics.yaml"):
        d = os.path.join(out, "cal_" + name.split(".")[0])
        t0 = time.perf_counter()
        res = calibrate_hand_eye.calibrate(load_scenario(str(ROOT / "diagrams" / name)), d, poses=12, seed=0)
        wall = time.perf_counter() - t0
        r = res.report
        sp, pe = r["rotation_spread"], r["pnp_error"]
        uses[name] = calibrate_hand_eye.set_argument(res.estimate, r["setup"])
        lines += [f"`drake-vs calibrate hand-eye diagrams/{name} --out DIR` ({r['setup'].replace('_', '-')}, "
                  f"{r['poses_used']} poses, {wall:.1f} s wall): relative rotations {sp['min_angle_deg']:.1f}..."
                  f"{sp['max_angle_deg']:.1f} deg (median {sp['median_angle_deg']:.1f}), axes span "
                  f"{sp['axis_spread_deg']:.1f} deg, tag positions spread "
                  f"{1e3 * sp['target_position_spread_m']:.0f} mm; "
                  f"PnP error {pe['rotation_deg_rms']:.3f} deg / {pe['translation_mm_rms']:.3f} mm RMS; "
                  f"chosen **{r['chosen']}** (no truth used)", "",
                  "| method | rot err (deg) | trans err (mm) | target scatter (mm) |", "|---|---|---|---|"]
        for m, e in r["methods"].items():
            lines.append(f"| {m} | {e['rotation_error_deg']:.4f} | {e['translation_error_mm']:.3f} | "
                         f"{e['scatter_translation_mm']:.3f} |")
        lines.append("")
    return lines, uses


def servo_runs(uses: dict) -> list[str]:
    from drake_vs.app import builders, runner
    from drake_vs.app.scenario import load_scenario
    from drake_vs.core import se3
    from drake_vs.core.se3 import Pose
    flow = lambda v: yaml.safe_dump(v, default_flow_style=True, width=10_000).strip()   # noqa: E731
    e2h, wrong, eih = (str(ROOT / "diagrams" / n) for n in
                       ("eye_to_hand_ibvs.yaml", "eye_to_hand_wrong_extrinsics.yaml", "eye_in_hand_ibvs.yaml"))
    lines = ["| run | status | final true px RMS | final pose error | law_model | wall (s) |",
             "|---|---|---|---|---|---|"]

    def row(label, path, sets, X_WC_goal=None):
        t0 = time.perf_counter()
        r = runner.run(scenario=load_scenario(path, sets + ["platform.meshcat=false"]), out_dir=None, make_plots=False)
        wall = time.perf_counter() - t0
        s = r.summary
        if X_WC_goal is None:
            dp, dr = s["final_position_error"], s["final_rotation_error_deg"]
        else:
            X = se3.pose([r.log[f"X_WC_{c}"][-1] for c in "xyz"], [r.log[f"X_WC_r{c}"][-1] for c in "xyz"])
            dp, dr = se3.pose_error(X, X_WC_goal)
            dr = math.degrees(dr)
        m = s.get("law_model") or {}
        lm = ", ".join(f"{k} {v:.3g}" for k, v in m.items() if isinstance(v, float)) or "-"
        lines.append(f"| {label} | {s['status']} | {s['final_true_pixel_error_rms']:.3f} | {1e3 * dp:.3f} mm, "
                     f"{dr:.3f} deg | {lm} | {wall:.1f} |")

    row("eye_to_hand_ibvs.yaml", e2h, [])
    row("eye_to_hand_ibvs.yaml + the 5 deg / 1 cm camera_pose_error (goal in the image)", e2h,
        ["platform.eye_to_hand.camera_pose_error={translation: [0.0, 0.006, 0.008], theta_u_deg: [3.0, 4.0, 0.0]}"])
    row("eye_to_hand_wrong_extrinsics.yaml (5 deg / 1 cm camera-to-base error, goal in joints)", wrong, [])
    row("eye_to_hand_wrong_extrinsics.yaml + calibrated camera_pose_estimate", wrong,
        [uses["eye_to_hand_wrong_extrinsics.yaml"]])
    sc = load_scenario(eih)
    X_FC_true = builders.robot_config(sc).camera_mount.transform()
    X_WC_goal = builders.camera_pose_at(sc, sc.goal.q)
    X_WF_goal = X_WC_goal @ X_FC_true.inverse()
    X_wrong = X_FC_true @ builders.make_pose(Pose([0.0, 0.006, 0.008], [3.0, 4.0, 0.0]))
    p = Pose.from_transform(X_wrong)
    for label, est in (("calibrated", uses["eye_in_hand_ibvs.yaml"]),
                       ("5 deg / 1 cm wrong", "platform.hand_eye_estimate=" + flow(dict(
                           translation=p.translation, theta_u_deg=p.theta_u_deg)))):
        X_b = builders.hand_eye_estimate(load_scenario(eih, [est]))
        uv = builders.project_from(sc, X_WF_goal @ X_b).uv
        goal = "goal=!Pixels " + flow(dict(pixels=[[round(float(a), 4) for a in q] for q in uv]))
        row(f"eye_in_hand_ibvs.yaml, flange goal at goal.q through the {label} X_FC", eih, [est, goal], X_WC_goal)
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    with OtherLoad() as load, tempfile.TemporaryDirectory() as out:
        syn = synthetic()
        cal, uses = calibrations(out)
        runs = servo_runs(uses)
    total = time.perf_counter() - t0
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    text = "\n".join([
        "<!-- hand_eye:begin -->", "## Hand-eye calibration and eye-to-hand (issue 13)", "",
        f"- date: {now}, code {sh(['git', '-C', str(ROOT), 'log', '-1', '--format=%h'])} + working tree; machine: "
        f"{os.cpu_count()} cores ({cpu_model()}), about {load.cores:.1f} cores busy with other work",
        f"- command: `.venv/bin/python benchmarks/hand_eye.py --write` ({total:.0f} s)", "",
        "### OpenCV's methods on synthetic pose pairs (exact answer known)", "", *syn, "",
        "### Calibration from rendered tag views (PnP)", "", *cal,
        "### Servo runs", "", *runs, "<!-- hand_eye:end -->", ""])
    print(text)
    if a.write:
        write_section(text, "<!-- hand_eye:begin -->", "<!-- hand_eye:end -->", ROOT / "benchmarks" / "RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
