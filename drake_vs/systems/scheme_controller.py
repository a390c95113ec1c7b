"""Servo laws other than point IBVS (PBVS, 2.5D, partitioned), and switching between schemes.

``SchemeController`` has the ports of :class:`IbvsController` (``features``,
``depths``, ``visible``; outputs ``twist`` and ``diagnostics``) plus an optional
abstract input ``X_CO`` (the pose estimate cMo, a RigidTransform) and
``pose_valid`` (1), used by the schemes that need a pose.  It holds one or two
schemes (objects of :mod:`drake_vs.core.schemes`, or :class:`PointIbvsScheme`).  With
two, it switches from ``far`` to ``near`` when the IBVS error norm ||s - s*||
(normalised coordinates) falls below ``switch_below`` and back when it rises
above ``switch_above`` (hysteresis); the state is updated at every sample and
the ``scheme`` entry of the diagnostics says which scheme ran (0 far, 1 near).
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.task import ServoOutput

#: Leading entries of the ``diagnostics`` output, then depth_used (n), then the error (m).
SCHEME_DIAGNOSTIC_NAMES = ("error_norm", "condition_number", "gain", "saturation_scale", "valid",
                           "scheme")


class PointIbvsScheme:
    """Adapter: :class:`PointIbvs` with the scheme interface (no continuity, true/constant depth)."""

    inputs = ("xy", "Z")

    def __init__(self, task: PointIbvs):
        self.task = task

    def compute(self, *, xy=None, Z=None, X_CO=None, t: float = 0.0) -> ServoOutput:
        Z_used = self.task.select_depth(np.asarray(Z, dtype=float))
        return self.task.compute(np.asarray(xy, dtype=float).reshape(-1, 2), Z_used, t=t)


class SchemeController(LeafSystem):
    def __init__(self, far, period: float, *, num_points: int, error_size: int, desired_xy,
                 near=None, switch_below: float | None = None, switch_above: float | None = None,
                 offset: float = 0.0):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        self._schemes = [far] if near is None else [far, near]
        if near is not None:
            if switch_below is None or switch_above is None or not 0 < switch_below < switch_above:
                raise ValueError("switching needs 0 < switch_below < switch_above "
                                 f"(got {switch_below}, {switch_above})")
        self._below, self._above = switch_below, switch_above
        self._n, self._m = int(num_points), int(error_size)
        self._xy_star = np.asarray(desired_xy, dtype=float).reshape(-1, 2)
        n = self._n
        self._features = self.DeclareVectorInputPort("features", 2 * n)
        self._depths = self.DeclareVectorInputPort("depths", n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._X_CO = self.DeclareAbstractInputPort("X_CO", AbstractValue.Make(RigidTransform()))
        self._pose_valid = self.DeclareVectorInputPort("pose_valid", 1)
        self._active = self.DeclareDiscreteState(1)            # index of the scheme in use
        self._servo = self.DeclareCacheEntry(
            "servo", ValueProducer(allocate=AbstractValue.Make(object()).Clone, calc=self._CalcServo),
            {self.all_input_ports_ticket(), self.xd_ticket()})
        ticket = {self._servo.ticket()}
        self.DeclareVectorOutputPort("twist", 6, self._CalcTwist, ticket)
        self.DeclareVectorOutputPort("diagnostics", len(SCHEME_DIAGNOSTIC_NAMES) + n + self._m,
                                     self._CalcDiagnostics, ticket)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._Update)

    def needs_pose(self) -> bool:
        return any("X_CO" in s.inputs for s in self._schemes)

    def diagnostic_names(self) -> list[str]:
        return (list(SCHEME_DIAGNOSTIC_NAMES) + [f"depth_used{i}" for i in range(self._n)]
                + [f"e{i}" for i in range(self._m)])

    def _choose(self, context, ibvs_error: float) -> int:
        active = int(round(context.get_discrete_state(self._active).value()[0]))
        if len(self._schemes) == 1:
            return 0
        if active == 0 and ibvs_error < self._below:
            return 1
        if active == 1 and ibvs_error > self._above:
            return 0
        return active

    def _CalcServo(self, context, value):
        xy = self._features.Eval(context).reshape(-1, 2)
        Z = self._depths.Eval(context)
        seen = bool(self._visible.Eval(context).min() > 0.5 and np.isfinite(xy).all())
        ibvs_error = float(np.linalg.norm(xy - self._xy_star)) if seen else np.inf
        index = self._choose(context, ibvs_error)
        scheme = self._schemes[index]
        X_CO = None
        if "X_CO" in scheme.inputs:
            pose_ok = self._pose_valid.HasValue(context) and self._pose_valid.Eval(context)[0] > 0.5
            X_CO = self._X_CO.Eval(context) if pose_ok else None
        valid = seen and ("X_CO" not in scheme.inputs or X_CO is not None)
        if "Z" in scheme.inputs:
            valid = valid and bool(np.isfinite(Z).all() and Z.min() > 0)
        out = None
        if valid:
            try:
                out = scheme.compute(xy=xy, Z=Z, X_CO=X_CO, t=context.get_time())
            except ValueError:
                out = None          # e.g. a degenerate homography: no command this step
        if out is None:
            out = ServoOutput(twist=np.zeros(6), error=np.full(self._m, np.nan), e1=np.zeros(6),
                              gain=0.0, condition_number=np.nan)
            valid = False
        value.set_value((out, Z, valid, index))

    def _CalcTwist(self, context, output):
        output.SetFromVector(self._servo.Eval(context)[0].twist)

    def _CalcDiagnostics(self, context, output):
        out, Z, valid, index = self._servo.Eval(context)
        e = np.full(self._m, np.nan)
        e[:min(self._m, out.error.size)] = out.error[:self._m]
        head = [float(np.linalg.norm(out.error)) if valid else np.nan, out.condition_number, out.gain,
                out.saturation_scale, 1.0 if valid else 0.0, float(index)]
        output.SetFromVector(np.concatenate([head, Z, e]))

    def _Update(self, context, discrete_state):
        _, _, _, index = self._servo.Eval(context)
        discrete_state.set_value(self._active, [float(index)])
