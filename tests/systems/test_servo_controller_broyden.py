"""ServoController running the stateful Broyden task: its ports (the command sized by the task,
the ``position`` input), the record (depth_used NaN, the error in pixels, the Broyden
entries), one sample and one Broyden update through the periodic update checked against the
formulas by hand, the integrated input when ``position`` is unconnected, an unseen sample,
and the refusals."""
import numpy as np
import pytest

from drake_vs.core.broyden import BROYDEN_DIAGNOSTICS, BroydenConfig, BroydenTask
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.gain import ConstantGain
from drake_vs.core.ibvs import PointIbvs
from drake_vs.core.task import ServoLaw
from drake_vs.systems.servo_controller import DIAGNOSTIC_NAMES, ServoController

CAM = CameraIntrinsics(640, 480, 800.0, 780.0, 319.5, 239.5)
UV_STAR = np.array([[280.0, 200.0], [360.0, 200.0], [360.0, 280.0], [280.0, 280.0]])
XY_STAR = CAM.normalize(UV_STAR)
LAMBDA, T = 2.0, 0.05
PORTS = ["features", "depths", "visible", "X_CO", "pose_valid", "error_rate", "task_features", "image",
         "depth_image"]


def _task(J0, nu=6, joint_space=False):
    return BroydenTask(ServoLaw(gain=ConstantGain(LAMBDA)), BroydenConfig(initial_jacobian=J0), period=T,
                       desired_uv=UV_STAR, pixel_camera=CAM, command_size=nu, joint_space=joint_space)


def _system(J0=None, nu=6, joint_space=False):
    return ServoController([_task(J0, nu, joint_space)], T, desired_xy=XY_STAR, error_size=8)


def _fix(system, context, uv, q=None, visible=True):
    system.GetInputPort("features").FixValue(context, CAM.normalize(uv.reshape(-1, 2)).reshape(-1))
    system.GetInputPort("depths").FixValue(context, np.full(4, 0.8))
    system.GetInputPort("visible").FixValue(context, np.full(4, 1.0 if visible else 0.0))
    if q is not None:
        system.GetInputPort("position").FixValue(context, q)


def _advance(system, context):
    """Apply the periodic update (the sample) to ``context``'s discrete state."""
    state = system.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(state.get_vector().get_value().copy())


def _twist(system, context):
    return system.GetOutputPort("twist").Eval(context)


def _record(system, context):
    return dict(zip(system.diagnostic_names(), system.GetOutputPort("diagnostics").Eval(context)))


def _pinv_command(J, s):
    return -LAMBDA * np.linalg.pinv(J) @ (s - UV_STAR.reshape(-1))


def _start(seed):
    """(rng, a random J0, the controller servoing from it, its context, start pixels)."""
    rng = np.random.default_rng(seed)
    J0 = rng.normal(size=(8, 6)) * 400.0
    system = _system(J0)
    return rng, J0, system, system.CreateDefaultContext(), UV_STAR + rng.normal(size=(4, 2)) * 20.0


def test_ports_state_and_record():
    rng = np.random.default_rng(1)
    system = _system(rng.normal(size=(8, 6)) * 500.0)
    names = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    assert names == PORTS + ["position"]
    assert system.GetInputPort("position").size() == 6
    outs = {system.get_output_port(i).get_name(): system.get_output_port(i).size()
            for i in range(system.num_output_ports())}
    assert outs == {"twist": 6, "valid": 1, "error_norm": 1, "diagnostics": len(system.diagnostic_names())}
    assert system.diagnostic_names()[-3:] == list(BROYDEN_DIAGNOSTICS)
    assert len(system.diagnostic_names()) == len(DIAGNOSTIC_NAMES) + 4 + 8 + 3
    context = system.CreateDefaultContext()
    assert context.num_discrete_state_groups() == 1          # the task's state only
    np.testing.assert_array_equal(context.get_discrete_state(0).get_value(), system.tasks[0].initial_state())
    assert not system.joint_space
    joints = _system(np.zeros((8, 7)), nu=7, joint_space=True)
    assert joints.GetOutputPort("twist").size() == 7 and joints.GetInputPort("position").size() == 7
    assert joints.joint_space
    # a stateless task: no position port, a camera twist, the continuity and switching state
    point = ServoController([PointIbvs(CAM, XY_STAR, np.full(4, 0.8))], T, desired_xy=XY_STAR, error_size=8)
    assert [point.get_input_port(i).get_name() for i in range(point.num_input_ports())] == PORTS
    assert point.GetOutputPort("twist").size() == 6 and not point.joint_space
    assert point.CreateDefaultContext().num_discrete_state_groups() == 2


def test_one_sample_and_one_broyden_update_by_hand():
    rng, J0, system, context, uv0 = _start(2)
    q0 = rng.normal(size=6) * 0.1
    _fix(system, context, uv0, q0)
    s0 = uv0.reshape(-1)
    # the first sample: no previous one, J0 as given
    np.testing.assert_allclose(_twist(system, context), _pinv_command(J0, s0), rtol=1e-9, atol=1e-12)
    assert system.GetOutputPort("valid").Eval(context)[0] == 1.0
    assert system.GetOutputPort("error_norm").Eval(context)[0] == pytest.approx(np.linalg.norm(s0 - UV_STAR.reshape(-1)))
    record = _record(system, context)
    assert record["broyden_updates"] == 0 and record["broyden_phase"] == 1.0
    assert record["valid"] == 1.0 and record["scheme"] == 0.0 and record["gain"] == LAMBDA
    assert record["condition_number"] == pytest.approx(np.linalg.cond(J0))
    assert np.isnan(record["rank"]) and np.isnan(record["jacobian_error"])       # no truth camera
    assert all(np.isnan(record[f"depth_used{i}"]) for i in range(4))            # the law uses no depth
    np.testing.assert_allclose([record[f"e{i}"] for i in range(8)], s0 - UV_STAR.reshape(-1), atol=1e-9)
    _advance(system, context)
    # the second sample: the measured motion (ds, dq) corrects J by the rank-one update
    uv1 = uv0 + rng.normal(size=(4, 2)) * 3.0
    q1 = q0 + rng.normal(size=6) * 0.01
    _fix(system, context, uv1, q1)
    ds, dq = (uv1 - uv0).reshape(-1), q1 - q0
    J1 = J0 + np.outer(ds - J0 @ dq, dq) / (dq @ dq)            # beta = 1
    np.testing.assert_allclose(_twist(system, context), _pinv_command(J1, uv1.reshape(-1)), rtol=1e-8,
                               atol=1e-10)
    assert _record(system, context)["broyden_updates"] == 1
    _advance(system, context)                                  # the state holds the updated J
    np.testing.assert_allclose(system.tasks[0].jacobian(context.get_discrete_state(0).get_value()), J1,
                               rtol=1e-12, atol=1e-9)


def test_unconnected_position_integrates_the_commands_and_an_unseen_sample_breaks_the_history():
    rng, J0, system, context, uv0 = _start(3)
    _fix(system, context, uv0)
    u0 = _twist(system, context).copy()
    _advance(system, context)
    uv1 = uv0 + rng.normal(size=(4, 2)) * 3.0
    _fix(system, context, uv1)
    ds, dq = (uv1 - uv0).reshape(-1), u0 * T                   # the command applied over T
    J1 = J0 + np.outer(ds - J0 @ dq, dq) / (dq @ dq)
    np.testing.assert_allclose(_twist(system, context), _pinv_command(J1, uv1.reshape(-1)), rtol=1e-8,
                               atol=1e-10)
    _advance(system, context)
    _fix(system, context, uv1, visible=False)                 # unseen: zero command, no update
    np.testing.assert_allclose(_twist(system, context), 0.0)
    assert system.GetOutputPort("valid").Eval(context)[0] == 0.0
    assert np.isnan(system.GetOutputPort("error_norm").Eval(context)[0])
    assert _record(system, context)["valid"] == 0.0
    _advance(system, context)
    uv2 = uv1 + 5.0
    _fix(system, context, uv2)
    np.testing.assert_allclose(_twist(system, context), _pinv_command(J1, uv2.reshape(-1)), rtol=1e-8,
                               atol=1e-10)


def test_a_stateful_task_runs_alone_at_its_own_period():
    task = _task(np.zeros((8, 6)))
    point = PointIbvs(CAM, XY_STAR, np.full(4, 0.8))
    with pytest.raises(ValueError, match="alone"):
        ServoController([task, point], T, desired_xy=XY_STAR, error_size=8, switch_below=0.01,
                        switch_above=0.02)
    with pytest.raises(ValueError, match="samples every"):
        ServoController([task], 2 * T, desired_xy=XY_STAR, error_size=8)
