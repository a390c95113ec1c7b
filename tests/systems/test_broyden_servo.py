"""BroydenServo as a LeafSystem: its ports, one sample and one Broyden update checked against
the formulas by hand, the integrated input when ``position`` is unconnected, and the
exploration measuring a linear map exactly."""
import numpy as np
import pytest

from drake_vs.core.camera import CameraIntrinsics
from drake_vs.core.gain import ConstantGain
from drake_vs.core.task import ServoLaw
from drake_vs.systems.broyden_servo import BROYDEN_DIAGNOSTICS, BroydenConfig, BroydenServo
from drake_vs.systems.servo_controller import DIAGNOSTIC_NAMES

CAM = CameraIntrinsics(640, 480, 800.0, 780.0, 319.5, 239.5)
UV_STAR = np.array([[280.0, 200.0], [360.0, 200.0], [360.0, 280.0], [280.0, 280.0]])
LAMBDA, T = 2.0, 0.05


def _system(J0=None, nu=6, **cfg):
    law = ServoLaw(gain=ConstantGain(LAMBDA))
    return BroydenServo(law, BroydenConfig(initial_jacobian=J0, **cfg), period=T, desired_uv=UV_STAR,
                        pixel_camera=CAM, num_inputs=nu)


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


def _pinv_command(J, s):
    return -LAMBDA * np.linalg.pinv(J) @ (s - UV_STAR.reshape(-1))


def test_ports_and_record():
    rng = np.random.default_rng(1)
    system = _system(rng.normal(size=(8, 6)) * 500.0)
    names = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    assert names == ["features", "depths", "visible", "position"]
    assert [system.get_input_port(i).size() for i in range(4)] == [8, 4, 4, 6]
    outs = {system.get_output_port(i).get_name(): system.get_output_port(i).size()
            for i in range(system.num_output_ports())}
    assert outs == {"twist": 6, "valid": 1, "error_norm": 1, "diagnostics": len(system.diagnostic_names())}
    assert system.diagnostic_names()[-3:] == list(BROYDEN_DIAGNOSTICS)
    assert len(system.diagnostic_names()) == len(DIAGNOSTIC_NAMES) + 4 + 8 + 3
    assert system.exploration_samples() == 0
    with pytest.raises(ValueError, match="8 x 6"):
        _system(np.zeros((6, 8)))
    joints = _system(np.zeros((8, 7)), nu=7)
    assert joints.GetOutputPort("twist").size() == 7 and joints.GetInputPort("position").size() == 7


def test_one_sample_and_one_broyden_update_by_hand():
    rng = np.random.default_rng(2)
    J0 = rng.normal(size=(8, 6)) * 400.0
    system = _system(J0)
    context = system.CreateDefaultContext()
    uv0 = UV_STAR + rng.normal(size=(4, 2)) * 20.0
    q0 = rng.normal(size=6) * 0.1
    _fix(system, context, uv0, q0)
    s0 = uv0.reshape(-1)
    # the first sample: no previous one, J0 as given
    np.testing.assert_allclose(_twist(system, context), _pinv_command(J0, s0), rtol=1e-9, atol=1e-12)
    assert system.GetOutputPort("valid").Eval(context)[0] == 1.0
    assert system.GetOutputPort("error_norm").Eval(context)[0] == pytest.approx(np.linalg.norm(s0 - UV_STAR.reshape(-1)))
    record = dict(zip(system.diagnostic_names(), system.GetOutputPort("diagnostics").Eval(context)))
    assert record["broyden_updates"] == 0 and record["broyden_phase"] == 1.0
    np.testing.assert_allclose([record[f"e{i}"] for i in range(8)], s0 - UV_STAR.reshape(-1), atol=1e-9)
    _advance(system, context)
    # the second sample: the measured motion (ds, dq) corrects J by the rank-one update
    uv1 = uv0 + rng.normal(size=(4, 2)) * 3.0
    q1 = q0 + rng.normal(size=6) * 0.01
    _fix(system, context, uv1, q1)
    ds, dq = (uv1 - uv0).reshape(-1), q1 - q0
    J1 = J0 + np.outer(ds - J0 @ dq, dq) / (dq @ dq)            # beta = 1
    np.testing.assert_allclose(J1 @ dq, ds, atol=1e-9)          # the secant condition
    np.testing.assert_allclose(_twist(system, context), _pinv_command(J1, uv1.reshape(-1)), rtol=1e-8,
                               atol=1e-10)
    record = dict(zip(system.diagnostic_names(), system.GetOutputPort("diagnostics").Eval(context)))
    assert record["broyden_updates"] == 1
    # a move below min_motion leaves J as it was
    _advance(system, context)
    _fix(system, context, uv1 + 1.0, q1 + 1e-8)
    np.testing.assert_allclose(_twist(system, context), _pinv_command(J1, (uv1 + 1.0).reshape(-1)),
                               rtol=1e-8, atol=1e-10)


def test_unconnected_position_integrates_the_commands_and_an_unseen_sample_breaks_the_history():
    rng = np.random.default_rng(3)
    J0 = rng.normal(size=(8, 6)) * 400.0
    system = _system(J0)
    context = system.CreateDefaultContext()
    uv0 = UV_STAR + rng.normal(size=(4, 2)) * 20.0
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
    _advance(system, context)
    uv2 = uv1 + 5.0
    _fix(system, context, uv2)
    np.testing.assert_allclose(_twist(system, context), _pinv_command(J1, uv2.reshape(-1)), rtol=1e-8,
                               atol=1e-10)


@pytest.mark.parametrize("settle", [0, 2])
def test_exploration_measures_a_linear_map_then_servos_it(settle):
    """Pixels linear in the input, s = s0 + A q: central differences give A exactly, then
    J = A and e_{k+1} = (1 - lambda T) e_k."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(8, 6)) * 300.0
    s0 = UV_STAR.reshape(-1) + A @ (rng.normal(size=6) * 0.03)     # the goal is reachable
    system = _system(None, explore_step=0.02, explore_settle=settle)
    assert system.exploration_samples() == 18 * (1 + settle) + 1
    context = system.CreateDefaultContext()
    q = np.zeros(6)
    phases, errors = [], []
    for k in range(system.exploration_samples() + 5):
        _fix(system, context, (s0 + A @ q).reshape(-1, 2))
        u = _twist(system, context).copy()
        record = dict(zip(system.diagnostic_names(), system.GetOutputPort("diagnostics").Eval(context)))
        phases.append(record["broyden_phase"])
        errors.append(np.linalg.norm(s0 + A @ q - UV_STAR.reshape(-1)))
        _advance(system, context)
        q = q + u * T
        if k == system.exploration_samples() - 2:        # the moves ended where they started
            np.testing.assert_allclose(q, 0.0, atol=1e-12)
    assert phases[:system.exploration_samples() - 1] == [0.0] * (system.exploration_samples() - 1)
    assert phases[-5:] == [1.0] * 5
    J = context.get_discrete_state(0).get_value()[system._slices["J"]].reshape(8, 6)
    np.testing.assert_allclose(J, A, rtol=1e-9, atol=1e-6)
    ratios = np.array(errors[-4:]) / np.array(errors[-5:-1])
    np.testing.assert_allclose(ratios, 1.0 - LAMBDA * T, rtol=1e-8)
