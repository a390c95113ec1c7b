"""The arm side of the eye-in-hand loop: command safety, hand-eye transform,
joint-velocity resolution through the robot Jacobian, and the joint-velocity
integrator that feeds the joint controller.

Only the integrator runs at the joint loop's rate (1 kHz), built of Drake's C++ primitives
(:class:`JointVelocityIntegrator`); the Python systems here recompute only when the servo's
command or their sampled inputs change."""
from __future__ import annotations

import math

import cv2
import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (DifferentialInverseKinematicsParameters,
                                                  DifferentialInverseKinematicsStatus,
                                                  DoDifferentialInverseKinematics)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (Adder, Demultiplexer, Gain, LinearSystem, MatrixGain, Multiplexer,
                                        Saturation)

from drake_vs.core.hand_eye import camera_to_flange_twist


class CommandTimeout(LeafSystem):
    """Sample-and-hold of the servo command, with a safety timeout.

    Inputs ``twist`` (6), ``valid`` (1: the servo had every feature) and
    ``capture_time`` (1: capture time of the image the command came from, s).
    Sampled every ``period`` from ``offset`` on (the servo's sample times: the
    servo law's output is taken ``processing_delay`` after each frame).  A sample
    is *fresh* when it is valid and comes from an image newer than the last fresh
    one; the layer keeps the newest fresh command.  Output ``twist``: that
    command, held for ``hold`` seconds after it arrived, then ramped linearly to
    zero at ``timeout`` seconds; zero before any fresh command.  Output ``command`` (size):
    the same ramp sampled once per servo period, so that it changes only at the servo's
    samples (what the arm follows: nothing downstream needs to run at the joint loop's
    rate): from the sample at t_k on, the command times the ramp at t_k + period / 2, the
    interval's midpoint, so that where the ramp is linear over the interval the staircase
    moves the arm as far as the ramp would.  Output ``age``
    (1): seconds since the last fresh command (inf before the first);
    ``command_capture_time`` (1): capture time of the image that command came from
    (-inf before the first), the time stamp carried down the loop.  ``size``: the
    command's length (6, a twist; or a joint-velocity command, e.g. the uncalibrated law's).
    """

    def __init__(self, *, timeout: float, hold: float, period: float, offset: float = 0.0,
                 size: int = 6):
        super().__init__()
        if not (timeout > 0 and 0 <= hold < timeout):
            raise ValueError(f"need 0 <= hold < timeout, got hold={hold}, timeout={timeout}")
        if not (period > 0 and offset >= 0):
            raise ValueError(f"need period > 0 and offset >= 0, got {period}, {offset}")
        self._timeout, self._hold = float(timeout), float(hold)
        self._twist = self.DeclareVectorInputPort("twist", size)
        self._valid = self.DeclareVectorInputPort("valid", 1)
        self._capture = self.DeclareVectorInputPort("capture_time", 1)
        self._size, self._half_period = size, 0.5 * float(period)
        # [twist (size), arrival time, capture time, time of the last sample]
        self._state = self.DeclareDiscreteState(np.concatenate([np.zeros(size), [-math.inf] * 3]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._Update)
        self.DeclareVectorOutputPort("twist", size, self._CalcTwist,
                                     {self.time_ticket(), self.xd_ticket()})
        self.DeclareVectorOutputPort("age", 1, self._CalcAge, {self.time_ticket(), self.xd_ticket()})
        self.DeclareVectorOutputPort("command_capture_time", 1, self._CalcCapture, {self.xd_ticket()})
        self.DeclareVectorOutputPort("command", size, self._CalcCommand, {self.xd_ticket()})

    def _CalcCommand(self, context, output):
        x = context.get_discrete_state(self._state).value()
        n = self._size
        scale = self.scale(x[n + 2] + self._half_period - x[n]) if math.isfinite(x[n + 2]) else 0.0
        output.SetFromVector(x[:n] * scale)

    def _CalcCapture(self, context, output):
        output.SetFromVector([context.get_discrete_state(self._state).value()[self._size + 1]])

    def scale(self, age: float) -> float:
        """The timeout's factor on a command ``age`` s old: 1 up to ``hold``, then linear
        down to 0 at ``timeout``."""
        if age <= self._hold:
            return 1.0
        return max(0.0, 1.0 - (age - self._hold) / (self._timeout - self._hold))

    def _Update(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value().copy()
        n, t = self._size, context.get_time()
        capture = float(self._capture.Eval(context)[0])
        if self._valid.Eval(context)[0] > 0.5 and math.isfinite(capture) and capture > x[n + 1]:
            x[:n], x[n], x[n + 1] = self._twist.Eval(context), t, capture
        x[n + 2] = t
        discrete_state.set_value(self._state, x)

    def _CalcTwist(self, context, output):
        x = context.get_discrete_state(self._state).value()
        output.SetFromVector(x[:self._size] * self.scale(context.get_time() - x[self._size]))

    def _CalcAge(self, context, output):
        x = context.get_discrete_state(self._state).value()
        output.SetFromVector([context.get_time() - x[self._size]])


class HandEyeTransform(Diagram):
    """Camera twist (6, camera frame C) -> flange twist (6, flange frame E) through the
    *estimated* hand-eye pose X_EC (which may differ from the true mount): the adjoint of
    X_EC as a Drake ``MatrixGain``.  Ports ``camera_twist`` -> ``flange_twist``."""

    def __init__(self, X_EC_estimated: RigidTransform):
        super().__init__()
        self._X_EC = RigidTransform(X_EC_estimated)
        # the map is linear: its 6x6 matrix (the adjoint of X_EC), column by column
        self._Ad = np.column_stack([camera_to_flange_twist(self._X_EC, e) for e in np.eye(6)])
        builder = DiagramBuilder()
        gain = builder.AddNamedSystem("adjoint", MatrixGain(self._Ad))
        builder.ExportInput(gain.get_input_port(), "camera_twist")
        builder.ExportOutput(gain.get_output_port(), "flange_twist")
        builder.BuildInto(self)

    @property
    def matrix(self) -> np.ndarray:
        """The 6 x 6 map from the camera twist to the flange twist."""
        return self._Ad.copy()


class JointVelocityResolver(LeafSystem):
    """Flange twist -> joint velocities through the robot Jacobian.

    Inputs ``flange_twist`` (6: (v, w) of the flange frame E, expressed in E) and
    ``state`` (q, v of the arm).  Output ``qdot`` (nq, rad/s).

    ``method="dls"``: qdot = J^+_dls V_E + N k_c (q_nominal - q), with
    J^+_dls = J^T (J J^T + mu^2 I)^-1 (``damping`` mu) and J = Drake's
    ``CalcJacobianSpatialVelocity`` of E (rows (w, v), expressed in E).  The second
    term is a joint-centering task in the null space of J: N = I - J^+ J, with J^+
    the exact pseudo-inverse, is the projector onto the joint motions that leave
    the flange still, computed from the SVD of J as V_0 V_0^T over the right
    singular vectors V_0 of singular values <= ``rcond`` sigma_max (and the
    nv - 6 beyond the rows).  ``centering_gain`` k_c (1/s, default 1; 0: off)
    pulls q towards ``nominal_q`` (default: mid-range of the plant's position
    limits, 0 where a limit is infinite) at that rate along the null space,
    without changing the flange twist J qdot.  For a 6-joint arm with full-rank J
    the null space is empty and the term is exactly zero, so it is only evaluated
    for a redundant arm (nv > 6; e.g. 7 joints, where it keeps the joints away from
    their limits); a 6-joint arm resolves by plain DLS, as before.  With a zero
    twist command the output is zero: no self-motion while the servo is idle.
    ``method="diffik"``: Drake's ``DoDifferentialInverseKinematics`` with joint
    position, velocity and acceleration limits over ``time_step`` (no centering).
    """

    def __init__(self, plant: MultibodyPlant, frame_E_name: str, *, method: str = "dls",
                 damping: float = 0.01, time_step: float = 0.001,
                 acceleration_limit: float | None = None, centering_gain: float = 1.0,
                 nominal_q=None, rcond: float = 1e-9):
        super().__init__()
        if method not in ("dls", "diffik"):
            raise ValueError(f"joint resolution method must be 'dls' or 'diffik', got '{method}'")
        if not damping >= 0:
            raise ValueError(f"damping must be >= 0, got {damping}")
        if not centering_gain >= 0:
            raise ValueError(f"centering_gain must be >= 0, got {centering_gain}")
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._E = plant.GetFrameByName(frame_E_name)
        self._method = method
        self._damping_I = damping * damping * np.eye(6)
        n = plant.num_positions()
        self._n = n
        self._zero3 = np.zeros(3)
        self._zero_n = np.zeros(n)
        self._k_c, self._rcond = float(centering_gain), float(rcond)
        if nominal_q is None:
            lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
            ok = np.isfinite(lo) & np.isfinite(hi)
            nominal_q = np.where(ok, 0.5 * (np.where(ok, lo, 0.0) + np.where(ok, hi, 0.0)), 0.0)
        self._q_nominal = np.asarray(nominal_q, dtype=float).reshape(n)
        # with nv <= 6 and full-rank J the term is exactly zero: skip its SVD (12 us a step)
        self._redundant = self._k_c > 0 and plant.num_velocities() > 6
        self._twist = self.DeclareVectorInputPort("flange_twist", 6)
        self._state = self.DeclareVectorInputPort("state", plant.num_positions() + plant.num_velocities())
        # recomputed only when an input changes (not at every tick of the joint loop)
        self.DeclareVectorOutputPort("qdot", n, self._Calc, {
            self.input_port_ticket(self._twist.get_index()), self.input_port_ticket(self._state.get_index())})
        if method == "diffik":
            p = DifferentialInverseKinematicsParameters(n, plant.num_velocities())
            p.set_time_step(time_step)
            p.set_joint_position_limits((plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()))
            p.set_joint_velocity_limits((plant.GetVelocityLowerLimits(), plant.GetVelocityUpperLimits()))
            if acceleration_limit is not None:
                a = np.full(n, float(acceleration_limit))
                p.set_joint_acceleration_limits((-a, a))
            self._params = p

    def jacobian(self, q, expressed_in=None) -> np.ndarray:
        """6 x nv Jacobian of E's spatial velocity in the world, rows (w, v), expressed in
        the world (default) or in ``expressed_in``."""
        self._plant.SetPositions(self._plant_context, q)
        return self._plant.CalcJacobianSpatialVelocity(
            self._plant_context, JacobianWrtVariable.kV, self._E, self._zero3,
            self._plant.world_frame(), expressed_in or self._plant.world_frame())

    def flange_jacobian(self, q) -> np.ndarray:
        """6 x nv Jacobian of the flange E's spatial velocity, rows (w, v), expressed in E."""
        return self.jacobian(np.asarray(q, dtype=float), self._E)

    def resolution_matrix(self, q) -> np.ndarray:
        """R (nq, 6): qdot = R V for a flange twist V = (v, w) in E at ``q``, the DLS map this
        resolver applies (``method="dls"``; without the null-space centering term, zero for
        a 6-joint arm)."""
        if self._method != "dls":
            raise ValueError("the resolution matrix is the DLS resolver's (resolution: diffik has its own limits)")
        J = self.jacobian(np.asarray(q, dtype=float), self._E)            # rows (w, v), in E
        R = J.T @ np.linalg.solve(J @ J.T + self._damping_I, np.eye(6))    # for (w, v)
        return np.hstack([R[:, 3:], R[:, :3]])                              # for (v, w)

    def centering(self, q) -> np.ndarray:
        """The null-space centering term this resolver adds to R V while a twist is commanded
        (zero for a 6-joint arm): qdot = R V + centering(q)."""
        if not self._redundant:
            return np.zeros(self._n)
        q = np.asarray(q, dtype=float)
        J = self.jacobian(q, self._E)
        return self.null_space_projector(J) @ (self._k_c * (self._q_nominal - q))

    @property
    def nominal_q(self) -> np.ndarray:
        return self._q_nominal.copy()

    def null_space_projector(self, J) -> np.ndarray:
        """N = I - J^+ J (nv x nv) from the SVD of J: zero for a full-rank square J."""
        nv = J.shape[1]
        _, sigma, Vt = np.linalg.svd(J)
        rank = int(np.sum(sigma > self._rcond * sigma[0])) if sigma.size and sigma[0] > 0 else 0
        V0 = Vt[rank:]
        return V0.T @ V0 if V0.shape[0] else np.zeros((nv, nv))

    def _Calc(self, context, output):
        twist_E = self._twist.Eval(context)
        if not twist_E.any():
            output.SetFromVector(self._zero_n)
            return
        x = self._state.Eval(context)
        q = x[:self._n]
        V_E = np.concatenate([twist_E[3:], twist_E[:3]])     # (w, v), expressed in E
        if self._method == "dls":
            J = self.jacobian(q, self._E)                     # expressed in E as well
            _, y = cv2.solve(J @ J.T + self._damping_I, V_E.reshape(6, 1), flags=cv2.DECOMP_CHOLESKY)
            qdot = J.T @ y.ravel()
            if self._redundant:
                qdot = qdot + self.null_space_projector(J) @ (self._k_c * (self._q_nominal - q))
        else:
            self._plant.SetPositionsAndVelocities(self._plant_context, x)
            R_WE = self._E.CalcPoseInWorld(self._plant_context).rotation().matrix()
            V_WE = np.concatenate([R_WE @ V_E[:3], R_WE @ V_E[3:]])
            res = DoDifferentialInverseKinematics(
                self._plant, self._plant_context, V_WE, self._E, self._params)   # V_WE = (w, v)
            ok = res.status == DifferentialInverseKinematicsStatus.kSolutionFound
            qdot = np.asarray(res.joint_velocities).reshape(-1) if ok else np.zeros(self._n)
        output.SetFromVector(qdot)


class JointVelocityIntegrator(Diagram):
    """Integrates a joint-velocity command into the desired state of the joint controller,
    built of Drake's C++ primitives (no Python runs at its rate).

    Input ``qdot`` (n, rad/s).  Each ``period`` (1 ms): qdot is clipped to the velocity
    limits, then (with ``acceleration_limit``, rad/s^2) to within acceleration_limit * period
    of the previous desired velocity, zeroed where it would push a joint past its position
    limits (shrunk by ``margin`` rad), and q_d += qdot * period.  Output
    ``desired_state`` = (q_d, qdot) (2n), so the joint controller tracks a trajectory that
    never leaves the limits; it starts at rest at ``q0`` (:meth:`set_initial` moves it).
    """

    def __init__(self, q0, lower, upper, velocity_limit, *, period: float = 0.001, margin: float = 1e-3,
                 acceleration_limit=None):
        super().__init__()
        q0 = np.asarray(q0, dtype=float)
        n = self._n = q0.size
        lo = np.asarray(lower, dtype=float) + margin
        hi = np.asarray(upper, dtype=float) - margin
        if np.any(q0 < lo) or np.any(q0 > hi):
            raise ValueError("initial joint configuration is outside the joint limits")
        vmax = np.broadcast_to(np.asarray(velocity_limit, dtype=float), (n,))
        T = float(period)
        b = DiagramBuilder()

        def add(name, system, *inputs):
            system = b.AddNamedSystem(name, system)
            for i, port in enumerate(inputs):
                b.Connect(port, system.get_input_port(i))
            return system.get_output_port()

        # the state (q_d, qdot_d): a discrete x+ = u, y = x that starts at (q0, 0)
        state = b.AddNamedSystem("state", LinearSystem(
            np.zeros((2 * n, 2 * n)), np.eye(2 * n), np.eye(2 * n), np.zeros((2 * n, 2 * n)), T))
        state.configure_default_state(np.concatenate([q0, np.zeros(n)]))
        self._state = state
        split = b.AddNamedSystem("split", Demultiplexer([n, n]))
        b.Connect(state.get_output_port(), split.get_input_port())
        q, previous = split.get_output_port(0), split.get_output_port(1)
        velocity = b.AddNamedSystem("velocity_limit", Saturation(-vmax, vmax))
        qdot = velocity.get_output_port()
        if acceleration_limit is not None:       # previous + (qdot - previous) clipped to +-dv
            dv = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (n,)) * T
            change = add("change", Adder(2, n), qdot, add("minus_previous", Gain(-1.0, n), previous))
            qdot = add("rate_limited", Adder(2, n), previous,
                       add("acceleration_limit", Saturation(-dv, dv), change))
        q_next = add("position_limit", Saturation(lo, hi),
                     add("q_plus_step", Adder(2, n), q, add("step", Gain(T, n), qdot)))
        # the velocity actually commanded: zero past a limit
        moved = add("moved", Adder(2, n), q_next, add("minus_q", Gain(-1.0, n), q))
        add_mux = add("next_state", Multiplexer([n, n]), q_next, add("per_second", Gain(1.0 / T, n), moved))
        b.Connect(add_mux, state.get_input_port())
        b.ExportInput(velocity.get_input_port(), "qdot")
        b.ExportOutput(state.get_output_port(), "desired_state")
        b.BuildInto(self)

    def set_initial(self, context, q0) -> None:
        """Start this system (its ``context``) at rest at ``q0``."""
        self.GetMutableSubsystemContext(self._state, context).SetDiscreteState(
            np.concatenate([np.asarray(q0, dtype=float), np.zeros(self._n)]))
