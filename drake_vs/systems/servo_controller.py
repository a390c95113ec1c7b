"""The servo-law system: one or two tasks of the one law, sampled every ``period`` seconds."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_vs.core.task import ServoOutput, Task

#: Leading entries of the ``diagnostics`` record, then depth_used (n), then the error (m).
DIAGNOSTIC_NAMES = ("error_norm", "condition_number", "gain", "saturation_scale", "valid", "scheme",
                    "rank")


class ServoController(LeafSystem):
    """Runs a :class:`drake_vs.core.task.Task` (point IBVS, PBVS, 2.5D, partitioned, features,
    photometric, or a stateful one: Broyden), or switches between two, at
    t_k = offset + k * period.

    .. code-block:: yaml

        name: servo
        input_ports:
        - features      # 2n normalised image coordinates (x1, y1, ...), NaN when unseen
        - depths        # n, m: the depths the point rows use (measured, constant or estimated)
        - visible       # n, 1.0 / 0.0
        - X_CO          # abstract RigidTransform, the pose estimate cMo (tasks that need it)
        - pose_valid    # 1, 1.0 when X_CO is usable (unconnected: no pose)
        - error_rate    # 2n, feed-forward de/dt from target motion (unconnected: zero)
        - task_features # m, the measured features of a measured FeatureTask (NaN: unseen)
        - joint_state   # 2 nq (only for a task whose inputs name it: the QP law on a robot),
                        #   the arm's (q, qdot) at the image's capture time
        - measurements  # abstract (only for a task whose inputs or optional_inputs name it): per
                        #   feature what the detector measured beyond its value, or None
        - image         # abstract numpy float32 (H, W), grey levels (a photometric task)
        - depth_image   # abstract numpy float32 (H, W), m (photometric: per-pixel depth, and the panel's coverage)
        - position      # (a task naming it) command_size, the measured input position
                        #   (unconnected: the task integrates its commands)
        output_ports:
        - twist         # 6, camera twist in the camera frame, m/s and rad/s (a task's
                        #   command_size: with joint_space, joint velocities, rad/s)
        - valid         # 1, 1.0 when the law had every input it needs
        - error_norm    # 1, ||s - s*|| in the task's units (NaN when it cannot be evaluated)
        - diagnostics   # the record of diagnostic_names()

    The output at t_k is computed from that sample's inputs (no added delay).  When a
    feature is unseen, a depth unusable, the pose missing or the task cannot be
    evaluated, the twist is zero and ``valid`` is 0.  A task whose ``inputs`` hold "s"
    (a measured :class:`~drake_vs.core.feature_task.FeatureTask`) takes its features from
    ``task_features`` (its first ``task.size`` entries; the port has ``error_size``
    entries); a NaN entry, or the port unconnected, is an invalid sample like an unseen
    point.  A task whose ``inputs`` hold "image" (photometric) reads the ``image`` port
    (and ``depth_image``: required when the task's ``inputs`` name it, else passed when
    connected, for its ``optional_inputs``); such a task has no points (``desired_xy``
    empty), and the ``diagnostics`` record ends with the entries its
    ``extra_diagnostics`` names.  With two tasks (``far``, ``near``)
    it switches to near when the point error ||xy - xy*|| (normalised) falls below
    ``switch_below`` and back above ``switch_above`` (hysteresis); ``scheme`` in the
    record says which ran (0 far, 1 near).

    State: the first valid sample time and L^+e there (the law's continuity term), and
    the active task; for a stateful task (one with ``initial_state()``, run alone) only
    that task's state, advanced by its ``step`` at each sample (valid when every point is
    seen; ``depth_used`` NaN unless its ``inputs`` name "Z").

    These ports (with ``diagnostic_names()``, which holds ``error_norm``) are the contract
    a replacement law honours: ``drake-vs run --controller`` / ``run(controller=...)``
    check it (``drake_vs.app.custom_controller``, docs/extending.md).
    """

    def __init__(self, tasks: Sequence[Task], period: float, *, desired_xy, error_size: int,
                 switch_below: float | None = None, switch_above: float | None = None,
                 offset: float = 0.0):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        if not offset >= 0:
            raise ValueError(f"offset must be >= 0, got {offset}")
        self._tasks = list(tasks)
        if len(self._tasks) not in (1, 2):
            raise ValueError(f"a servo controller runs one task or switches between two, got {len(tasks)}")
        if len(self._tasks) == 2 and not (switch_below is not None and switch_above is not None
                                          and 0 < switch_below < switch_above):
            raise ValueError("switching needs 0 < switch_below < switch_above "
                             f"(got {switch_below}, {switch_above})")
        self._below, self._above = switch_below, switch_above
        self._xy_star = np.asarray(desired_xy, dtype=float).reshape(-1, 2)
        n = self._n = self._xy_star.shape[0]
        self._m = int(error_size)
        self._uses_pose = [("X_CO" in t.inputs) for t in self._tasks]
        self._uses_depth = [("Z" in t.inputs) for t in self._tasks]
        self._uses_s = [("s" in t.inputs) for t in self._tasks]
        self._uses_image = [("image" in t.inputs) for t in self._tasks]
        self._uses_depth_image = [("depth_image" in t.inputs) for t in self._tasks]
        self._reads_depth_image = [("depth_image" in t.inputs + t.optional_inputs)
                                   for t in self._tasks]
        first = self._tasks[0]
        self._extra = tuple(first.extra_diagnostics)
        stateful = first.initial_state is not None
        if stateful and len(self._tasks) != 1:
            raise ValueError("a stateful task runs alone (not within switching)")
        if stateful and first.period != float(period):
            raise ValueError(f"the task samples every {first.period} s, the controller every {period} s")
        self._joint_space = bool(first.joint_space)
        command_size = int(first.command_size)
        self._features = self.DeclareVectorInputPort("features", 2 * n)
        self._depths = self.DeclareVectorInputPort("depths", n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._X_CO = self.DeclareAbstractInputPort("X_CO", AbstractValue.Make(RigidTransform()))
        self._pose_valid = self.DeclareVectorInputPort("pose_valid", 1)
        self._error_rate = self.DeclareVectorInputPort("error_rate", 2 * n)
        self._task_features = self.DeclareVectorInputPort("task_features", self._m)
        self._image = self.DeclareAbstractInputPort("image", AbstractValue.Make(np.zeros((0, 0), np.float32)))
        self._depth_image = self.DeclareAbstractInputPort("depth_image",
                                                          AbstractValue.Make(np.zeros((0, 0), np.float32)))
        self._position = (self.DeclareVectorInputPort("position", command_size)
                          if "position" in first.optional_inputs else None)
        joints = [t for t in self._tasks if "joint_state" in t.inputs]
        self._joint_state = (self.DeclareVectorInputPort("joint_state", 2 * joints[0].num_joints)
                             if joints else None)
        self._uses_joint_state = [("joint_state" in t.inputs) for t in self._tasks]
        self._reads_measurements = [("measurements" in t.inputs + t.optional_inputs) for t in self._tasks]
        self._needs_measurements = [("measurements" in t.inputs) for t in self._tasks]
        self._measurements = (self.DeclareAbstractInputPort("measurements", AbstractValue.Make(()))
                              if any(self._reads_measurements) else None)
        if stateful:
            self._task_state = self.DeclareDiscreteState(first.initial_state())
            self._no_depth = np.full(n, np.nan)
            calc, update = self._CalcTaskStep, self._UpdateTaskState
        else:
            self._start = self.DeclareDiscreteState(8)           # [started, t0, e1_initial(6)]
            self._active = self.DeclareDiscreteState(1)          # index of the task in use
            calc, update = self._CalcServo, self._Update
        self._servo = self.DeclareCacheEntry(
            "servo", ValueProducer(allocate=AbstractValue.Make(object()).Clone, calc=calc),
            {self.all_input_ports_ticket(), self.xd_ticket()})
        ticket = {self._servo.ticket()}
        self.DeclareVectorOutputPort("twist", command_size, self._CalcTwist, ticket)
        self.DeclareVectorOutputPort("valid", 1, self._CalcValid, ticket)
        self.DeclareVectorOutputPort("error_norm", 1, self._CalcErrorNorm, ticket)
        self.DeclareVectorOutputPort("diagnostics", len(DIAGNOSTIC_NAMES) + n + self._m + len(self._extra),
                                     self._CalcDiagnostics, ticket)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), float(offset), update)

    @property
    def tasks(self) -> list[Task]:
        return list(self._tasks)

    def needs_pose(self) -> bool:
        return any(self._uses_pose)

    @property
    def joint_space(self) -> bool:
        """Whether the command is joint velocities (the task's ``joint_space``; read by the
        eye-in-hand diagram, which then feeds ``position`` the joints at capture time)."""
        return self._joint_space

    def diagnostic_names(self) -> list[str]:
        return (list(DIAGNOSTIC_NAMES) + [f"depth_used{i}" for i in range(self._n)]
                + [f"e{i}" for i in range(self._m)] + list(self._extra))

    # --- calculations -----------------------------------------------------
    def _choose(self, context, seen: bool, xy: np.ndarray) -> int:
        if len(self._tasks) == 1:
            return 0
        active = int(context.get_discrete_state(self._active).get_value()[0])
        error = float(np.linalg.norm(xy - self._xy_star)) if seen else np.inf
        if active == 0 and error < self._below:
            return 1
        if active == 1 and error > self._above:
            return 0
        return active

    def _CalcServo(self, context, value):
        if self._n:
            features = self._features.Eval(context)
            xy = features.reshape(-1, 2)
            Z = self._depths.Eval(context)
            seen = points_seen(features, self._visible.Eval(context))
        else:                       # a task without points (photometric)
            xy, Z, seen = np.zeros((0, 2)), np.zeros(0), True
        index = self._choose(context, seen, xy)
        task = self._tasks[index]
        X_CO = None
        valid = seen
        if self._uses_pose[index]:
            pose_ok = self._pose_valid.HasValue(context) and self._pose_valid.Eval(context)[0] > 0.5
            X_CO = self._X_CO.Eval(context) if pose_ok else None
            valid = valid and X_CO is not None
        if self._uses_depth[index]:
            valid = valid and depths_usable(Z)
        s = None
        if self._uses_s[index]:
            if self._task_features.HasValue(context):
                s = self._task_features.Eval(context)[:task.size]
                valid = valid and bool(np.isfinite(s).all())
            else:
                valid = False
        measured = {} if s is None else {"s": s}
        if self._uses_joint_state[index]:
            if self._joint_state.HasValue(context):
                measured["joint_state"] = self._joint_state.Eval(context)
            else:
                valid = False
        if self._reads_measurements[index]:
            if self._measurements.HasValue(context):
                measured["measurements"] = self._measurements.Eval(context)
            elif self._needs_measurements[index]:
                valid = False
        if self._uses_image[index]:
            ports = [("image", self._image, True)] + (
                [("depth_image", self._depth_image, self._uses_depth_image[index])]
                if self._reads_depth_image[index] else [])
            for name, port, required in ports:
                if port.HasValue(context):
                    measured[name] = port.Eval(context)
                    valid = valid and measured[name].size > 0
                elif required:
                    valid = False
        out = None
        details = None
        if valid:
            de_dt = self._error_rate.Eval(context) if self._error_rate.HasValue(context) else None
            out, details = evaluate_task(task, xy, Z, X_CO, context.get_time(),
                                         context.get_discrete_state(self._start).get_value(), de_dt, measured)
        if out is None:
            valid = False
            out = invalid_output(task, xy, self._n, self._m,
                                 self._uses_depth[index] and not self._uses_pose[index], details)
        value.set_value((out, Z, valid, index, None))

    def _CalcTaskStep(self, context, value):
        # a stateful task: its step from the state, whether or not the sample is valid
        task = self._tasks[0]
        features = self._features.Eval(context)
        seen = points_seen(features, self._visible.Eval(context))
        Z = self._depths.Eval(context) if self._depths.HasValue(context) else None
        position = None
        if self._position is not None and self._position.HasValue(context):
            position = self._position.Eval(context)
        out, state = task.step(context.get_discrete_state(self._task_state).get_value(),
                               features.reshape(-1, 2), Z, valid=seen, position=position)
        value.set_value((out, Z if self._uses_depth[0] else self._no_depth, seen, 0, state))

    def _CalcTwist(self, context, output):
        output.SetFromVector(self._servo.Eval(context)[0].twist)

    def _CalcValid(self, context, output):
        output.SetFromVector([1.0 if self._servo.Eval(context)[2] else 0.0])

    def _CalcErrorNorm(self, context, output):
        output.SetFromVector([_norm(self._servo.Eval(context)[0].error)])

    def _CalcDiagnostics(self, context, output):
        out, Z, valid, index, _ = self._servo.Eval(context)
        record = np.empty(len(DIAGNOSTIC_NAMES) + self._n + self._m + len(self._extra))
        fill_diagnostics(record, out, Z, valid, index, self._n, self._m, self._extra)
        output.SetFromVector(record)

    def _Update(self, context, discrete_state):
        # discrete_state arrives holding the current state: write only what changes
        out, _, valid, index, _ = self._servo.Eval(context)
        if valid and context.get_discrete_state(self._start).get_value()[0] < 0.5:
            discrete_state.set_value(self._start, started_state(out, context.get_time()))
        if len(self._tasks) > 1:
            discrete_state.set_value(self._active, [float(index)])

    def _UpdateTaskState(self, context, discrete_state):
        discrete_state.set_value(self._task_state, self._servo.Eval(context)[4])


# --- one sample of a stateless task (ServoController and the fused free-flying loop,
# drake_vs.systems.free_flying_loop, call these same functions) ---------------------------

def points_seen(features: np.ndarray, visible: np.ndarray) -> bool:
    """Every point seen: visible.min() > 0.5 and np.isfinite(features).all(), in Python floats
    (the same comparisons: a NaN compares False either way)."""
    return all(v > 0.5 for v in visible.tolist()) and all(map(math.isfinite, features.tolist()))


def depths_usable(Z: np.ndarray) -> bool:
    """np.isfinite(Z).all() and Z.min() > 0, in Python floats."""
    return all(math.isfinite(z) and z > 0 for z in Z.tolist())


def evaluate_task(task: Task, xy, Z, X_CO, t: float, start: np.ndarray, de_dt, measured: dict):
    """(the task's :class:`ServoOutput` at time ``t`` (s), None) for a valid sample, or (None,
    what an InvalidMeasurement measured) when the task refuses it (a ValueError, e.g. a
    degenerate homography: no command this step).  ``start``: the controller's
    [started, t0, e1_initial(6)] state (the law's continuity term)."""
    try:
        return task.compute(xy, Z, X_CO, t=t, t0=start[1], e1_initial=start[2:8] if start[0] > 0.5 else None,
                            de_dt=de_dt, **measured), None
    except ValueError as ex:
        return None, getattr(ex, "details", None)


def invalid_output(task: Task, xy, n: int, m: int, point_error: bool, details) -> ServoOutput:
    """The output of an invalid sample: zero twist, NaN error (m) -- but the point error of a
    point task that reads depths and no pose (``point_error``), from the features it has."""
    error = np.full(m, np.nan)
    if point_error and hasattr(task, "features"):
        error[:2 * n] = task.features(xy) - task.s_star[:2 * n]
    return ServoOutput(twist=np.zeros(6), error=error, e1=np.zeros(6), gain=0.0,
                       condition_number=np.nan, details=details)


def fill_diagnostics(record: np.ndarray, out: ServoOutput, Z, valid: bool, index: int, n: int, m: int,
                     extra: tuple[str, ...]) -> None:
    """Write the ``diagnostics`` record (:meth:`ServoController.diagnostic_names`: 7 leading
    entries, depth_used (n, m), the error (m, NaN past the task's), ``extra``) into ``record``."""
    k = len(DIAGNOSTIC_NAMES)
    rank = out.details.get("rank", math.nan) if out.details else math.nan
    # an invalid sample of a task without a point error (photometric: m = 0) has no error norm,
    # not a norm of 0 (which read as "at the goal" beside the image error)
    norm = _norm(out.error) if valid or out.error.size else math.nan
    record[:k] = (norm, out.condition_number, out.gain, out.saturation_scale,
                  1.0 if valid else 0.0, float(index), rank)
    record[k:k + n] = Z
    size = min(m, out.error.size)
    record[k + n:k + n + size] = out.error[:m]
    record[k + n + size:k + n + m] = np.nan
    for i, name in enumerate(extra):
        record[k + n + m + i] = out.details.get(name, math.nan) if out.details else math.nan


def started_state(out: ServoOutput, t: float) -> np.ndarray:
    """The [started, t0, e1_initial(6)] state after the first valid sample, at ``t`` s."""
    return np.concatenate([[1.0, t], out.e1])


def _norm(x: np.ndarray) -> float:
    """float(np.linalg.norm(x)) of a real vector (the same sqrt(x . x))."""
    return math.sqrt(x.dot(x))
