"""``drake-vs replay SOURCE --scenario S.yaml [--out DIR]``: the scenario's perception (the tag
detector and its features) and servo law run on recorded images, open loop, as a Drake
diagram (:mod:`drake_vs.app.replay.diagram`) with the recording's frames in place of the
simulated camera.

SOURCE: an MCAP file (``drake-vs run --record``; topics ``--image-topic`` /camera/image,
foxglove.RawImage, and ``--info-topic`` /camera/calibration, foxglove.CameraCalibration), a
ROS 2 bag folder (sensor_msgs/Image and CameraInfo on the two topics), a folder of png / jpg
images (sorted by name, at ``--fps``) or a video file, the last two with ``--calibration``
(OpenCV's or ROS's camera calibration YAML).  The law runs on the recording's camera (its
calibration), at the recording's frame period, ``delay`` after each frame's capture time (the
recording's own for MCAP and bags, else the scenario's sensor output + processing delay).
``servo.depth: !MeasuredDepth`` reads the corners' depths at the tag's PnP pose: no depth
image is recorded.

Writes into ``--out`` (optional): ``log.csv`` (one row per servo sample: t, step,
capture_time, detected, u0..v{n-1} px, the depths used, visible*, the commanded twist vx..wz
in the camera frame, error_norm, pixel_error_norm, e*), ``summary.json`` (the run's keys that
apply, and a ``replay`` block: frames read, dropped (time gaps over 1.5 periods), out of order,
duplicates, without calibration, detected), ``twist.png`` and ``error.png``.  Exit 0 replayed,
2 bad input (the recording, a flag, the scenario, --out), 4 the tag detected in no frame.
"""
from __future__ import annotations

import contextlib
import os

import numpy as np

from drake_vs.app.errors import EXIT_NOT_DETECTED
from drake_vs.app.output import folder, plots, provenance, results
from drake_vs.app.output.mcap_recording import MCAP_MAGIC
from drake_vs.app.replay import diagram as replay_diagram, sources
from drake_vs.app.replay.sources import ReplayError
from drake_vs.app.scenario import load_scenario

TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")
#: a gap between two frames longer than this many periods counts frames as dropped
GAP_PERIODS = 1.5


def add_parser(sub) -> None:
    p = sub.add_parser("replay", help="run a scenario's perception and servo law on recorded images (open loop)",
                       description=__doc__.split("\n\n")[0] + "  Exit 0 replayed, 2 bad input (the recording, "
                       "a flag, the scenario, --out), 4 the tag detected in no frame.")
    p.add_argument("source", help="an MCAP file, a ROS 2 bag folder, a folder of png/jpg images or a video file")
    p.add_argument("--scenario", required=True, help="the scenario whose tag detector and servo law run")
    p.add_argument("--out", help="output folder (log.csv, summary.json, plots)")
    p.add_argument("--calibration", metavar="YAML",
                   help="camera calibration for a folder or a video (OpenCV FileStorage or ROS camera_info YAML)")
    p.add_argument("--fps", type=float, default=None,
                   help="frame rate of a folder of images (default 30) or a video (default: its own)")
    p.add_argument("--image-topic", default=None, help="MCAP: default /camera/image; bag: default /camera/image_raw")
    p.add_argument("--info-topic", default=None,
                   help="MCAP: default /camera/calibration; bag: default /camera/camera_info")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="as for run")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=command)


def command(args) -> int:
    scenario = load_scenario(args.scenario, overrides=args.set)
    result = replay(args.source, scenario, out_dir=args.out, calibration=args.calibration, fps=args.fps,
                    image_topic=args.image_topic, info_topic=args.info_topic, make_plots=not args.no_plots,
                    command=getattr(args, "argv", None))
    print_summary(result.summary)
    if args.out:
        print(f"results in     {args.out}/ (" + ", ".join(os.path.basename(f) for f in result.files) + ")")
    return 0 if result.summary["replay"]["detected"] else EXIT_NOT_DETECTED


class ReplayResult:
    def __init__(self, summary: dict, log: dict, files: list[str]):
        self.summary, self.log, self.files = summary, log, files


def read_source(source: str, *, calibration: str | None = None, fps: float | None = None,
                image_topic: str | None = None, info_topic: str | None = None):
    """The :class:`~drake_vs.app.replay.sources.Recording` at ``source`` (its kind from what it is)."""
    if fps is not None and not (np.isfinite(fps) and 0 < fps <= 10_000):
        raise ReplayError(f"--fps must be in (0, 10000] frames per second, got {fps}")
    if not os.path.exists(source):
        raise ReplayError(f"{source}: no such file or folder")
    bag = os.path.isdir(source) and os.path.exists(os.path.join(source, "metadata.yaml"))
    if source.lower().endswith(".mcap") and os.path.isfile(source) or _is_mcap(source):
        return sources.read_mcap(source, image_topic or "/camera/image", info_topic or "/camera/calibration")
    if bag:
        return sources.read_rosbag(source, image_topic or "/camera/image_raw", info_topic or "/camera/camera_info")
    for flag, value in (("--image-topic", image_topic), ("--info-topic", info_topic)):
        if value is not None:
            raise ReplayError(f"{flag}: is for an MCAP file or a ROS 2 bag; {source} is neither")
    if calibration is None:
        raise ReplayError(f"--calibration: a folder of images or a video needs the camera's calibration YAML "
                          f"(OpenCV's or ROS's format) for {source}")
    camera = sources.read_calibration(calibration)
    if os.path.isdir(source):
        return sources.read_folder(source, camera, fps or 30.0, calibration)
    return sources.read_video(source, camera, fps, calibration)


def _is_mcap(path: str) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def frame_report(recording, period: float) -> dict:
    """The ``replay`` block's counts of the recording's frames (without ``detected``)."""
    times = recording.times
    gaps = np.diff(times)
    long = gaps > GAP_PERIODS * period
    dropped = int(np.sum(np.round(gaps[long] / period) - 1)) if len(gaps) else 0
    return {"source": os.path.abspath(recording.source), "kind": recording.kind,
            "frames_read": len(times) + recording.duplicates, "frames_replayed": len(times),
            "frames_dropped": dropped, "gaps": [[float(a), float(b)] for a, b in zip(times[:-1][long], times[1:][long])],
            "out_of_order": recording.out_of_order, "duplicates": recording.duplicates,
            "without_calibration": recording.without_calibration,
            "first_frame_time": float(times[0]), "last_frame_time": float(times[-1]), "period": period,
            "camera": {k: getattr(recording.camera, k) for k in ("width", "height", "fx", "fy", "cx", "cy")}
            | {"distortion": list(recording.camera.distortion)}}


def replay(source: str, scenario, *, out_dir: str | None = None, calibration: str | None = None,
           fps: float | None = None, image_topic: str | None = None, info_topic: str | None = None,
           make_plots: bool = True, command: list[str] | None = None) -> ReplayResult:
    """Replay ``source`` through ``scenario`` (a :class:`~drake_vs.app.scenario.loader.Scenario`);
    write into ``out_dir`` if given (staged: whole or not at all).  ReplayError / ScenarioError /
    OutputError for bad input."""
    replay_diagram.check_scenario(scenario)
    with contextlib.ExitStack() as stack:
        stage = None if out_dir is None else stack.enter_context(folder.staged(out_dir))
        recording = read_source(source, calibration=calibration, fps=fps, image_topic=image_topic,
                                info_topic=info_topic)
        delay = recording.delay
        if delay is None or not delay > 0:
            sensor = scenario.platform.sensor if scenario.is_robot else None
            delay = sensor.output_delay + sensor.processing_delay if sensor is not None else 0.0
        system = replay_diagram.build(scenario, recording, max(delay, 1e-6))
        records = replay_diagram.simulate(system)
        header, rows = log_table(records, system)
        log = {h: rows[:, i] for i, h in enumerate(header)}
        summary = summarize(scenario, recording, system, log, command)
        files = [] if stage is None else write_outputs(stage, header, rows, log, summary, make_plots)
    if out_dir is not None:
        files = folder.moved(files, stage, os.path.abspath(out_dir))
    return ReplayResult(summary, log, files)


def log_table(records: dict, system) -> tuple[list[str], np.ndarray]:
    """(header, rows) of the replay's log.csv (the module's columns)."""
    t = records["t"]
    N, n = len(t), system.spec.num_points
    names = system.controller.diagnostic_names()
    diag = records["diagnostics"]
    uv = system.camera.unnormalize(records["features"].reshape(N, n, 2)).reshape(N, 2 * n)
    goal = system.camera.unnormalize(system.spec.desired_xy).reshape(-1)
    cols = {"t": t, "step": np.arange(N), "capture_time": records["capture_time"][:, 0],
            "detected": records["detected"][:, 0], "error_norm": diag[:, names.index("error_norm")],
            "pixel_error_norm": np.linalg.norm(uv - goal, axis=1)}
    cols.update({c: records["twist"][:, i] for i, c in enumerate(TWIST)})
    for i in range(n):
        cols[f"u{i}"], cols[f"v{i}"] = uv[:, 2 * i], uv[:, 2 * i + 1]
    for i in range(n):
        cols[f"depth{i}"] = records["depths"][:, i]
    for i in range(n):
        name = f"depth_used{i}"
        cols[name] = diag[:, names.index(name)] if name in names else np.full(N, np.nan)
    for i in range(n):
        cols[f"visible{i}"] = records["visible"][:, i]
    for name in names:
        if name.startswith("e") and name[1:].isdigit() or name in ("condition_number", "gain", "valid", "rank"):
            cols[name] = diag[:, names.index(name)]
    header = list(cols)
    return header, (np.column_stack([cols[h] for h in header]) if N else np.zeros((0, len(header))))


def summarize(scenario, recording, system, log: dict, command) -> dict:
    """summary.json of a replay: the replay block, the commanded twists and the pixel errors."""
    report = frame_report(recording, system.period)
    detected = log["detected"] > 0.5
    report["detected"] = int(detected.sum())
    report["depth_source"] = system.depth_source
    report["delay"] = system.delay
    twist = np.column_stack([log[c] for c in TWIST])
    valid = np.isfinite(twist).all(axis=1) & detected
    speed = np.linalg.norm(twist[:, :3], axis=1)
    rate = np.linalg.norm(twist[:, 3:], axis=1)

    def last(a):
        finite = np.flatnonzero(np.isfinite(a))
        return float(a[finite[-1]]) if len(finite) else None

    summary = {"status": "replayed", "command": command, "scenario": scenario.name,
               "message": (f"the law commanded a twist on {int(valid.sum())} of {len(valid)} servo samples "
                           f"(the tag detected in {report['detected']})"),
               "steps": len(log["t"]), "period": system.period, "replay": report,
               "twist": {"frame": "camera", "units": "m/s, rad/s", "samples": int(valid.sum()),
                         "first": twist[valid][0].tolist() if valid.any() else None,
                         "last": twist[valid][-1].tolist() if valid.any() else None,
                         "mean": twist[valid].mean(axis=0).tolist() if valid.any() else None,
                         "max_linear_speed": float(speed[valid].max()) if valid.any() else None,
                         "max_angular_speed": float(rate[valid].max()) if valid.any() else None},
               "initial_pixel_error_norm": next((float(v) for v in log["pixel_error_norm"] if np.isfinite(v)), None),
               "final_pixel_error_norm": last(log["pixel_error_norm"]),
               "final_error_norm": last(log["error_norm"]),
               "drake_vs_version": provenance.version()}
    return summary


def write_outputs(out: str, header, rows, log: dict, summary: dict, make_plots: bool) -> list[str]:
    files = [os.path.join(out, "log.csv"), os.path.join(out, "summary.json")]
    results.write_log_csv(files[0], header, rows)
    results.write_summary(files[1], summary)
    if make_plots and len(rows):
        files.append(os.path.join(out, "twist.png"))
        plots.plot_twist(log, files[-1])
        files.append(os.path.join(out, "error.png"))
        plots.plot_error(log, files[-1])
    return files


def print_summary(s: dict) -> None:
    r, tw = s["replay"], s["twist"]
    fmt = lambda v: "n/a" if v is None else " ".join(f"{x:+.4f}" for x in v)   # noqa: E731
    print(f"source         {r['source']} ({r['kind']}, {r['camera']['width']}x{r['camera']['height']})")
    print(f"frames         {r['frames_read']} read, {r['frames_dropped']} dropped, {r['out_of_order']} out of "
          f"order, {r['duplicates']} duplicates, {r['without_calibration']} without calibration; "
          f"tag detected in {r['detected']}")
    print(f"servo          {s['steps']} samples every {s['period']:.4g} s, {r['delay'] * 1e3:.3g} ms after each "
          f"capture; depths: {r['depth_source']}")
    print(f"twist (camera) first {fmt(tw['first'])}  (vx vy vz m/s, wx wy wz rad/s)")
    print(f"               last  {fmt(tw['last'])}")
    print(f"               mean  {fmt(tw['mean'])}")
    if tw["max_linear_speed"] is not None:
        print(f"peak           {tw['max_linear_speed']:.4g} m/s, {tw['max_angular_speed']:.4g} rad/s")
    e0, e1 = s["initial_pixel_error_norm"], s["final_pixel_error_norm"]
    if e0 is not None:
        print(f"pixel error    {e0:.4g} px at the first detection, {e1:.4g} px at the last")


__all__ = ["ReplayResult", "add_parser", "command", "read_source", "replay"]
