"""``run()``: build a scenario's diagram, simulate it and write the results to disk."""
from __future__ import annotations

import contextlib
import dataclasses
import datetime
import math
import os
import time

import numpy as np

from drake_vs.app import photometric_setup, builders as setup
from drake_vs.app.output import (folder as output, foxglove_live, mcap_recording, meshcat_drawing, photometric_plots,
                                 plots, provenance, results, rosbag_recording, video)
from drake_vs.app.errors import (EXIT_BAD_SCENARIO, EXIT_CONVERGED, EXIT_DIVERGED,  # noqa: F401 (runner.EXIT_*)
                                 EXIT_INTERNAL_ERROR, EXIT_LIMITS_EXCEEDED, EXIT_NOT_CONVERGED,
                                 EXIT_NOT_DETECTED, EXIT_WALL_TIME, ScenarioError)
from drake_vs.app.output.diagram_picture import write_diagram_picture
from drake_vs.app.output.report import write_report
from drake_vs.core import se3, tracking
from drake_vs.core.motion import TargetTrajectory
from drake_vs.app import custom_controller
from drake_vs.app.scenario.loader import Scenario, dump_scenario, load_scenario, plugins_used
from drake_vs.diagrams.simulation import simulate
from drake_vs.diagrams.stop_rule import Status
from drake_vs.systems.frame_recorder import FrameRecording

#: a peak ratio above 1 + this counts as exceeding the limit (the arm tracks its clipped
#: desired state closely but not exactly)
LIMIT_TOLERANCE = {"velocity": 0.05, "acceleration": 0.05, "torque": 1e-6}


@dataclasses.dataclass
class RunResult:
    """What a run returns: ``summary`` (the summary.json dict), ``log`` (column name ->
    array, the log.csv columns), ``files`` (the paths written); ``recording`` (the ``--record``
    MCAP file, :class:`~drake_vs.app.output.mcap_recording.Recording`, or None; ``rosbag``: the
    ``--rosbag`` bag's, or None); ``status``
    (the verdict, a :class:`~drake_vs.diagrams.stop_rule.Status`) and ``exit_code`` (drake-vs run's)."""
    summary: dict
    log: dict[str, np.ndarray]
    files: list[str]
    recording: mcap_recording.Recording | None = None
    rosbag: mcap_recording.Recording | None = None
    foxglove: dict[str, int] | None = None      # --foxglove: the messages published per topic

    @property
    def status(self) -> Status:
        return Status(self.summary["status"])

    @property
    def exit_code(self) -> int:
        if self.summary.get("limits_exceeded"):
            # an arm that exceeded its limits: 7 whatever else happened (the message says both)
            return EXIT_LIMITS_EXCEEDED
        if self.status is Status.CONVERGED:
            return EXIT_CONVERGED
        if self.status is Status.TARGET_NOT_DETECTED:
            return EXIT_NOT_DETECTED
        if self.status is Status.WALL_TIME_EXCEEDED:
            return EXIT_WALL_TIME
        return EXIT_DIVERGED if self.status.diverged else EXIT_NOT_CONVERGED


def build(scenario: Scenario, *, meshcat=None, record_frames=None, controller=None, cache_dir=None):
    """The diagram wrapper of ``scenario``: free-flying camera, or eye-in-hand robot
    (``record_frames``: a :class:`~drake_vs.systems.frame_recorder.FrameRecording` to keep
    the robot camera's frames, or None; ``controller``: a servo-law system replacing the
    scenario's, :mod:`drake_vs.app.custom_controller`; ``cache_dir``: where photometric VS
    keeps its panel model and subspace basis)."""
    return setup.make_diagram(scenario, meshcat=meshcat, controller=controller,
                              record_frames=record_frames if scenario.is_robot else None,
                              cache_dir=cache_dir)


def run(*, scenario: Scenario | str, out_dir: str | None = None, make_plots: bool = True,
        meshcat=None, record_meshcat: bool | None = None, realtime_rate: float = 0.0,
        video: bool = False, command: list[str] | None = None, progress=None,
        controller=None, record: str | None = None, rosbag: str | None = None,
        rosbag_storage: str = "mcap", foxglove=None, foxglove_wait: float = 0.0) -> RunResult:
    """Simulate ``scenario`` (a :class:`Scenario` or a path); write files into ``out_dir`` if given.

    Robot scenarios: ``meshcat`` is a live ``Meshcat`` to show the run in; when
    ``record_meshcat`` (default: the scenario's ``meshcat`` key, if ``out_dir`` is
    given) the run is recorded and saved as ``meshcat.html``.  A live ``meshcat`` also gets
    the recording after the run (to replay).  ``video`` (with ``out_dir``): write
    ``camera.mp4`` (or ``camera.gif``), the camera's frames with the features drawn.
    ``command``: the command line, recorded in the summary; ``progress(t, t_end)``: called
    as the simulation advances (:class:`drake_vs.app.progress.Progress`).  ``controller``:
    your own servo law, a factory ``f(request) -> System`` with the ports of
    :mod:`drake_vs.app.custom_controller` (checked before anything runs); the log, plots
    and summary are written as for the built-in law.  ``record``: write the run into this
    MCAP file too (:mod:`drake_vs.app.output.mcap_recording`; checked, with the interop
    extra, before simulating; written whole or not at all, like ``out_dir``).  ``rosbag``: write
    it as a ROS 2 bag folder too (:mod:`drake_vs.app.output.rosbag_recording`; ``rosbag_storage``
    ``mcap`` or ``sqlite3``), checked and written as ``record`` is.  ``foxglove``: a port (or a
    started :class:`~drake_vs.app.output.foxglove_live.LiveServer`) to publish the record topics
    on live as the run simulates (:mod:`drake_vs.app.output.foxglove_live`; a port's server stops
    when the run ends); ``foxglove_wait``: s to wait for a client to subscribe before simulating.
    """
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    if video and photometric_setup.is_photometric(scenario):
        raise ScenarioError("--video: not built for photometric VS yet (its images.png shows the "
                            "start, desired and end images)")
    law = None
    from_python = controller is not None and scenario.controller is None
    if controller is None and scenario.controller is not None:       # the scenario names its own law
        controller = custom_controller.load_factory(scenario.controller, key="controller")
    if controller is not None:
        law = custom_controller.make_controller(controller, scenario)
    if record is not None:
        mcap_recording.require_foxglove()              # the interop extra, before simulating
    if rosbag is not None:
        rosbag_recording.require_rosbags()
        if rosbag_storage not in rosbag_recording.STORAGES:
            raise ScenarioError(f"--rosbag-storage {rosbag_storage}: not one of {', '.join(rosbag_recording.STORAGES)}")
    with contextlib.ExitStack() as stack:
        # the results folder is checked (and a fresh one made beside it) before simulating;
        # it replaces out_dir only when every file is written
        stage = None if out_dir is None else stack.enter_context(output.staged(out_dir))
        record_stage = None if record is None else stack.enter_context(mcap_recording.staged_file(record, out_dir))
        bag_stage = None if rosbag is None else stack.enter_context(rosbag_recording.staged_bag(rosbag, out_dir))
        live = None if foxglove is None else stack.enter_context(foxglove_live.serving(foxglove))
        result = _run(scenario, stage, make_plots, meshcat, record_meshcat, realtime_rate, video,
                      command=command, progress=progress, controller=law, from_python=from_python,
                      cache_dir=photometric_setup.cache_dir_for(out_dir), record=record_stage,
                      rosbag=bag_stage and (bag_stage, rosbag_storage),
                      foxglove=live and (live, foxglove_wait))
    if result.recording is not None:
        result.recording.path = os.path.abspath(record)
    if result.rosbag is not None:
        result.rosbag.path = os.path.abspath(rosbag)
    if out_dir is not None:
        result.files = output.moved(result.files, stage, os.path.abspath(out_dir))
    return result


def _run(scenario: Scenario, out_dir: str | None, make_plots: bool, meshcat, record_meshcat,
         realtime_rate: float, video: bool = False, command: list[str] | None = None,
         progress=None, controller=None, cache_dir: str | None = None,
         from_python: bool = False, record: str | None = None, rosbag=None, foxglove=None) -> RunResult:
    started, wall0 = datetime.datetime.now(datetime.timezone.utc), time.perf_counter()
    if record_meshcat is None:
        record_meshcat = scenario.is_robot and scenario.platform.meshcat and out_dir is not None
    live = scenario.is_robot and meshcat is not None     # a viewer may watch: it gets the replay too
    if scenario.is_robot and record_meshcat and meshcat is None:
        meshcat = meshcat_drawing.recording_meshcat()    # quiet: no "listening for connections"
    video = video and out_dir is not None
    system = build(scenario, meshcat=meshcat if scenario.is_robot else None,
                   record_frames=_frame_recording(scenario, video, meshcat is not None,
                                                  record is not None or rosbag is not None, foxglove is not None),
                   controller=controller, cache_dir=cache_dir)
    recording = getattr(system, "visualizer", None) is not None and (record_meshcat or live)
    if recording:
        view = meshcat_drawing.set_workcell_view(
            system.meshcat, meshcat_drawing.arm_base_position(system.plant, system.arm),
            system.X_WO.translation())
        system.visualizer.StartRecording(live)          # live: the viewer sees the run as it runs
    publisher, waited = None, 0.0
    if foxglove is not None:           # (the server, s to wait for a client)
        publisher = _live_publisher(foxglove[0], scenario, system)
        waited = time.perf_counter()
        foxglove[0].wait_for_client(foxglove[1])
        waited = time.perf_counter() - waited
    stop = setup.make_stop_rule(scenario)
    stop.started = wall0 + waited      # the wall-clock limit counts the set-up too (not the wait)
    sim = simulate(system if publisher is None else publisher.tap(system), stop, realtime_rate=realtime_rate,
                   on_progress=progress)
    header, rows = _log_table(system, sim.records)
    extra = {"scenario": scenario.name}
    model = setup.model_report(scenario)
    if model is not None:
        extra["law_model"] = model
    X_goal = setup.desired_X_WC(scenario)
    poses, X_pose_goal = sim.records["pose"], X_goal
    if setup.is_eye_to_hand(scenario):      # the tag pose in the fixed camera against the true goal
        poses, X_pose_goal = _eye_to_hand_goal(scenario, poses)
    header, rows, tracked = _goal_columns(scenario, header, rows, poses, X_pose_goal)
    log = {h: rows[:, i] for i, h in enumerate(header)}
    if X_goal is not None and len(rows):
        # against the goal where the target is now (a moving target carries the goal along)
        extra.update(final_position_error=float(log["goal_position_error"][-1]),
                     final_rotation_error_deg=float(log["goal_rotation_error_deg"][-1]))
    if tracked is not None:
        extra["tracking"] = dataclasses.asdict(tracked)
    observer = setup.depth_observer_report(system, sim.simulator.get_context(), log)   #
    if observer is not None:
        extra["depth_observer"] = observer
    if getattr(system, "subspace", None) is not None:
        extra["subspace"] = system.subspace
    threads = photometric_setup.learned_threads(scenario)
    if threads is not None:             # a learned scheme: its network's time per frame
        extra["inference"] = results.inference_figures(log.get("inference_ms"), threads)
    if scenario.is_robot:
        extra["simulated_time"] = sim.simulator.get_context().get_time()
        extra.update(_limits(system, sim))
    extra["provenance"] = provenance.record(scenario, command, started, time.perf_counter() - wall0,
                                            sim.simulator.get_context().get_time())
    error_rows = _error_rows(system)
    if error_rows is not None:
        extra["error_rows"] = error_rows      # the names of e0, e1, ... (log.csv, error.png)
    message = sim.stop.message
    if extra.get("limits_exceeded"):
        message += "; and the arm exceeded its limits: " + _limits_line(extra["limits"], extra["limits_exceeded"])
    summary = results.summarize(header, rows, status=sim.status.value, message=message,
                                steps_to_threshold=sim.stop.steps_to_threshold,
                                period=scenario.servo_period, extra=extra,
                                image_size=(scenario.camera.width, scenario.camera.height))
    if model is not None and summary.get("final_law_pixel_error_norm") is not None:
        # the verdict is the law's (its error, its model); say where the true image ended
        summary["message"] += (f"; the law's model differs from the true camera: the true image ends "
                               f"{summary.get('final_true_pixel_error_norm', summary['final_pixel_error_norm']):.3g} px "
                               f"from the goal")
    frames = _recorded_frames(system, sim.simulator.get_context())
    if publisher is not None:
        publisher.finish(summary)
    if recording:
        _finish_meshcat(system, log, frames, view)
    files: list[str] = []
    if out_dir is not None:
        log_path = os.path.join(out_dir, "log.csv")
        results.write_log_csv(log_path, header, rows)
        summary_path = os.path.join(out_dir, "summary.json")
        results.write_summary(summary_path, summary)
        files += [log_path, summary_path, _write_scenario(scenario, command, out_dir, from_python)]
        if make_plots and len(rows):
            files += _write_plots(scenario, system, log, summary, X_goal, out_dir)
        if video:
            files += _write_video(scenario, system, log, frames, out_dir)
        if scenario.is_robot and record_meshcat and system.visualizer is not None:
            files.append(_write_meshcat(system, out_dir))
        # the composed diagram, also where the run simulated the fused free-flying loop
        picture = system.picture_diagram() if hasattr(system, "picture_diagram") else system.diagram
        files += write_diagram_picture(picture, out_dir)
        files.append(write_report(out_dir, summary, files))     # last: it shows the others
    recorded = None
    if record is not None:
        recorded = mcap_recording.write_mcap(record, scenario, log, summary, frames=frames,
                                             desired_uv=None if photometric_setup.is_photometric(scenario)
                                             else _goal_uv(system), joint_names=_joint_names(system))
    bag = None
    if rosbag is not None:          # (the folder to write the bag at, the storage)
        bag = rosbag_recording.write_rosbag(rosbag[0], scenario, log, summary, frames=frames,
                                            joint_names=_joint_names(system), storage=rosbag[1])
    return RunResult(summary=summary, log=log, files=files, recording=recorded, rosbag=bag,
                     foxglove=None if publisher is None else dict(publisher.channels.counts))


def _log_table(system, records: dict):
    """(header, rows) of log.csv from the logger's ``records``."""
    return results.log_table(records, system.intrinsics, system.desired_xy, system.controller.diagnostic_names(),
                             feature_camera=getattr(system, "feature_camera", None),
                             law_camera=getattr(system, "law_camera", None), goal_uv=getattr(system, "goal_uv", None))


def _live_publisher(live, scenario: Scenario, system):
    """The ``--foxglove`` publisher of ``system``'s rows on ``live`` (its channels advertised)."""
    def to_log(records):
        header, rows = _log_table(system, records)
        return {h: rows[:, i] for i, h in enumerate(header)}
    recorder = getattr(system, "frame_recorder", None)
    return foxglove_live.Publisher(
        live, scenario, system.logger.columns, to_log,
        frames_of=None if recorder is None else (lambda root: _recorded_frames(system, root)),
        error_rows=_error_rows(system), joint_names=_joint_names(system),
        desired_uv=None if photometric_setup.is_photometric(scenario) else _goal_uv(system))


def _error_rows(system) -> list[str] | None:
    """The names of the logged error rows e0, e1, ... when the servo's one task names them (a
    feature task: ``points.x0``, ``point3d.Z``, ... the rows ``select:`` kept), else None."""
    tasks = getattr(system.controller, "tasks", None)
    if not tasks or len(tasks) != 1 or not hasattr(tasks[0], "row_names"):
        return None
    names = list(tasks[0].row_names)
    m = sum(1 for name in system.controller.diagnostic_names() if name[:1] == "e" and name[1:].isdigit())
    return names if len(names) == m else None


def _limits_line(report: dict, exceeded: list[str]) -> str:
    """``velocity 197x, position`` : each exceeded limit with its peak ratio."""
    keys = {"velocity": "peak_velocity_ratio", "acceleration": "peak_acceleration_ratio",
            "torque": "peak_torque_ratio"}
    return ", ".join(f"{name} {report[keys[name]]:.3g}x" if name in keys else f"{name} (margin "
                     f"{report['min_position_margin_rad']:.3g} rad)" for name in exceeded)


def _limits(system, sim) -> dict:
    """The robot's ``limits`` report (peak ratios, position margins) and which it exceeded."""
    monitor = system.limit_monitor
    report = monitor.report(monitor.GetMyContextFromRoot(sim.simulator.get_context()))
    exceeded = [name for name, key in (("velocity", "peak_velocity_ratio"),
                                       ("acceleration", "peak_acceleration_ratio"),
                                       ("torque", "peak_torque_ratio"))
                if report[key] > 1.0 + LIMIT_TOLERANCE[name]]
    if report["min_position_margin_rad"] < 0.0:
        exceeded.append("position")
    return {"limits": report, "limits_exceeded": exceeded}


def _write_plots(scenario: Scenario, system, log: dict, summary: dict, X_goal, out_dir: str) -> list[str]:
    """The run's PNG plots (and the robot's joints.png)."""
    if photometric_setup.is_photometric(scenario):
        poses = [se3.pose([log[f"X_WC_{c}"][k] for c in "xyz"], [log[f"X_WC_r{c}"][k] for c in "xyz"])
                 for k in (0, -1)]
        images = (system.scene.render(poses[0])[0], system.desired_image, system.scene.render(poses[1])[0])
        files = photometric_plots.write_plots(out_dir, log, images, photometric_setup.panel_corners_W(scenario),
                                              None if X_goal is None else X_goal.translation(),
                                              image_threshold=scenario.stop.image_error_threshold,
                                              region_rms=(summary.get("initial_image_error_rms"),
                                                          summary.get("final_image_error_rms")))
    else:
        camera = system.intrinsics
        files = plots.write_plots(out_dir, log, camera, _goal_uv(system),
                                  setup.target_points_W(scenario),
                                  None if X_goal is None else X_goal.translation(),
                                  threshold_px=scenario.stop.pixel_error_threshold,
                                  error_threshold=scenario.stop.error_threshold,
                                  time_to_threshold=summary["time_to_threshold"],
                                  error_rows=summary.get("error_rows"))
    if "q0" in log:
        files.append(plots.plot_joints(log, os.path.join(out_dir, "joints.png"),
                                       limits=system.station.limits))
    return files


def _write_scenario(scenario: Scenario, command: list[str] | None, out_dir: str,
                    custom_law_from_python: bool = False) -> str:
    """``scenario.yaml``: the scenario as run (after --set, defaults filled in, the plugins
    it used and its ``controller``); ``drake-vs run scenario.yaml`` repeats the run (the same
    log.csv), or refuses naming the plugin that is missing."""
    how = "from Python" if command is None else "by: " + " ".join(["drake-vs", *command])
    scenario = dataclasses.replace(scenario, plugins=plugins_used(scenario))
    repeat = ("Every key is written, defaults included; `drake-vs run` on this\n"
              "file repeats the run.")
    if custom_law_from_python:
        repeat = ("Every key is written, defaults included.  The servo law was a Python\n"
                  "callable given to run(): this file runs the built-in law unless you set\n"
                  "controller: MODULE:FUNCTION.")
    path = os.path.join(out_dir, "scenario.yaml")
    with open(path, "w", encoding="utf-8") as f:
        f.write(dump_scenario(scenario, f"The scenario as run (drake-vs {provenance.version()}), {how}\n"
                              + repeat))
    return path


def _goal_columns(scenario: Scenario, header: list[str], rows: np.ndarray, poses: np.ndarray, X_goal):
    """The log's target and goal columns: ``X_WO_x/y/z`` (a moving target's origin in the
    world, m), ``goal_position_error`` (m) and ``goal_rotation_error_deg`` (the camera
    against the goal pose where the target is at that row's time); and the tracking
    figures of a moving target (None for a still one)."""
    t = rows[:, header.index("t")] if len(rows) else np.zeros(0)
    motion = TargetTrajectory.of(scenario.target.motion)
    extra: dict[str, np.ndarray] = {}
    if motion is not None:
        p_WO = tracking.target_positions(t, setup.make_pose(scenario.target.X_WO).translation(), motion)
        extra.update({f"X_WO_{c}": p_WO[:, i] for i, c in enumerate("xyz")})
    dr = None
    if X_goal is not None:
        X_WC = [se3.pose_from_vector(p) for p in poses]
        dp, dr = tracking.pose_errors(X_WC, tracking.goal_poses(t, X_goal, motion))
        extra.update(goal_position_error=dp, goal_rotation_error_deg=np.degrees(dr))
    if extra:
        header = header + list(extra)
        rows = np.column_stack([rows] + [extra[k] for k in extra]) if len(rows) else \
            np.zeros((0, len(header)))
    if motion is None or not len(rows):
        return header, rows, None
    col = {h: rows[:, i] for i, h in enumerate(header)}
    n = sum(1 for h in header if h.startswith("depth") and h[5:].isdigit())
    pixel = col.get("true_pixel_error_norm", col["pixel_error_norm"]) / math.sqrt(n)
    p_WC = np.column_stack([col["X_WC_x"], col["X_WC_y"], col["X_WC_z"]])
    figures = tracking.tracking_figures(t, pixel, p_WC, X_goal, motion,
                                        scenario.target.motion.tracking_window, rotation_error=dr)
    return header, rows, figures


def _eye_to_hand_goal(scenario: Scenario, poses: np.ndarray):
    """Eye-to-hand: (the tag's poses in the fixed camera, X_CT = X_TC^-1 of each logged
    pose, as pose vectors; the true goal X_CdT or None), so that the goal columns give the
    tag's position (m; in the camera, hence in the world) and rotation error at the goal."""
    X_CT = [se3.pose_to_vector(se3.pose_from_vector(p).inverse()) for p in poses]
    return np.array(X_CT).reshape(-1, 7), setup.eye_to_hand_true_goal(scenario)


def _goal_uv(system) -> np.ndarray:
    """The true goal pixels (n, 2): the diagram's ``goal_uv`` when the law's model is not the
    true camera, else the law's goal through the camera."""
    goal_uv = getattr(system, "goal_uv", None)
    return system.intrinsics.unnormalize(system.desired_xy) if goal_uv is None else goal_uv


def _frame_recording(scenario: Scenario, video: bool, meshcat: bool, record: bool = False, live: bool = False):
    """What the robot's frame recorder keeps: every frame at full size for ``--record``, every
    frame for a video, the first and the last for Meshcat's images (``live``, ``--foxglove``: at
    full size, the newest is the live image), else no recorder."""
    if not scenario.is_robot or not (video or meshcat or record or live) or photometric_setup.is_photometric(scenario):
        return None
    if record:
        return FrameRecording(scale=1.0, keep="all", max_bytes=mcap_recording.RECORD_MAX_BYTES)
    if live:
        return FrameRecording(scale=1.0, keep="all" if video else "ends")
    return FrameRecording(keep="all" if video else "ends")


def _joint_names(system) -> list[str] | None:
    """The arm's one-position joints in q's order (the MCAP's joint states), or None."""
    plant, arm = getattr(system, "plant", None), getattr(system, "arm", None)
    if plant is None or arm is None:
        return None
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(arm)]
    joints = sorted((j for j in joints if j.num_positions() == 1), key=lambda j: j.position_start())
    return [j.name() for j in joints]


def _recorded_frames(system, root_context):
    recorder = getattr(system, "frame_recorder", None)
    return None if recorder is None else recorder.frames(recorder.GetMyContextFromRoot(root_context))


def _write_video(scenario: Scenario, system, log, frames, out_dir: str) -> list[str]:
    goal_uv = _goal_uv(system)
    if scenario.is_robot:
        path = video.write_robot_video(out_dir, frames, goal_uv, 1.0 / system.period)
    else:
        path = video.write_free_flying_video(out_dir, log, system.intrinsics, goal_uv, scenario.servo_period)
    return [] if path is None else [path]


def _finish_meshcat(system, log, frames, view) -> None:
    """End the recording; add the camera's path and frustum, and its first and last frames
    beside the workcell; publish the recording (the page, and a live viewer's replay)."""
    system.visualizer.StopRecording()
    meshcat_drawing.draw_camera_path(system.meshcat, log, system.intrinsics)
    images = video.end_images(frames, _goal_uv(system), log)
    if images:
        meshcat_drawing.show_images(system.meshcat, images, *view)
    system.visualizer.PublishRecording()


def _write_meshcat(system, out_dir: str) -> str:
    path = os.path.join(out_dir, "meshcat.html")
    with open(path, "w", encoding="utf-8") as f:
        f.write(system.meshcat.StaticHtml())
    return path

