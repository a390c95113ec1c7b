"""Convergence domain of the three direct (photometric) visual servoing variants.

Runs diagrams/photometric_plane.yaml (luminance) and diagrams/subspace_plane.yaml (PCA,
k = 32, and DCT, k = 32, by --set) from 16 start poses: the object in the camera at
translation (0, 0, 1.0 + d) m, d in {0.05, 0.1, 0.2, 0.3}, rotated s * (15, -5, 20) deg in
theta-u, s in {0.25, 0.5, 1.0, 1.5} (the goal: (0, 0, 1.0) m, no rotation).  Each run is a
full `drake-vs run` of 400 steps (stop.stop_at_threshold stays false).

A run converged (for this study) when its final position error is < 1 mm and its final
rotation error < 0.1 deg after the 400 steps; its "iterations" are the first step from which
both stay below those bounds to the end of the run (from log.csv).  The scenario's own
status (image error <= 0.5 grey levels RMS) and its steps_to_threshold are kept in the CSV.

    .venv/bin/python benchmarks/photometric_domain.py --out /tmp/domain/runs [--jobs 2] [--write]

Runs go to OUT/<variant>_s<s>_d<d>/ (the PCA basis is trained once, in OUT/.drake-vs-cache);
each run's console output is kept in OUT/<name>.log.  --write writes
benchmarks/photometric_domain.csv, PHOTOMETRIC_DOMAIN.md and photometric_domain.png;
--from-csv redraws the markdown and plot from the CSV without running anything (keeping the
date, command and code lines of the run).  A "## Notes (hand-written" section at the end of
the markdown is kept when it is rewritten.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import csv
import datetime
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
CSV_PATH, MD_PATH, PNG_PATH = (HERE / "photometric_domain.csv", HERE / "PHOTOMETRIC_DOMAIN.md",
                               HERE / "photometric_domain.png")

ROTATION = np.array([15.0, -5.0, 20.0])          # deg, theta-u, the reference start's
SCALES = (0.25, 0.5, 1.0, 1.5)
DEPTHS = (0.05, 0.1, 0.2, 0.3)                    # m, added to the goal's 1.0 m
POSITION_TOL, ROTATION_TOL = 1e-3, 0.1            # m, deg
MAX_STEPS = 400                                   # the scenarios' stop.max_steps
MU_STEP = 90                                      # the scenarios' mu schedule: 1e-4 from t = 3.6 s, T = 0.04 s
VARIANTS = {                                      # name: (scenario, extra --set)
    "luminance": ("diagrams/photometric_plane.yaml", []),
    "pca": ("diagrams/subspace_plane.yaml", []),
    "dct": ("diagrams/subspace_plane.yaml", ["servo.scheme.subspace=!Dct {k: 32}"]),
}
NOTES = "## Notes (hand-written"                   # this section of the markdown is kept on rewrite
FIELDS = ["variant", "s", "rotation_deg", "d", "status", "steps_to_threshold", "final_position_error_mm",
          "final_rotation_error_deg", "wall_s", "converged", "converged_step", "initial_image_error_rms",
          "final_image_error_rms", "error"]


def run_name(variant: str, s: float, d: float) -> str:
    return f"{variant}_s{s:g}_d{d:g}"


def command(variant: str, s: float, d: float, out: Path) -> list[str]:
    scenario, sets = VARIANTS[variant]
    rot = ", ".join(f"{v:g}" for v in s * ROTATION)
    sets = sets + [f"initial.translation=[0, 0, {1.0 + d:g}]", f"initial.theta_u_deg=[{rot}]"]
    return ([str(REPO / ".venv/bin/drake-vs"), "run", scenario] + [a for kv in sets for a in ("--set", kv)]
            + ["--out", str(out / run_name(variant, s, d)), "--quiet", "--no-plots"])


def converged_step(log_csv: Path) -> int | None:
    """The first step from which the pose errors stay below the bounds to the end (None: never)."""
    with open(log_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    ok = np.array([float(r["goal_position_error"]) < POSITION_TOL
                   and float(r["goal_rotation_error_deg"]) < ROTATION_TOL for r in rows])
    if not ok.size or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return int(bad[-1] + 1) if bad.size else 0


def run_one(variant: str, s: float, d: float, out: Path) -> dict:
    cmd = command(variant, s, d, out)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    (out / f"{run_name(variant, s, d)}.log").write_text(
        shlex.join(cmd) + f"\n# exit code {proc.returncode}\n" + proc.stdout + proc.stderr)
    row = {"variant": variant, "s": s, "rotation_deg": round(s * float(np.linalg.norm(ROTATION)), 2), "d": d,
           "wall_s": round(wall, 1), "error": ""}
    summary_path = out / run_name(variant, s, d) / "summary.json"
    if "Traceback" in proc.stderr or not summary_path.exists():
        tail = (proc.stderr.strip() or proc.stdout.strip()).splitlines()[-1:] or ["no output"]
        return dict(row, status="error", converged=False, error=f"exit {proc.returncode}: {tail[0]}")
    s_ = json.loads(summary_path.read_text())
    pos, rot = s_.get("final_position_error"), s_.get("final_rotation_error_deg")
    step = converged_step(summary_path.parent / "log.csv")
    return dict(row, status=s_["status"], steps_to_threshold=s_["steps_to_threshold"],
                final_position_error_mm=None if pos is None else round(pos * 1e3, 4),
                final_rotation_error_deg=None if rot is None else round(rot, 4),
                converged=step is not None, converged_step=step,
                initial_image_error_rms=round(s_["initial_image_error_rms"], 3),
                final_image_error_rms=round(s_["final_image_error_rms"], 3))


def run_grid(out: Path, jobs: int) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    grid = [(v, s, d) for v in VARIANTS for s in SCALES for d in DEPTHS]
    # one PCA run first, the other PCA runs last: the basis is trained once, then read from the cache
    first = ("pca", SCALES[0], DEPTHS[0])
    order = [first] + sorted((g for g in grid if g != first), key=lambda g: g[0] == "pca")
    rows = []
    with concurrent.futures.ThreadPoolExecutor(jobs) as pool:    # each job is one drake-vs process
        futures = [pool.submit(run_one, *g, out) for g in order]
        for fut in concurrent.futures.as_completed(futures):
            r = fut.result()
            rows.append(r)
            print(f"[{len(rows):2d}/{len(grid)}] {r['variant']:9s} s={r['s']:<4g} d={r['d']:<4g} "
                  f"{r['status']:14s} step {r.get('converged_step')} "
                  f"pos {r.get('final_position_error_mm')} mm rot {r.get('final_rotation_error_deg')} deg "
                  f"{r['wall_s']} s {r['error']}", flush=True)
    key = {g: i for i, g in enumerate(grid)}
    return sorted(rows, key=lambda r: key[(r["variant"], r["s"], r["d"])])


def write_csv(rows: list[dict]) -> None:
    with open(CSV_PATH, "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows({k: ("" if r.get(k) is None else r.get(k)) for k in FIELDS} for r in rows)


def read_csv() -> list[dict]:
    with open(CSV_PATH, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r["s"], r["d"], r["rotation_deg"] = float(r["s"]), float(r["d"]), float(r["rotation_deg"])
        r["converged"] = r["converged"] == "True"
        r["converged_step"] = int(r["converged_step"]) if r["converged_step"] else None
    return rows


def cell(rows: list[dict], v: str, s: float, d: float) -> dict:
    return next(r for r in rows if r["variant"] == v and r["s"] == s and r["d"] == d)


def table(rows: list[dict], v: str, fmt) -> list[str]:
    lines = ["| s | \\|θu\\| (deg) | " + " | ".join(f"d = {d:g} m" for d in DEPTHS) + " |",
             "|---|---|" + "---|" * len(DEPTHS)]
    for s in SCALES:
        rot = s * float(np.linalg.norm(ROTATION))
        lines.append(f"| {s:g} | {rot:.1f} | " + " | ".join(fmt(cell(rows, v, s, d)) for d in DEPTHS) + " |")
    return lines


def observations(rows: list[dict]) -> list[str]:
    """Plain statements computed from the rows: counts, and far starts that converged where nearer ones did not."""
    out = []
    for v in VARIANTS:
        ok = [r for r in rows if r["variant"] == v and r["converged"]]
        steps = [r["converged_step"] for r in ok]
        out.append(f"- {v}: converged from {len(ok)} of {len(SCALES) * len(DEPTHS)} starts"
                   + (f" (in {min(steps)}-{max(steps)} iterations; final errors "
                      f"{min(float(r['final_position_error_mm']) for r in ok):.3g}-"
                      f"{max(float(r['final_position_error_mm']) for r in ok):.3g} mm, "
                      f"{min(float(r['final_rotation_error_deg']) for r in ok):.2g}-"
                      f"{max(float(r['final_rotation_error_deg']) for r in ok):.2g} deg)" if steps else "")
                   + f"; {sum(MU_STEP <= k <= MU_STEP + 15 for k in steps)} of the converged runs got below the "
                   f"bounds within 15 steps after step {MU_STEP}, where mu drops to 1e-4.")
        late = [r for r in ok if r["converged_step"] > 0.9 * MAX_STEPS]
        out += [f"  - (s, d) = ({r['s']:g}, {r['d']:g} m) got below the bounds only at step {r['converged_step']} "
                f"of {MAX_STEPS}: its verdict depends on the run length." for r in late]
        for r in rows:
            if r["variant"] != v or r["converged"]:
                continue
            farther = [q for q in ok if q["s"] >= r["s"] and q["d"] >= r["d"]]
            if farther:
                out.append(f"  - not converged from (s, d) = ({r['s']:g}, {r['d']:g} m) (status {r['status']}), "
                           "yet converged from the farther start(s) (s, d) = "
                           + ", ".join(f"({q['s']:g}, {q['d']:g})" for q in farther) + ".")
    errors = [r for r in rows if r["status"] == "error"]
    out.append(f"- runs that failed with an error: {len(errors)}"
               + "".join(f"\n  - {r['variant']} s = {r['s']:g} d = {r['d']:g}: {r['error']}" for r in errors))
    disagree = [r for r in rows if r["status"] != "error" and r["converged"] != (r["status"] == "converged")]
    out.append(f"- runs whose verdict here (pose errors) differs from the scenario's own status (image error "
               f"<= 0.5 grey levels RMS at the end): {len(disagree)}"
               + "".join(f"\n  - {r['variant']} s = {r['s']:g} d = {r['d']:g}: status {r['status']}, pose "
                         f"{r['final_position_error_mm']} mm / {r['final_rotation_error_deg']} deg" for r in disagree))
    return out


def git_version() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=REPO, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "?"


def run_header(cmd: str, wall: float | None, code: str) -> list[str]:
    """The date, command and code lines: of this run, or (no wall time: redrawn from the CSV) those
    of the run that wrote the CSV, read from the existing markdown."""
    if wall is None and MD_PATH.exists():
        old = [ln for ln in MD_PATH.read_text(encoding="utf-8").splitlines()
               if ln.startswith(("- date:", "- command:", "- code:"))]
        if len(old) == 3:
            return old
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return [f"- date: {date}", f"- command: `{cmd}`" + (f" (wall time {wall / 60:.1f} min)" if wall else ""),
            f"- code: git {code}"]


def write_md(rows: list[dict], cmd: str, wall: float | None, code: str) -> None:
    lines = ["# Convergence domain of direct (photometric) visual servoing", ""] + run_header(cmd, wall, code) + [
             f"- machine: 2 cores (nproc {os.cpu_count()}), shared with other work; 2 runs at a time",
             "- variants: luminance = `diagrams/photometric_plane.yaml`; PCA = `diagrams/subspace_plane.yaml` "
             "(k = 32, 200 views, seed 0); DCT = the same with `--set 'servo.scheme.subspace=!Dct {k: 32}'`. "
             "All: L at the desired image, Levenberg-Marquardt (mu 0.01, then 1e-4 from t = 3.6 s = step 90), "
             "free-flying camera (T = 0.04 s), 320x240 rendered by Drake.",
             "- starts: cMo translation (0, 0, 1.0 + d) m, rotation s * (15, -5, 20) deg in theta-u; goal "
             "(0, 0, 1.0) m, no rotation. Every run is the full 400 steps.",
             f"- converged: final position error < {POSITION_TOL * 1e3:g} mm and final rotation error < "
             f"{ROTATION_TOL:g} deg after 400 steps. A cell is the first iteration from which both errors stay "
             "below those bounds to the end of the run, or **x** when not converged.",
             "- per-run data (status, steps_to_threshold of the image-error threshold, final errors, wall time): "
             "`benchmarks/photometric_domain.csv`; plot: `benchmarks/photometric_domain.png`.", ""]
    for v in VARIANTS:
        lines += [f"## {v}", "", "Iterations to convergence:", ""]
        lines += table(rows, v, lambda r: str(r["converged_step"]) if r["converged"] else "x")
        lines += ["", "Final position error (mm) / rotation error (deg), status:", ""]
        lines += table(rows, v, lambda r: "error" if r["status"] == "error" else
                       f"{float(r['final_position_error_mm']):.3g} / {float(r['final_rotation_error_deg']):.3g}, "
                       f"{r['status']}")
        lines.append("")
    lines += ["## Observations (computed from the CSV)", ""] + observations(rows) + [""]
    notes = MD_PATH.read_text(encoding="utf-8").partition(NOTES)[2] if MD_PATH.exists() else ""
    MD_PATH.write_text("\n".join(lines) + (f"\n{NOTES}{notes}" if notes else ""), encoding="utf-8")


def write_png(rows: list[dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    fig, axes = plt.subplots(1, len(VARIANTS), figsize=(13, 4.4), constrained_layout=True)
    for ax, v in zip(axes, VARIANTS):
        grid = np.array([[cell(rows, v, s, d)["converged"] for d in DEPTHS] for s in SCALES], float)
        ax.imshow(grid, cmap=ListedColormap(["#e07070", "#70c070"]), vmin=0, vmax=1, origin="lower")
        for i, s in enumerate(SCALES):
            for j, d in enumerate(DEPTHS):
                r = cell(rows, v, s, d)
                ax.text(j, i, str(r["converged_step"]) if r["converged"] else "x", ha="center", va="center")
        ax.set_xticks(range(len(DEPTHS)), [f"{d:g}" for d in DEPTHS])
        ax.set_yticks(range(len(SCALES)),
                      [f"{s:g} ({s * np.linalg.norm(ROTATION):.1f}°)" for s in SCALES])
        ax.set_xlabel("d (m): start depth 1.0 + d")
        ax.set_ylabel("s (|θu|)")
        n = int(grid.sum())
        ax.set_title(f"{v}: {n}/{grid.size} converged")
    fig.suptitle("Photometric VS convergence domain (green: < 1 mm and < 0.1° after 400 steps; "
                 "cell: iterations)")
    fig.savefig(PNG_PATH, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("/tmp/photometric_domain/runs"),
                   help="the folder of the run outputs (default %(default)s)")
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (default %(default)s)")
    p.add_argument("--write", action="store_true", help="write the CSV, the markdown and the plot")
    p.add_argument("--from-csv", action="store_true", help="redraw the markdown and the plot from the CSV")
    a = p.parse_args(argv)
    cmd = shlex.join([".venv/bin/python", "benchmarks/photometric_domain.py"] + (argv or sys.argv[1:]))
    wall, code = None, git_version()
    if a.from_csv:
        rows = read_csv()
        cmd = cmd.replace(" --from-csv", " --write")
    else:
        t0 = time.perf_counter()
        rows = run_grid(a.out.resolve(), a.jobs)
        wall = time.perf_counter() - t0
        end = git_version()
        code = code if end == code else f"{code} at the start, {end} at the end (the repository changed meanwhile)"
        print(f"{len(rows)} runs in {wall:.0f} s")
        if a.write:
            write_csv(rows)
    if a.write or a.from_csv:
        write_md(rows, cmd, wall, code)
        write_png(rows)
    for v in VARIANTS:
        print(f"\n{v}\n" + "\n".join(table(rows, v, lambda r: str(r["converged_step"]) if r["converged"] else "x")))
    return 1 if any(r["status"] == "error" for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
