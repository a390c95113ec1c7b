"""Command line: ``drake-vs run SCENARIO --out DIR [--meshcat] [--record run.mcap]``, ``compare``, ``analyze``,
``calibrate camera`` and ``calibrate hand-eye``.

Exit codes: 0 converged, 1 not converged (compare: a scheme did not converge; calibrate: the
result is not trustworthy), 2 bad scenario, command line, --out folder or --record file, 3 diverged / target
lost, 4 target not detected, 5 stopped by the wall-clock limit, 6 internal error (a defect of
ours), 7 the arm exceeded its limits, 130 interrupted.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading

from drake_vs.app import calibrate_camera, calibrate_hand_eye, replay, train
from drake_vs.app.campaign import command as campaign
from drake_vs.app.custom_controller import absolute_spec, load_factory
from drake_vs.app.errors import EXIT_BAD_SCENARIO, EXIT_INTERNAL_ERROR, EXIT_NOT_CONVERGED
from drake_vs.app.output import folder as output, formatting, meshcat_drawing, provenance, results
from drake_vs.app.output.folder import OutputError
from drake_vs.app.progress import Progress
from drake_vs.app.scenario import ScenarioError, load_scenario
from drake_vs.app.scenario.schema import scheme_kinds


#: how long --meshcat waits for a viewer by default (s)
MESHCAT_WAIT = 60.0
#: what ``run`` says when it wrote no results folder
NO_OUT_LINE = ("results        none written (no --out): add --out DIR to write log.csv, summary.json, "
               "scenario.yaml, the plots and report.html")


def _cmd_run(args) -> int:
    from drake_vs.app import runner      # a run's modules: not on the path of drake-vs --help
    try:
        scenario = load_scenario(args.scenario, overrides=args.set)
        factory = None
        if args.controller:        # recorded in the run folder's scenario.yaml (controller:)
            factory = load_factory(args.controller)
            scenario.controller = absolute_spec(args.controller)
    except ScenarioError as ex:
        print(f"drake-vs: bad scenario: {ex}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    if args.video and not args.out:
        print("drake-vs: --video needs --out (the folder camera.mp4 is written into)", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    if args.meshcat_wait is not None and not args.meshcat:
        print("drake-vs: --meshcat-wait is for --meshcat (it waits for a viewer)", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    wait = MESHCAT_WAIT if args.meshcat_wait is None else args.meshcat_wait
    if not (math.isfinite(wait) and 0 <= wait <= 3600):
        print(f"drake-vs: --meshcat-wait must be in [0, 3600] s, got {wait}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    meshcat = None
    if args.meshcat:
        if not scenario.is_robot:
            print("drake-vs: --meshcat needs a robot scenario", file=sys.stderr)
            return EXIT_BAD_SCENARIO
        meshcat = meshcat_drawing.live_meshcat()
        print(f"meshcat        {meshcat.web_url()} (live, in real time)")
        meshcat_drawing.wait_for_viewer(meshcat, wait)
    live = _foxglove_server(args, runner.foxglove_live)
    if isinstance(live, int):
        return live                                   # an exit code: a bad --foxglove-* value
    bar = Progress(quiet=args.quiet)
    try:
        result = runner.run(scenario=scenario, out_dir=args.out, make_plots=not args.no_plots,
                            meshcat=meshcat, realtime_rate=1.0 if args.meshcat or args.foxglove else 0.0,
                            foxglove=live, foxglove_wait=args.foxglove_wait or 0.0,
                            video=args.video, command=args.argv, controller=factory, record=args.record,
                            rosbag=args.rosbag, rosbag_storage=args.rosbag_storage,
                            progress=bar.simulation(scenario.name or "run") if bar.enabled else None)
    finally:
        bar.close()
        if live is not None:
            live.stop()
    print_summary(args.scenario, result.summary)
    if args.out:
        print(f"results in     {args.out}/ ({', '.join(f.rsplit('/', 1)[-1] for f in result.files)})")
    else:
        print(NO_OUT_LINE)
    if result.recording is not None:
        r = result.recording
        print(f"recorded in    {args.record} ({sum(r.messages.values())} messages on {len(r.messages)} topics: "
              f"{', '.join(r.messages)})")
    if result.rosbag is not None:
        r = result.rosbag
        print(f"ROS 2 bag in   {args.rosbag}/ ({args.rosbag_storage}; {sum(r.messages.values())} messages on "
              f"{len(r.messages)} topics: {', '.join(r.messages)})")
    if result.foxglove is not None:
        print(f"foxglove       published {sum(result.foxglove.values())} messages on {len(result.foxglove)} topics "
              f"(server stopped)")
    if meshcat is not None:       # the run stays on show (and to replay) until Ctrl-C
        meshcat_drawing.serve_until_interrupted(meshcat)
    return result.exit_code


def print_summary(scenario_path: str, s: dict) -> None:
    """The run's figures on the console, each as :mod:`drake_vs.app.output.formatting` writes
    it (the report and the plots' labels show the same text)."""
    m = formatting.measured
    print(f"scenario       {scenario_path}")
    print(f"status         {s['status']}: {s['message']}")
    print(f"steps          {s['steps']} (period {m(s['period'])} s)")
    if "final_image_error_rms" in s:           # photometric: no points, grey levels
        print(f"final error    {m(s['final_error_norm'])} (task units), "
              f"{m(s['final_image_error_rms'])} grey levels RMS over the servo region "
              f"(from {m(s['initial_image_error_rms'])})")
    else:
        print(f"final error    {m(s['final_error_norm'])} (task units), "
              f"{m(s.get('final_pixel_error_norm'))} px")
    if "law_model" in s:                     # the law's model differs from the true camera / mount
        law = s["law_model"]
        if "camera" in law:
            print(f"law's view     {m(s.get('final_law_pixel_error_norm'))} px in its own camera "
                  f"model (desired {law['desired']}); the px above are the true camera's")
        if "hand_eye_rotation_error_deg" in law:
            print(f"law's hand-eye {m(law['hand_eye_rotation_error_deg'])} deg, "
                  f"{m(law['hand_eye_translation_error_mm'])} mm off the true mount")
    if s["steps_to_threshold"] is None:
        print("to threshold   never")
    else:
        print(f"to threshold   {s['steps_to_threshold']} steps, {m(s['time_to_threshold'])} s")
    print(f"max cond(L)    {m(s['max_condition_number'])}")
    if s["min_depth"] is not None:
        print(f"depth range    {m(s['min_depth'])} .. {m(s['max_depth'])} m")
    print(f"camera path    {m(s['camera_path_length'])} m")
    if s.get("detection_error_mean_px") is not None:
        print(f"detection      {m(s['detection_error_mean_px'])} px mean error vs. the true corners")
    if "final_position_error" in s:
        print(f"pose error     {m(s['final_position_error'] * 1000)} mm, {m(s['final_rotation_error_deg'])} deg")
    if s.get("inference") is not None:        # a learned scheme: the network's time per frame
        inf = s["inference"]
        print(f"network        {m(inf['median_ms'])} ms median, {m(inf['p95_ms'])} ms p95 "
              f"per frame ({inf['threads']} thread{'s' if inf['threads'] != 1 else ''})")


def _foxglove_server(args, foxglove_live):
    """None (no --foxglove), an exit code (a bad --foxglove-* value, said on stderr) or the
    started server (``foxglove_live``: :mod:`drake_vs.app.output.foxglove_live`, with the run's
    modules), its URL printed.  A port in use: RecordError naming --foxglove-port."""
    if not args.foxglove:
        for flag, value in (("--foxglove-port", args.foxglove_port), ("--foxglove-wait", args.foxglove_wait)):
            if value is not None:
                print(f"drake-vs: {flag} is for --foxglove", file=sys.stderr)
                return EXIT_BAD_SCENARIO
        return None
    port = foxglove_live.DEFAULT_PORT if args.foxglove_port is None else args.foxglove_port
    if not 0 <= port <= 65535:
        print(f"drake-vs: --foxglove-port must be in [0, 65535] (0: any free port), got {port}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    if args.foxglove_wait is None:
        args.foxglove_wait = MESHCAT_WAIT
    if not (math.isfinite(args.foxglove_wait) and 0 <= args.foxglove_wait <= 3600):
        print(f"drake-vs: --foxglove-wait must be in [0, 3600] s, got {args.foxglove_wait}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    live = foxglove_live.LiveServer(port)
    print(f"foxglove       {live.url} (live, in real time; in Foxglove: Open connection, Foxglove WebSocket)",
          flush=True)
    return live


def compare_schemes() -> list[str]:
    """The schemes ``compare --schemes`` accepts (its help lists these): every registered
    scheme that servos on the target's points (not on a texture: compare judges by points)."""
    return [name for name, kind in scheme_kinds().items() if not kind.textured]


def _check_compare_schemes(names: list[str]) -> None:
    """ScenarioError naming ``--schemes`` for a name :func:`compare_schemes` does not list."""
    known = compare_schemes()
    for name in names:
        if name in scheme_kinds() and name not in known:
            raise ScenarioError(f"--schemes: compare judges schemes on the target's points in the image; "
                                f"{name} VS has none: it servos on the image's texture (comparable: "
                                f"{', '.join(known)})")
        if name not in known:
            raise ScenarioError(f"--schemes: unknown scheme '{name}' (comparable: {', '.join(known)})")


def _cmd_compare(args) -> int:
    from drake_vs.app import compare     # runs: not on the path of drake-vs --help
    bar = Progress(quiet=args.quiet)
    try:
        names = [s.strip() for s in args.schemes.split(",") if s.strip()]
        _check_compare_schemes(names)
        scenario = load_scenario(args.scenario, overrides=args.set)
        rows = compare.compare(scenario, names,
                               args.out, pixel_threshold_px=args.pixel_threshold, command=args.argv,
                               progress=bar if bar.enabled else None)
    except ScenarioError as ex:
        bar.close()
        print(f"drake-vs: bad scenario: {ex}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    finally:
        bar.close()
    print(compare.criterion(scenario, *compare.pixel_threshold(scenario, args.pixel_threshold)))
    print(compare.format_table(rows))
    if args.out:
        print(f"results in {args.out}/ (report.html, comparison.md, comparison.csv, compare_*.png, "
              "one folder per scheme)")
    failed = [r["scheme"] for r in rows if r["status"] != "converged"]
    if failed and not args.failures_are_data:
        print(f"drake-vs: not converged: {', '.join(failed)} (exit 1; --failures-are-data exits 0)",
              file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return 0


def _cmd_analyze(args) -> int:
    from drake_vs.app import latency     # scipy and the plots: not on the path of drake-vs --help
    from drake_vs.app.output import stability_plots
    from drake_vs.core import stability
    try:
        scenario = load_scenario(args.scenario, overrides=args.set)
        if args.out:
            output.check_out_dir(args.out)          # before the analysis, not after it
        bar = Progress(quiet=args.quiet)
        try:
            result = latency.analyze(scenario, sweep=args.sweep_gain, progress=bar if bar.enabled else None)
        finally:
            bar.close()
    except ScenarioError as ex:
        print(f"drake-vs: bad scenario: {ex}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    except ValueError as ex:
        print(f"drake-vs: {ex}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    report = result.pop("_report")
    print(result.pop("_budget").table())
    print()
    def g(v, spec=".4g"):
        return "n/a" if v is None else format(v, spec)
    # the same loop as a python-control transfer function, beside our bounds (real mu only)
    python_control = {"modes": []}
    for mode, m in zip(result["stability"]["modes"], report.modes):
        print(f"mode mu={mode.get('mu')}: lambda_max {g(mode['lambda_max'])} 1/s "
              f"(lambda T {g(mode['g_max'])}), fastest lambda {g(mode['lambda_fastest'])} 1/s, "
              f"gain margin {g(mode['gain_margin'], '.3g')}, settling {g(mode['settling_time'], '.3g')} s, "
              f"spectral radius {g(mode['radius'])}" + ("" if mode["stable"] else "  UNSTABLE"))
        if m.mu.imag != 0:
            python_control["modes"].append(None)
            print("  python-control: n/a (complex mu)")
            continue
        cm = stability.control_margins(stability.open_loop(report.g, report.d, m.mu.real, report.tau_fraction,
                                                           report.T))
        python_control["modes"].append(cm.to_dict())
        print(f"  python-control: gain margin {cm.gain_margin:.6g} (ours {m.gain_margin:.6g}) at "
              f"{cm.phase_crossover:.4g} rad/s{' (Nyquist)' if cm.nyquist_point else ''}, "
              f"phase margin {cm.phase_margin:.4g} deg at {cm.gain_crossover:.4g} rad/s")
    if "joint_loop" in result:
        j = result["joint_loop"]
        print(f"with the joint loop (kp {j['kp']:g}, kd {j['kd']:g}): lambda_max {j['lambda_max']:.4g} 1/s")
        cm = stability.control_margins(stability.joint_loop_open_loop(
            report.g, report.T, report.d, report.tau_fraction, j["kp"], j["kd"]))
        python_control["joint_loop"] = cm.to_dict()
        print(f"  python-control: gain margin {cm.gain_margin:.6g} (ours {j['lambda_max'] / report.lambda_:.6g}), "
              f"phase margin {cm.phase_margin:.4g} deg at {cm.gain_crossover:.4g} rad/s")
    result["python_control"] = python_control
    if "max_relative_eigenvalue_error" in result:
        print(f"sampled-loop eigenvalues (finite differences through the Simulator) vs analytic poles: "
              f"max relative error {result['max_relative_eigenvalue_error']:.2e}")
    if "sweep" in result:
        sw = result["sweep"]
        print(f"gain sweep: simulated loop stops converging at lambda = {sw['simulated_lambda_limit']:.4g} 1/s; "
              f"predicted {sw['predicted_lambda_max']:.4g} 1/s (ratio {sw['ratio']:.3f})")
    if args.out:
        with output.staged(args.out) as stage:
            with open(os.path.join(stage, "latency.json"), "w", encoding="utf-8") as f:
                json.dump(results.strict(result), f, indent=2, default=str, allow_nan=False)
                f.write("\n")
            stability_plots.write_stability_plots(report, stage)
        print(f"results in {args.out}/ (latency.json, {', '.join(stability_plots.STABILITY_PLOT_FILES)})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``drake-vs`` argument parser, every command (the docs' CLI reference is generated
    from it)."""
    parser = argparse.ArgumentParser(prog="drake-vs", description="Visual servoing as Drake diagrams.")
    parser.add_argument("--version", action="version", version=f"drake-vs {provenance.version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="simulate a scenario and write log.csv, summary.json and plots")
    p.add_argument("scenario", help="scenario YAML file (see diagrams/)")
    p.add_argument("--out", help="output folder (created if missing)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--meshcat", action="store_true",
                   help="robot scenarios: show the run live in Meshcat (localhost), in real time: "
                        "waits for a viewer (--meshcat-wait), then serves until Ctrl-C")
    p.add_argument("--meshcat-wait", type=float, default=None, metavar="SECONDS",
                   help="with --meshcat: wait up to SECONDS for a browser to connect before "
                        "simulating (default 60; 0: do not wait)")
    p.add_argument("--video", action="store_true",
                   help="write camera.mp4 into --out: the camera's frames (robot) or the image "
                        "plane (free-flying) with the detected and desired features drawn")
    p.add_argument("--record", metavar="PATH",
                   help="also write the run as an MCAP file in Foxglove's schemas (camera images, "
                        "calibration, features, transforms, twist, error, joints, verdict; docs/"
                        "recording.md); needs the interop extra")
    p.add_argument("--rosbag", metavar="DIR",
                   help="also write the run as a ROS 2 bag folder in standard messages (sensor_msgs "
                        "Image and CameraInfo, tf2_msgs TFMessage, TwistStamped, JointState, the verdict "
                        "on /rosout; docs/recording.md); needs the interop extra")
    p.add_argument("--rosbag-storage", choices=("mcap", "sqlite3"), default="mcap",
                   help="with --rosbag: the bag's storage (default mcap)")
    p.add_argument("--foxglove", action="store_true",
                   help="stream the --record topics live from a Foxglove WebSocket server on localhost "
                        "while the run simulates, in real time (waits for a client: --foxglove-wait; the "
                        "server stops when the run ends); needs the interop extra")
    p.add_argument("--foxglove-port", type=int, default=None, metavar="N",
                   help="with --foxglove: the server's port (default 8765; 0: any free port)")
    p.add_argument("--foxglove-wait", type=float, default=None, metavar="SECONDS",
                   help="with --foxglove: wait up to SECONDS for a client to subscribe before simulating "
                        "(default 60; 0: do not wait)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="layer a value on a scenario key, e.g. --set initial.theta_u_deg=[0,0,170] "
                        "(VALUE is YAML); repeatable")
    p.add_argument("--controller", metavar="MODULE:FUNCTION",
                   help="your own servo law: FUNCTION(request) returns a Drake system with the "
                        "servo's ports (docs/extending.md); MODULE may be FILE.py")
    p.set_defaults(func=_cmd_run)
    c = sub.add_parser("compare", help="run one scenario under several schemes and compare them")
    c.add_argument("scenario", help="scenario YAML file")
    c.add_argument("--schemes", default="ibvs,pbvs,hybrid25d,partitioned",
                   help="comma-separated schemes: " + ", ".join(compare_schemes())
                   + " (a scheme the scenario has runs with its own settings)")
    c.add_argument("--out", help="output folder")
    c.add_argument("--pixel-threshold", type=float, default=None, metavar="PX",
                   help="judge every scheme by ||uv - uv*|| <= PX (default: the scenario's "
                        "stop.pixel_error_threshold, else its stop.error_threshold in px, else 0.5)")
    c.add_argument("--failures-are-data", action="store_true",
                   help="exit 0 even when a scheme does not converge (the table says which)")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="as for run")
    c.set_defaults(func=_cmd_compare)
    a = sub.add_parser("analyze", help="latency budget and stability margins of a scenario's loop")
    a.add_argument("scenario", help="scenario YAML file")
    a.add_argument("--out", help="output folder (latency.json, stability.png)")
    a.add_argument("--sweep-gain", action="store_true",
                   help="free-flying: simulate over a gain range and report where it stops converging")
    a.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="as for run")
    a.set_defaults(func=_cmd_analyze)
    cal = sub.add_parser("calibrate", help="calibrate the camera (ChArUco) or the hand-eye transform "
                                           "in simulation; the result in scenario form")
    cal_sub = cal.add_subparsers(dest="target", required=True)
    calibrate_camera.add_parser(cal_sub)
    h = cal_sub.add_parser(
        "hand-eye", help="hand-eye calibration from rendered tag views (eye-in-hand or eye-to-hand)",
        description="Visit N poses chosen for rotational diversity, detect the tag, PnP, and solve with "
                    "the five cv2.calibrateHandEye methods and the two cv2.calibrateRobotWorldHandEye "
                    "methods; write hand_eye.json, poses.csv and hand_eye.yaml (the chosen estimate in "
                    "scenario form).  The scenario's sensor faults (image and corner noise, dropout "
                    "rate, an outlier corner) apply to every view.  Exit 0 written, 1 not trustworthy "
                    "(the jackknife uncertainty beyond 0.5 deg / 5 mm, or fewer than 3 poses left after "
                    "rejecting PnP residuals over 2 px: no hand_eye.yaml), 2 bad input or a degenerate "
                    "pose set, 4 the tag detected in fewer than 3 poses.")
    h.add_argument("scenario", help="robot scenario YAML file (platform.eye_to_hand: eye-to-hand)")
    h.add_argument("--out", help="output folder (created if missing)")
    h.add_argument("--poses", type=int, default=12, metavar="N", help="poses with a detection (default 12)")
    h.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the pose plan (default 0)")
    h.add_argument("--method", default="auto",
                   help="estimate written: auto (the most self-consistent), tsai, park, horaud, andreff, "
                        "daniilidis, shah, li")
    h.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="as for run")
    h.add_argument("--quiet", action="store_true", help="no progress line")
    h.set_defaults(func=calibrate_hand_eye.command)
    campaign.add_parser(sub)
    train.add_parser(sub)
    replay.add_parser(sub)
    for command in (p, c, a):
        command.add_argument("--quiet", action="store_true",
                             help="no progress line (it is only drawn on a terminal anyway)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)     # recorded in summary.json
    return _guarded(args)


_INTERRUPTED = [False]     # a Ctrl-C arrived while the command ran


def _on_sigint(signum, frame):
    _INTERRUPTED[0] = True
    raise KeyboardInterrupt


def _guarded(args) -> int:
    """Run the command; what a user can cause ends in a message and an exit code, never a
    traceback (DRAKE_VS_DEBUG=1 shows the traceback of an internal error).  A Ctrl-C is
    exit 130 also where it surfaced as another exception (a C extension's module import
    interrupted ends as ImportError "initialization failed")."""
    previous = None
    if threading.current_thread() is threading.main_thread():
        _INTERRUPTED[0] = False
        previous = signal.signal(signal.SIGINT, _on_sigint)
    try:
        return args.func(args)
    except (ScenarioError, OutputError) as ex:
        print(f"drake-vs: {ex}", file=sys.stderr)
        return EXIT_BAD_SCENARIO
    except KeyboardInterrupt:
        print("drake-vs: interrupted (no results written; an earlier results folder is untouched)",
              file=sys.stderr)
        return 130
    except (Exception, SystemExit) as ex:  # noqa: BLE001 - Drake reports failed checks as SystemExit
        if _INTERRUPTED[0]:
            print("drake-vs: interrupted (no results written; an earlier results folder is untouched)",
                  file=sys.stderr)
            return 130
        if os.environ.get("DRAKE_VS_DEBUG"):
            raise
        print(f"drake-vs: internal error: {type(ex).__name__}: {ex} (DRAKE_VS_DEBUG=1 shows the "
              "traceback; please report it)", file=sys.stderr)
        return EXIT_INTERNAL_ERROR
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":
    sys.exit(main())
