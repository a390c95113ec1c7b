"""Writes drake_vs_tutorial.ipynb (beside this file) from the cells below, outputs empty.

Edit the cells here, then run ``.venv/bin/python tutorials/make_tutorial.py``; commit both.
``tests/test_tutorial.py`` executes the notebook and checks that it is what this script writes.
"""
import os
import sys

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = os.path.dirname(os.path.abspath(__file__))
NOTEBOOK = os.path.join(HERE, "drake_vs_tutorial.ipynb")

CELLS = [
    ("md", """\
# drake-vs from Python

Five short steps: about 30 s of computing (measured: 28 s of CPU time; 48 s for the cells
on a two-core machine busy with other work, 61 s with `jupyter nbconvert --execute`
starting the kernel); the last cell prints how long it took here:

1. **free-flying IBVS** from a shipped scenario (`diagrams/ibvs_four_points.yaml`) with
   `drake_vs.run`, its summary and a plot;
2. **swapping the law**: the interaction matrix (current, desired, mean), a damped
   pseudo-inverse, an adaptive gain, by editing the loaded `Scenario` dataclass;
3. **the robot**: eye-in-hand IBVS on the UR5e-class arm (`diagrams/eye_in_hand_ibvs.yaml`),
   the camera rendered by Drake and the AprilTag detected by OpenCV;
4. **latency and stability**: the latency budget, the analytic gain limit of the delayed loop,
   and two simulated runs on either side of it (`drake-vs analyze` in Python);
5. **comparing schemes** (IBVS, PBVS, 2.5D, partitioned) with `drake_vs.compare`.

Every call below is the package's scripting API: `import drake_vs` and the names in
`drake_vs.__all__` (`load_scenario`, `run`, `compare`, `analyze`, ...; the scenario's config
blocks in `drake_vs.config`, the loop's stability math in `drake_vs.stability`).  The rest of
the package is internal and may move between versions.

Run it from a clone of the repository (it reads the scenarios in `diagrams/`), in the
clone's virtual environment, with the package and its `notebook` extra (JupyterLab, nbconvert,
the kernel) installed:

    pip install -e ".[notebook]"
    jupyter lab tutorials/drake_vs_tutorial.ipynb

(or, without a browser, `jupyter nbconvert --to notebook --execute tutorials/drake_vs_tutorial.ipynb`).
Results go to a temporary folder (printed below), never into the repository."""),
    ("code", """\
import copy
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
from IPython.display import Image, Markdown, display

import drake_vs            # the public API: drake_vs.__all__

T0 = time.perf_counter()
# the repository root: the folder above this notebook that holds diagrams/
here = Path.cwd().resolve()
ROOT = next((p for p in (here, *here.parents) if (p / "diagrams" / "ibvs_four_points.yaml").exists()), None)
if ROOT is None:
    raise FileNotFoundError(f"no diagrams/ibvs_four_points.yaml in {here} or above: open the notebook "
                            "from a clone of the drake-vs repository")
DIAGRAMS = ROOT / "diagrams"
OUT = Path(os.environ.get("DRAKE_VS_TUTORIAL_OUT") or tempfile.mkdtemp(prefix="drake_vs_tutorial_"))
print("scenarios in", DIAGRAMS)
print("results in  ", OUT)
CHECKS = {}   # what the last cell reports"""),
    ("md", """\
## 1. Free-flying IBVS from a shipped scenario

`drake_vs.load_scenario` reads the YAML file into a typed `drake_vs.Scenario` dataclass (its
blocks are the classes of `drake_vs.config`) and checks every key; `drake_vs.run` builds the
diagram (projector → servo controller → free-flying camera), simulates it with Drake's
`Simulator` and, given `out_dir`, writes `log.csv`, `summary.json` and the plots (the same
files as `drake-vs run SCENARIO --out DIR`); it returns a `drake_vs.RunResult`."""),
    ("code", """\
sc = drake_vs.load_scenario(str(DIAGRAMS / "ibvs_four_points.yaml"))
print(sc.description)
print("scheme:", drake_vs.scheme_name(sc), "| interaction:", sc.servo.interaction,
      "| gain:", sc.servo.gain, "| period:", sc.platform.period, "s")

result = drake_vs.run(sc, out_dir=str(OUT / "four_points"))
keys = ("status", "steps", "steps_to_threshold", "time_to_threshold", "final_pixel_error_norm",
        "max_condition_number", "min_depth", "max_depth", "camera_path_length", "final_position_error")
print(json.dumps({k: result.summary[k] for k in keys}, indent=1))
print("files:", sorted(os.path.basename(f) for f in result.files))
CHECKS["free_flying_converged"] = (result.summary["status"] == "converged")"""),
    ("md", """\
`result.log` holds the columns of `log.csv` as numpy arrays (docs/outputs.md: "`log.csv` columns"); the
plots are PNG files in the results folder."""),
    ("code", """\
display(Image(filename=str(OUT / "four_points" / "image_trajectories.png"), width=480))
display(Image(filename=str(OUT / "four_points" / "error.png"), width=720))"""),
    ("md", """\
## 2. Swapping the law

The loaded `Scenario` is a plain dataclass: edit a copy and run it again.
`drake_vs.check_scenario` repeats the checks `load_scenario` made (ranges, what the scheme can
honour, the geometry), so a bad edit fails with a `drake_vs.ScenarioError` naming the key
instead of a strange run.  The variants:

* `servo.interaction`: the interaction matrix L̂ at the current features and depths, at the
  desired ones, or their mean;
* `servo.inverse: drake_vs.config.DampedLeastSquares(damping)`: (LᵀL + μ²I)⁻¹Lᵀ instead of the
  pseudo-inverse;
* `servo.gain: drake_vs.config.AdaptiveGain(...)`: λ large near the goal, small far from it
  (ViSP's `vpAdaptiveGain`).

These runs pass no `out_dir`: nothing is written, the result is in memory."""),
    ("code", """\
base = drake_vs.load_scenario(str(DIAGRAMS / "ibvs_four_points.yaml"))


def variant(**edits):
    v = copy.deepcopy(base)
    for key, value in edits.items():
        setattr(v.servo, key, value)
    drake_vs.check_scenario(v)
    return v


variants = {
    "current L (shipped)": variant(),
    "desired L*": variant(interaction="desired"),
    "mean (L + L*)/2": variant(interaction="mean"),
    "damped LS, mu = 0.02": variant(inverse=drake_vs.config.DampedLeastSquares(damping=0.02)),
    "damped LS, mu = 0.05": variant(inverse=drake_vs.config.DampedLeastSquares(damping=0.05)),
    "adaptive gain 4 -> 0.4": variant(gain=drake_vs.config.AdaptiveGain(gain_at_zero=4.0, gain_at_infinity=0.4,
                                                                        slope_at_zero=30.0)),
}
runs = {name: drake_vs.run(v) for name, v in variants.items()}

rows = ["| law | status | steps to threshold | final px error | max depth (m) | camera path (m) |",
        "|---|---|---|---|---|---|"]
for name, r in runs.items():
    s = r.summary
    reached = "not reached" if s["steps_to_threshold"] is None else s["steps_to_threshold"]
    rows.append(f"| {name} | {s['status']} | {reached} | {s['final_pixel_error_norm']:.2e} "
                f"| {s['max_depth']:.3f} | {s['camera_path_length']:.3f} |")
display(Markdown("\\n".join(rows)))

fig, ax = plt.subplots(figsize=(7, 3.5))
for name, r in runs.items():
    ax.semilogy(r.log["t"], r.log["pixel_error_norm"], label=name)
ax.set_xlabel("t (s)")
ax.set_ylabel("pixel error norm (px)")
ax.grid(alpha=0.3, which="both")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "laws.png", dpi=100)   # drake_vs's plots set matplotlib's Agg backend: show the file
plt.close(fig)
display(Image(filename=str(OUT / "laws.png"), width=640))
steps = {name: r.summary["steps_to_threshold"] for name, r in runs.items()}
CHECKS["laws_converged"] = all(r.summary["status"] == "converged" for name, r in runs.items()
                               if name != "damped LS, mu = 0.05")
CHECKS["heavy_damping_slower"] = runs["damped LS, mu = 0.05"].summary["status"] == "not_converged"
CHECKS["adaptive_gain_faster"] = steps["adaptive gain 4 -> 0.4"] < steps["current L (shipped)"]"""),
    ("md", """\
In the table: the adaptive gain reaches the threshold in far fewer steps (its λ grows as the
error falls); the three choices of L̂ take different camera paths to the same goal; a damping
of 0.02 changes little here (L̂ is well conditioned along this path), while 0.05 slows the end
of the run so much that it does not reach the threshold within the scenario's 300 steps.  To go
further than the scenario keys, write your own servo law, a Drake system with the servo's ports
(docs/extending.md, "Your own law"), and pass its factory `f(request) -> System` to
`drake_vs.run(scenario, controller=f)`, or to `drake_vs.build_diagram(scenario, controller=f)`
and simulate that diagram with `drake_vs.simulate(diagram, scenario)`."""),
    ("md", """\
## 3. The robot

`diagrams/eye_in_hand_ibvs.yaml` puts the camera on the flange of a UR5e-class arm: Drake renders
colour and depth at 30 Hz, OpenCV detects the tag's corners, the servo law's camera twist goes
through the hand-eye transform and the Jacobian to a 1 kHz joint loop.  Two edits keep this
cell short: no Meshcat recording (`platform.meshcat = False`) and the run ends at the pixel
threshold (`stop.stop_at_threshold = True`: 4.1 s simulated, 11 s of wall time measured)."""),
    ("code", """\
robot = drake_vs.load_scenario(str(DIAGRAMS / "eye_in_hand_ibvs.yaml"))
robot.platform.meshcat = False
robot.stop.stop_at_threshold = True
drake_vs.check_scenario(robot)
t = time.perf_counter()
robot_result = drake_vs.run(robot, out_dir=str(OUT / "robot"))
wall = time.perf_counter() - t
s = robot_result.summary
print(f"{s['status']} after {s['simulated_time']:.2f} s simulated ({wall:.1f} s wall), "
      f"{s['steps']} servo steps")
print(f"true pixel error {s['final_true_pixel_error_norm']:.2f} px, camera {1e3 * s['final_position_error']:.2f} mm "
      f"and {s['final_rotation_error_deg']:.3f} deg from the goal pose")
print(f"detected corners vs truth: mean {s['detection_error_mean_px']:.3f} px, max {s['detection_error_max_px']:.3f} px")
print("peak ratios to the joint limits:", {k: round(v, 3) for k, v in s["limits"].items() if k.startswith("peak")},
      "| exceeded:", s["limits_exceeded"])
CHECKS["robot_converged"] = s["status"] == "converged" and not s["limits_exceeded"]"""),
    ("code", """\
display(Image(filename=str(OUT / "robot" / "image_trajectories.png"), width=480))
display(Image(filename=str(OUT / "robot" / "joints.png"), width=720))"""),
    ("md", """\
## 4. Latency and stability

`drake_vs.latency_budget` lists every stage from photon to motion; `drake_vs.analyze` turns the
delay into the stability of the sampled loop near the goal, e[k+1] = e[k] − λT·μ·e[k−d] per
mode (what `drake-vs analyze` prints); `drake_vs.stability` holds the math,
`drake_vs.converges` checks a gain by simulation and `drake_vs.plot_stability` draws the
report.  `diagrams/latency_free_flying.yaml` delays the command by one
sample (d = 1): the loop is stable for λT < 2 sin(π/(2(2d+1))) = 1 (λ < 25 1/s at T = 40 ms)."""),
    ("code", """\
lat = drake_vs.load_scenario(str(DIAGRAMS / "latency_free_flying.yaml"))
print(drake_vs.latency_budget(lat).table())
analysis = drake_vs.analyze(lat)          # linearize=True: the simulated loop's eigenvalues too
report = analysis.pop("_report")
lam_max = report.lambda_max
print(f"\\nconfigured lambda {report.lambda_:g} 1/s, lambda_max {lam_max:.4g} 1/s, gain margin "
      f"{report.gain_margin:.3g}, settling {report.settling_time:.3g} s")
print(f"simulated-loop eigenvalues vs analytic poles: max relative error "
      f"{analysis['max_relative_eigenvalue_error']:.1e}")
print("closed form 2 sin(pi/(2(2d+1)))/T for d = 0..3:",
      [round(drake_vs.stability.max_stable_gain_closed_form(d) / report.T, 2) for d in range(4)], "1/s")

# the same bound as python-control sees it: gain and phase margins of L(z) = lambda T z^-d / (z - 1)
stability = drake_vs.stability
margins = stability.control_margins(stability.open_loop(report.g, report.d, 1.0, report.tau_fraction, report.T))
print(f"python-control: gain margin {margins.gain_margin:.4g}, phase margin {margins.phase_margin:.3g} deg")

# simulate either side of the bound (600 steps each, no stop at the threshold)
below, above = drake_vs.converges(lat, 0.9 * lam_max), drake_vs.converges(lat, 1.1 * lam_max)
print(f"simulated: converges at 0.9 lambda_max: {below}; at 1.1 lambda_max: {above}")
CHECKS["latency_bound_holds"] = below and not above

paths = drake_vs.plot_stability(report, str(OUT / "latency"))
display(Image(filename=paths["stability.png"], width=720))"""),
    ("md", """\
The robot's budget comes from its sensor timing (capture, output delay, processing delay, two
1 kHz ticks): a fraction of a camera period, with the joint loop's dynamics as a second model."""),
    ("code", """\
robot_analysis = drake_vs.analyze(robot, linearize=False)
robot_analysis.pop("_report")
print(drake_vs.latency_budget(robot).table())
print(f"\\nlambda_max: {robot_analysis['stability']['lambda_max']:.4g} 1/s (delay model), "
      f"{robot_analysis['joint_loop']['lambda_max']:.4g} 1/s (with the joint loop); "
      f"the scenario runs at {robot.servo.gain.value:g} 1/s")"""),
    ("md", """\
## 5. Comparing schemes

`drake_vs.compare(scenario, schemes, out_dir)` runs one scenario under each scheme, returns one
row of metrics per scheme and writes `comparison.md` / `.csv` / `.json` and overlaid plots (as
`drake-vs compare`); `drake_vs.format_comparison` renders the rows as a Markdown table.  On a 90° rotation
about the optical axis IBVS (current L̂) retreats along the axis; partitioned IBVS and 2.5D do not."""),
    ("code", """\
rot = drake_vs.load_scenario(str(DIAGRAMS / "rotation_about_optical_axis.yaml"))
table = drake_vs.compare(rot, ["ibvs", "pbvs", "hybrid25d", "partitioned"], out_dir=str(OUT / "compare"))
display(Markdown(drake_vs.format_comparison(table)))
display(Image(filename=str(OUT / "compare" / "compare_image.png"), width=900))
retreat = {row["scheme"]: row["max_retreat"] for row in table}
CHECKS["schemes_converged"] = all(row["status"] == "converged" for row in table)
CHECKS["ibvs_retreats_most"] = retreat["ibvs"] > max(retreat["partitioned"], retreat["hybrid25d"])"""),
    ("md", """\
## Status

The last cell sums up what the tutorial checked (`tests/test_tutorial.py` reads this line)."""),
    ("code", """\
status = {"ok": all(CHECKS.values()), "checks": CHECKS, "seconds": round(time.perf_counter() - T0, 1),
          "python": sys.executable, "prefix": sys.prefix, "out": str(OUT)}
print(f"the tutorial's cells took {status['seconds']:g} s; checks {'all hold' if status['ok'] else 'FAILED'}")
print("TUTORIAL_STATUS " + json.dumps(status))"""),
]


def build() -> nbformat.NotebookNode:
    nb = new_notebook()
    nb.metadata["kernelspec"] = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
    nb.metadata["language_info"] = {"name": "python"}
    for i, (kind, text) in enumerate(CELLS):
        cell = new_markdown_cell(text) if kind == "md" else new_code_cell(text)
        cell["id"] = f"cell-{i:02d}"          # stable ids: the file changes only when a cell does
        nb.cells.append(cell)
    nbformat.validate(nb)
    return nb


def main() -> int:
    nbformat.write(build(), NOTEBOOK)
    print("wrote", NOTEBOOK)
    return 0


if __name__ == "__main__":
    sys.exit(main())
