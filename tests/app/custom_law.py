"""A user's own servo law, as docs/extending.md's "Your own law" shows: IBVS with the
interaction matrix at the goal (L* from the desired points at the desired depth), written
from scratch as a LeafSystem with the servo's port contract (drake_vs.app.custom_controller).
Used by tests/app/test_custom_controller.py."""
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_vs.core.features.point import point_interaction_matrix

GAIN = 0.8      # 1/s


class GoalJacobianIbvs(LeafSystem):
    def __init__(self, desired_xy, desired_depths, needs_pose=False):
        super().__init__()
        self._xy_star = np.asarray(desired_xy, dtype=float).reshape(-1)
        n = self._xy_star.size // 2
        L = point_interaction_matrix(self._xy_star.reshape(-1, 2), np.asarray(desired_depths))
        self._L_pinv = np.linalg.pinv(L)
        self.DeclareVectorInputPort("features", 2 * n)
        self.DeclareVectorInputPort("depths", n)
        self.DeclareVectorInputPort("visible", n)
        if needs_pose:
            self.DeclareAbstractInputPort("X_CO", AbstractValue.Make(RigidTransform()))
            self.DeclareVectorInputPort("pose_valid", 1)
        self.DeclareVectorOutputPort("twist", 6, self._CalcTwist)
        self.DeclareVectorOutputPort("valid", 1, self._CalcValid)
        self.DeclareVectorOutputPort("diagnostics", 1, self._CalcDiagnostics)

    def diagnostic_names(self):
        return ["error_norm"]

    def _error(self, context):
        e = self.get_input_port(0).Eval(context) - self._xy_star
        return e if np.all(np.isfinite(e)) else None

    def _CalcTwist(self, context, output):
        e = self._error(context)
        output.SetFromVector(np.zeros(6) if e is None else -GAIN * self._L_pinv @ e)

    def _CalcValid(self, context, output):
        output.SetFromVector([0.0 if self._error(context) is None else 1.0])

    def _CalcDiagnostics(self, context, output):
        e = self._error(context)
        output.SetFromVector([np.nan if e is None else float(np.linalg.norm(e))])


def make_law(request):
    """The factory: ``drake-vs run SCENARIO --controller tests/app/custom_law.py:make_law``."""
    depths = request.spec.depth_values
    if depths is None:                       # measured depth: the goal's from the scenario
        from drake_vs.app import builders
        depths = builders.desired_features(request.scenario)[1]
    return GoalJacobianIbvs(request.spec.desired_xy, depths)


def make_nothing(request):
    """A broken factory (for the tests): not a system."""
    return 42


def make_twistless(request):
    """A broken factory (for the tests): a system without the twist output."""
    return LeafSystem()
