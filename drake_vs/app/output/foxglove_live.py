"""``drake-vs run SCENARIO --foxglove``: the ``--record`` topics live from a Foxglove WebSocket
server on localhost (foxglove-sdk, the ``interop`` extra) while the run simulates, paced in
real time (as ``--meshcat``).

The messages are :mod:`~drake_vs.app.output.mcap_recording`'s (the same conversions, one
log row at a time): each servo step's row is published right after the logger wrote it (the
logger's per-row callback, after the stop rule's check); publishing reads the row and the
frame recorder's newest frame and changes nothing in the simulation (the log is the same with
and without ``--foxglove``).  Log times are the simulation clock in ns (from 0, as in the
MCAP file).  Differences from the file: ``/camera/calibration`` is sent with every row (a
viewer that connects late gets it); a moving target's ``/tf`` holds its start pose (its log
column is computed after the run); ``/run/verdict`` comes once the run ends; a client that
connects late misses the earlier messages (the server keeps no history).
"""
from __future__ import annotations

import contextlib
import threading
import time

import numpy as np

from drake_vs.app.output import mcap_recording as mcap, recorded_streams as streams
from drake_vs.app.output.recorded_streams import RecordError

#: the default ``--foxglove-port`` (Foxglove's own default)
DEFAULT_PORT = 8765

#: after a client's first subscription the run waits until no new one came for this long (s)
#: -- a client subscribes topic by topic as it learns of them -- but at most _SUBSCRIBE_MAX s
_SUBSCRIBE_GRACE = 0.5
_SUBSCRIBE_MAX = 5.0


def _listener(foxglove):
    """A foxglove-sdk ServerListener whose ``subscribed`` event is set once a client subscribes."""
    import foxglove.websocket

    class Listener(foxglove.websocket.ServerListener):
        def __init__(self):
            self.subscribed = threading.Event()
            self.last = 0.0             # time.monotonic() of the latest subscription

        def on_subscribe(self, client, channel) -> None:
            self.last = time.monotonic()
            self.subscribed.set()
    return Listener()


class LiveServer:
    """A started WebSocket server on ``host``:``port`` (``port``: the one bound) with its own
    foxglove-sdk context; :meth:`stop` ends it."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1"):
        self.modules = mcap.require_foxglove("--foxglove")
        foxglove = self.modules[0]
        self.context = foxglove.Context()
        self._listener = _listener(foxglove)
        try:
            self._server = foxglove.start_server(name="drake-vs", host=host, port=int(port), context=self.context,
                                                 server_listener=self._listener)
        except (RuntimeError, OSError) as ex:
            raise RecordError(f"--foxglove-port {port}: cannot serve on {host}:{port} ({ex}); give a free "
                              "port (--foxglove-port N; 0: any free one)") from None
        self.host = host

    @property
    def port(self) -> int:
        return int(self._server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def wait_for_client(self, seconds: float) -> bool:
        """Wait up to ``seconds`` for a client to subscribe, then until its subscriptions stop
        coming (no new one for _SUBSCRIBE_GRACE s, at most _SUBSCRIBE_MAX s: a loaded machine
        delays them; a test saw a robot run end before a /tf subscription arrived); whether one
        did."""
        if seconds <= 0:
            return self._listener.subscribed.is_set()
        if self._listener.subscribed.wait(seconds):
            start = time.monotonic()
            while (time.monotonic() - self._listener.last < _SUBSCRIBE_GRACE
                   and time.monotonic() - start < _SUBSCRIBE_MAX):
                time.sleep(0.05)
            return True
        return False

    def stop(self) -> None:
        self._server.stop()


@contextlib.contextmanager
def serving(server):
    """``server`` (a :class:`LiveServer`, kept running) or a port (a server started now and
    stopped on leaving), as a :class:`LiveServer`."""
    if isinstance(server, LiveServer):
        yield server
        return
    live = LiveServer(server)
    try:
        yield live
    finally:
        live.stop()


class Publisher:
    """Publishes a run's rows on ``live`` as the simulation advances.

    ``columns``: the logger's row layout (``{"t": slice, name: slice}``); ``to_log(records)``:
    the log.csv columns of logger records (the runner's conversion; an empty record too);
    ``frames_of(root_context)``: the frame recorder's :class:`~drake_vs.systems.frame_recorder.Frames`
    or None; ``error_rows``, ``desired_uv``, ``joint_names``: as for
    :func:`~drake_vs.app.output.mcap_recording.write_mcap`.  Every channel is opened (advertised)
    now, so that a client can subscribe before the run starts."""

    def __init__(self, live: LiveServer, scenario, columns: dict, to_log, *, frames_of=None,
                 error_rows=None, desired_uv=None, joint_names=None):
        self._live, self._scenario, self._to_log, self._frames_of = live, scenario, to_log, frames_of
        self._columns = {k: v for k, v in columns.items() if k != "t"}
        self._m = live.modules[2]
        empty = to_log({"t": np.zeros(0), **{k: np.zeros((0, s.stop - s.start)) for k, s in self._columns.items()}})
        self._layout = mcap.Layout.of(empty, error_rows, desired_uv, joint_names)
        self.channels = mcap.Channels(live.modules, live.context, self._layout)
        self._last_image = -1
        self._t_ns, self._root = 0, None
        topics = ["/camera/calibration", "/tf", "/servo/twist", "/servo/error", "/run/verdict"]
        if frames_of is not None:
            topics.append("/camera/image")
        if self._layout.n and desired_uv is not None:
            topics.append("/camera/annotations")
        if streams.joint_states(empty, joint_names) is not None:
            topics.append("/robot/joint_states")
        for topic in topics:
            self.channels.open(topic)

    def tap(self, system):
        """``system`` as :func:`~drake_vs.diagrams.simulation.simulate` takes it, its logger's
        rows also handed to this publisher."""
        return _Tapped(system, self)

    def publish_row(self, row: np.ndarray, root_context) -> None:
        """Publish the logger's new ``row`` (and the newest camera frame, if new)."""
        records = {"t": np.array([row[0]]), **{k: row[s][None, :] for k, s in self._columns.items()}}
        log = self._to_log(records)
        m, t_ns = self._m, streams.ns(row[0])
        self._t_ns, self._root = t_ns, root_context
        self.channels.log("/camera/calibration", mcap.calibration_message(m, self._scenario.camera, t_ns), t_ns)
        self._publish_frame()
        tf = streams.transforms(self._scenario, log)
        for topic, message in mcap.row_messages(m, self._layout, log, 0, tf,
                                                streams.joint_states(log, self._layout.joint_names)):
            self.channels.log(topic, message, t_ns)

    def _publish_frame(self) -> None:
        """The frame recorder's newest frame, if not yet published, at the servo step that used
        it (the recorder stores a step's frame after the logger's row: it goes out with the next
        row, the last one with the verdict)."""
        frames = None if self._frames_of is None or self._root is None else self._frames_of(self._root)
        if frames is None or not len(frames):
            return
        tc = streams.ns(frames.image_times[-1])
        if tc > self._last_image:
            self._last_image = tc
            image = np.ascontiguousarray(frames.images[-1], dtype=np.uint8)
            self.channels.log("/camera/image", mcap.image_message(self._m, image, tc), streams.ns(frames.times[-1]))

    def finish(self, summary: dict) -> None:
        """Publish the last frame (if new) and the verdict at the last row's time."""
        self._publish_frame()
        self.channels.log("/run/verdict", mcap.verdict_message(self._m, self._scenario, summary, self._t_ns),
                          self._t_ns)


class _Tapped:
    """A diagram wrapper whose ``logger`` also hands each new row to a :class:`Publisher`."""

    def __init__(self, system, publisher: Publisher):
        self._system = system
        self.logger = _TappedLogger(system.logger, publisher)

    def __getattr__(self, name):
        return getattr(self._system, name)


class _TappedLogger:
    """The logger's interface as simulate() uses it; ``set_on_record`` chains the publisher
    after the given callback (whose verdict it returns)."""

    def __init__(self, logger, publisher: Publisher):
        self._logger, self._publisher, self._root = logger, publisher, None

    @property
    def columns(self):
        return self._logger.columns

    def GetMyContextFromRoot(self, root):
        self._root = root
        return self._logger.GetMyContextFromRoot(root)

    def set_on_record(self, context, on_record) -> None:
        if on_record is None:
            self._logger.set_on_record(context, None)
            return
        publish, tapped = self._publisher.publish_row, self

        def both(row):
            verdict = on_record(row)
            publish(row, tapped._root)
            return verdict
        self._logger.set_on_record(context, both)

    def records(self, context):
        return self._logger.records(context)

    def __getattr__(self, name):
        return getattr(self._logger, name)


__all__ = ["DEFAULT_PORT", "LiveServer", "Publisher", "serving"]
