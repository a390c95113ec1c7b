"""The arm model (models/ur5e_class.urdf) against its DH table, and the workcell."""
import math

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import CalcSpatialInertia, PdControllerGains
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_vs.diagrams import robot_model as rm
TIME_STEP = 0.001
ARM_LINKS = ("base_link", "shoulder_link", "upper_arm_link", "forearm_link",
             "wrist_1_link", "wrist_2_link", "wrist_3_link", "camera_bracket")
PUBLISHED_MASSES = {"shoulder_link": 3.761, "upper_arm_link": 8.058, "forearm_link": 2.846,
                    "wrist_1_link": 1.37, "wrist_2_link": 1.3, "wrist_3_link": 0.365}
MASSLESS_FRAMES = ("flange", "camera_optical")   # frames-as-links, welded, no inertia


def _build(with_floor_table=True, pd_gains=True):
    # pd_gains=True here so that (e) sees the URDF's gains; torque control passes False.
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, TIME_STEP)
    arm = rm.add_arm(plant, pd_gains=pd_gains)
    if with_floor_table:
        rm.add_floor_table(plant)
    plant.Finalize()
    return builder, plant, scene_graph, arm


@pytest.fixture(scope="module")
def loaded():
    builder, plant, scene_graph, arm = _build()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return diagram, plant, scene_graph, arm, context


# --- (a) loading -----------------------------------------------------------------------------

def test_models_dir_has_the_files():
    d = rm.models_dir()
    assert (d / rm.ARM_URDF).is_file() and (d / rm.FLOOR_TABLE_SDF).is_file()
    assert (d / "README.md").is_file()


def test_urdf_loads_with_six_actuated_dofs_and_named_frames(loaded):
    _, plant, _, arm, _ = loaded
    assert plant.time_step() == TIME_STEP
    # The floor and table are static: the arm's 6 joints are the plant's only dofs.
    assert plant.num_positions() == plant.num_velocities() == plant.num_actuators() == 6
    assert plant.num_positions(arm) == plant.num_actuators(arm) == 6
    for name in (rm.BASE_FRAME, rm.FLANGE_FRAME, rm.CAMERA_FRAME, "camera_bracket"):
        assert plant.HasFrameNamed(name, arm), name
    # q, v and actuation are ordered as ARM_JOINT_NAMES.
    for i, (jname, aname) in enumerate(zip(rm.ARM_JOINT_NAMES, rm.ARM_ACTUATOR_NAMES)):
        joint = plant.GetJointByName(jname, arm)
        assert joint.position_start() == joint.velocity_start() == i
        actuator = plant.GetJointActuatorByName(aname, arm)
        assert actuator.joint().name() == jname and actuator.input_start() == i


def test_floor_table_is_anchored_and_clear_of_the_arm_over_the_table(loaded):
    diagram, plant, scene_graph, arm, context = loaded
    table = plant.GetBodyByName("table")
    assert plant.IsAnchored(table) and plant.IsAnchored(plant.GetBodyByName("floor"))
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, arm, rm.Q_OVER_TABLE)
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    assert query.ComputePointPairPenetration() == []
    # Q_OVER_TABLE: camera 0.40 m above the table top's centre, looking straight down.
    X_WC = plant.CalcRelativeTransform(plant_context, plant.world_frame(),
                                       plant.GetFrameByName(rm.CAMERA_FRAME, arm))
    np.testing.assert_allclose(
        X_WC.translation(), [*rm.TABLE_CENTER_XY, rm.TABLE_TOP_Z + 0.40], atol=1e-6)
    np.testing.assert_allclose(X_WC.rotation().matrix()[:, 2], [0, 0, -1], atol=1e-6)


# --- (b) kinematics against the DH table -----------------------------------------------------

def test_flange_forward_kinematics_matches_dh(loaded):
    # Like with like: the URDF places base_link exactly at DH frame 0 and `flange` exactly
    # at DH frame 6 (UR's tool0, z out of the flange), and each joint angle q_i is the DH
    # theta_i (UR5e's DH table has no joint offsets).  So X_{base_link, flange}(q) from
    # Drake must equal the plain DH product with no fixed correction on either side.
    # (ROS' ur_description differs: its base_link is Rz(pi) from the DH base and its
    # `flange` frame is tool0 rotated to x-forward; neither convention is used here.)
    _, plant, _, arm, context = loaded
    plant_context = plant.GetMyMutableContextFromRoot(context)
    base = plant.GetFrameByName(rm.BASE_FRAME, arm)
    flange = plant.GetFrameByName(rm.FLANGE_FRAME, arm)
    rng = np.random.default_rng(20240601)
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(lo, hi)
        plant.SetPositions(plant_context, arm, q)
        X_BE = plant.CalcRelativeTransform(plant_context, base, flange).GetAsMatrix4()
        worst = max(worst, np.abs(X_BE - rm.ur5e_dh_forward_kinematics(q)).max())
    assert worst < 1e-9


def test_dh_forward_kinematics_zero_configuration():
    # q = 0: the UR5e lies stretched along -x with the wrist offsets along -y and the tool
    # pointing along -y; flange at (a2 + a3, -(d4 + d6), d1 - d5).
    T = rm.ur5e_dh_forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)


# --- (c) camera mount ------------------------------------------------------------------------

def test_camera_mount_matches_the_constant_and_is_not_trivial(loaded):
    _, plant, _, arm, context = loaded
    plant_context = plant.GetMyContextFromRoot(context)
    X_EC = plant.CalcRelativeTransform(plant_context, plant.GetFrameByName(rm.FLANGE_FRAME, arm),
                                       plant.GetFrameByName(rm.CAMERA_FRAME, arm))
    np.testing.assert_allclose(X_EC.GetAsMatrix4(), rm.X_FLANGE_CAMERA.GetAsMatrix4(), atol=1e-12)
    angle = X_EC.rotation().ToAngleAxis().angle()
    assert math.degrees(angle) == pytest.approx(10.0, abs=1e-9)
    assert np.linalg.norm(X_EC.translation()) > 0.05
    # Optical axis tilted from the flange axis towards it: it crosses the flange's z axis.
    z_C = X_EC.rotation().matrix()[:, 2]
    assert z_C[2] > 0.98 and z_C[1] > 0     # camera sits at -y, looks slightly towards +y
    p = X_EC.translation()
    s = -p[1] / z_C[1]                      # ray p + s z_C meets the plane y = 0 ...
    np.testing.assert_allclose((p + s * z_C)[[0, 1]], [0, 0], atol=1e-12)  # ... on the z axis
    assert (p + s * z_C)[2] == pytest.approx(0.05 + 0.07 / math.tan(math.radians(10)))


# --- (d) inertias ----------------------------------------------------------------------------

def test_link_inertias_are_physically_valid(loaded):
    _, plant, _, arm, context = loaded
    plant_context = plant.GetMyContextFromRoot(context)
    for name in ARM_LINKS + MASSLESS_FRAMES:
        body = plant.GetBodyByName(name, arm)
        M = body.CalcSpatialInertiaInBodyFrame(plant_context)
        assert M.IsPhysicallyValid(), name
        if name in MASSLESS_FRAMES:
            assert M.get_mass() == 0.0
            continue
        assert M.get_mass() > 0, name
        # Central principal moments: positive and satisfying the triangle inequality.
        I_com = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        moments = np.sort(np.linalg.eigvalsh(I_com))
        assert moments[0] > 0, name
        assert moments[0] + moments[1] >= moments[2] * (1 + 1e-9), name
    for name, mass in PUBLISHED_MASSES.items():
        assert plant.GetBodyByName(name, arm).default_mass() == pytest.approx(mass)


def test_link_inertias_are_those_of_their_collision_primitives(loaded):
    # Each link's inertia is that of its collision primitives filled with one uniform
    # density, scaled to the link's mass (models/README.md): recompute it from the geometry.
    _, plant, scene_graph, arm, context = loaded
    plant_context = plant.GetMyContextFromRoot(context)
    inspector = scene_graph.model_inspector()
    for name in ARM_LINKS:
        body = plant.GetBodyByName(name, arm)
        M_sum = np.zeros((6, 6))                 # about Bo, expressed in B, density 1
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            X_BG = inspector.GetPoseInFrame(geometry_id)
            M_GGo_G = CalcSpatialInertia(inspector.GetShape(geometry_id), 1.0)
            M_GBo_B = M_GGo_G.ReExpress(X_BG.rotation()).Shift(-X_BG.translation())
            M_sum += M_GBo_B.CopyToFullMatrix6()
        M_BBo_B = body.CalcSpatialInertiaInBodyFrame(plant_context).CopyToFullMatrix6()
        mass = M_BBo_B[3, 3]
        np.testing.assert_allclose(M_sum * (mass / M_sum[3, 3]), M_BBo_B,
                                   rtol=0, atol=1e-9 * mass, err_msg=name)


# --- (e) limits and gains --------------------------------------------------------------------

def test_joint_limits_and_gains_are_read_by_the_plant(loaded):
    _, plant, _, arm, _ = loaded
    np.testing.assert_allclose(plant.GetPositionLowerLimits(), rm.ARM_POSITION_LOWER)
    np.testing.assert_allclose(plant.GetPositionUpperLimits(), rm.ARM_POSITION_UPPER)
    assert plant.GetPositionUpperLimits()[2] == pytest.approx(math.pi)    # elbow
    np.testing.assert_allclose(plant.GetVelocityUpperLimits(), rm.ARM_VELOCITY_LIMIT)
    np.testing.assert_allclose(plant.GetVelocityLowerLimits(), -rm.ARM_VELOCITY_LIMIT)
    np.testing.assert_allclose(plant.GetEffortUpperLimits(), rm.ARM_EFFORT_LIMIT)
    np.testing.assert_allclose(plant.GetEffortLowerLimits(), -rm.ARM_EFFORT_LIMIT)
    gains = [plant.get_joint_actuator(i).get_controller_gains()
             for i in plant.GetJointActuatorIndices(arm)]
    np.testing.assert_allclose([g.p for g in gains], rm.ARM_PD_KP)
    np.testing.assert_allclose([g.d for g in gains], rm.ARM_PD_KD)


# --- (f) holding a configuration against gravity ---------------------------------------------

def _flange_drift(controller: str, q_hold, v0=0.0, seconds=1.0):
    """(max, final) flange displacement (m) over ``seconds`` holding ``q_hold``.

    The arm starts at q_hold with joint velocities ``v0`` (rad/s, a knock; 0: at rest).

    controller: "inverse_dynamics" (Drake's InverseDynamicsController on a control-plant
    copy, the arm loaded without built-in PD gains: see add_arm's ``pd_gains``),
    "pd+gravity" (built-in PD, constant gravity feed-forward at q_hold) or "pd" (built-in
    PD alone).
    """
    builder, plant, _, arm = _build(with_floor_table=False,
                                    pd_gains=controller != "inverse_dynamics")
    x_hold = np.concatenate([q_hold, np.zeros(6)])
    if controller == "inverse_dynamics":
        control_plant = rm.make_arm_control_plant()
        ctrl = builder.AddSystem(InverseDynamicsController(
            control_plant, kp=np.full(6, 100.0), ki=np.zeros(6), kd=np.full(6, 20.0),
            has_reference_acceleration=False))
        builder.Connect(plant.get_state_output_port(arm), ctrl.get_input_port_estimated_state())
        desired = builder.AddSystem(ConstantVectorSource(x_hold))
        builder.Connect(desired.get_output_port(), ctrl.get_input_port_desired_state())
        builder.Connect(ctrl.get_output_port_control(), plant.get_actuation_input_port(arm))
    else:
        desired = builder.AddSystem(ConstantVectorSource(x_hold))
        builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(arm))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, arm, q_hold)
    plant.SetVelocities(plant_context, arm, np.full(6, v0))
    if controller != "inverse_dynamics":
        # tau_g(q) is the generalized gravity force; the actuators must supply -tau_g.
        u_ff = -plant.CalcGravityGeneralizedForces(plant_context)
        plant.get_actuation_input_port(arm).FixValue(
            plant_context, u_ff if controller == "pd+gravity" else np.zeros(6))
    flange = plant.GetFrameByName(rm.FLANGE_FRAME, arm)
    p0 = flange.CalcPoseInWorld(plant_context).translation()
    drift = 0.0
    for k in range(1, 51):
        simulator.AdvanceTo(seconds * k / 50)
        p = flange.CalcPoseInWorld(plant_context).translation()
        drift = max(drift, float(np.linalg.norm(p - p0)))
    assert context.get_time() == pytest.approx(seconds)
    return drift, float(np.linalg.norm(p - p0))


# Over the table, and stretched out horizontally (the largest gravity load on the shoulder).
HOLD_CONFIGURATIONS = [rm.Q_OVER_TABLE, np.array([0.0, -0.1, 0.1, -1.5708, -1.5708, 0.0])]


@pytest.mark.parametrize("controller", ["inverse_dynamics", "pd+gravity"])
@pytest.mark.parametrize("q_hold", HOLD_CONFIGURATIONS, ids=["over_table", "outstretched"])
def test_gravity_compensated_arm_holds_its_configuration(q_hold, controller):
    # From rest the compensated arm is in exact equilibrium (drift ~ 0); knocked with
    # 0.01 rad/s on every joint it stays within 1 mm and returns.
    assert _flange_drift(controller, q_hold)[0] < 1e-6
    max_drift, final_drift = _flange_drift(controller, q_hold, v0=0.01)
    assert max_drift < 1e-3 and final_drift < 1e-4


def test_without_gravity_compensation_the_pd_arm_sags():
    # The same built-in PD without the feed-forward: gravity / kp sags the flange by mm
    # (about 7 mm over the table, 20 mm outstretched).
    for q_hold in HOLD_CONFIGURATIONS:
        assert _flange_drift("pd", q_hold)[1] > 5e-3


def test_pd_gained_actuators_ignore_torque_while_pd_is_disconnected():
    # Canary for a Drake 1.51.1 behaviour (default discrete solver): with drake:controller_gains
    # and the desired-state port left unconnected, the actuation input has no effect, contrary
    # to the documented "disarmed PD behaves as if absent".  Hence add_arm(pd_gains=False) for
    # torque control.  If this starts failing, Drake fixed it and the workaround can go.
    def fall(pd_gains):
        builder, plant, _, arm = _build(with_floor_table=False, pd_gains=pd_gains)
        simulator = Simulator(builder.Build())
        plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        plant.SetPositions(plant_context, arm, rm.Q_OVER_TABLE)
        plant.get_actuation_input_port(arm).FixValue(
            plant_context, -plant.CalcGravityGeneralizedForces(plant_context))
        simulator.AdvanceTo(0.1)
        return np.abs(plant.GetPositions(plant_context, arm) - rm.Q_OVER_TABLE).max()

    assert fall(pd_gains=False) < 1e-6     # gravity torque holds the arm
    assert fall(pd_gains=True) > 0.05      # the same torque is ignored: the arm falls


def test_pd_gains_set_after_finalize_drive_an_arm_loaded_without_them():
    # add_arm's default (no URDF gains) plus gains set in code after Finalize: the PD acts.
    builder, plant, _, arm = _build(with_floor_table=False, pd_gains=False)
    for index in plant.GetJointActuatorIndices(arm):
        plant.get_joint_actuator(index).set_controller_gains(PdControllerGains(p=400.0, d=40.0))
    x_hold = np.concatenate([rm.Q_OVER_TABLE, np.zeros(6)])
    desired = builder.AddSystem(ConstantVectorSource(x_hold))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(arm))
    simulator = Simulator(builder.Build())
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(plant_context, arm, rm.Q_OVER_TABLE)
    plant.get_actuation_input_port(arm).FixValue(
        plant_context, -plant.CalcGravityGeneralizedForces(plant_context))
    plant.SetPositions(plant_context, arm, rm.Q_OVER_TABLE + 0.05)     # 0.05 rad off
    simulator.AdvanceTo(1.0)
    assert np.abs(plant.GetPositions(plant_context, arm) - rm.Q_OVER_TABLE).max() < 1e-3


# --- the Panda-class 7-DoF arm (models/panda_class.urdf) --------------------------------------

PANDA_LINKS = tuple(f"panda_link{i}" for i in range(8))
PANDA_MASSES = {"panda_link1": 4.97, "panda_link2": 0.646, "panda_link3": 3.23, "panda_link4": 3.59,
                "panda_link5": 1.23, "panda_link6": 1.67, "panda_link7": 0.735}


@pytest.fixture(scope="module")
def panda():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, TIME_STEP)
    arm = rm.add_model(plant, rm.resolve_model_path(rm.PANDA_URDF), pd_gains=True)
    rm.add_floor_table(plant)
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant, scene_graph, arm, diagram.CreateDefaultContext()


def test_panda_flange_forward_kinematics_matches_the_modified_dh_table(panda):
    # panda_link0 is modified-DH frame 0, link i is DH frame i (joint i's axis = z), and
    # `flange` is Tz(0.107) from frame 7; q_i = theta_i (no joint offsets).
    _, plant, _, arm, context = panda
    pctx = plant.GetMyMutableContextFromRoot(context)
    base, flange = plant.GetFrameByName(rm.PANDA_BASE_FRAME, arm), plant.GetFrameByName("flange", arm)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(rm.PANDA_POSITION_LOWER, rm.PANDA_POSITION_UPPER)
        plant.SetPositions(pctx, arm, q)
        X = plant.CalcRelativeTransform(pctx, base, flange).GetAsMatrix4()
        worst = max(worst, np.abs(X - rm.panda_dh_forward_kinematics(q)).max())
    assert worst < 1e-9
    # q = 0: the arm stands straight up, flange at (0.088, 0, 0.333 + 0.316 + 0.384 - 0.107), z down
    T = rm.panda_dh_forward_kinematics(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [0.088, 0, 0.926], atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)


def test_panda_limits_masses_and_gains_are_the_published_ones(panda):
    _, plant, _, arm, context = panda
    assert plant.num_positions() == plant.num_actuators() == 7
    assert [plant.get_joint(plant.GetJointIndices(arm)[i]).name() for i in range(7)] == list(rm.PANDA_JOINT_NAMES)
    np.testing.assert_allclose(plant.GetPositionLowerLimits(), rm.PANDA_POSITION_LOWER)
    np.testing.assert_allclose(plant.GetPositionUpperLimits(), rm.PANDA_POSITION_UPPER)
    np.testing.assert_allclose(plant.GetPositionUpperLimits()[[0, 1, 3, 5]], [2.8973, 1.7628, -0.0698, 3.7525])
    np.testing.assert_allclose(plant.GetVelocityUpperLimits(), [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(plant.GetEffortUpperLimits(), [87.0] * 4 + [12.0] * 3)
    gains = [plant.get_joint_actuator(i).get_controller_gains() for i in plant.GetJointActuatorIndices(arm)]
    np.testing.assert_allclose([g.p for g in gains], rm.PANDA_PD_KP)
    np.testing.assert_allclose([g.d for g in gains], rm.PANDA_PD_KD)
    pctx = plant.GetMyContextFromRoot(context)
    for name, mass in PANDA_MASSES.items():
        assert plant.GetBodyByName(name, arm).default_mass() == pytest.approx(mass)
    for name in PANDA_LINKS:
        M = plant.GetBodyByName(name, arm).CalcSpatialInertiaInBodyFrame(pctx)
        assert M.IsPhysicallyValid(), name
    assert plant.GetBodyByName("flange", arm).default_mass() == 0.0


def test_panda_inertias_are_those_of_their_collision_primitives(panda):
    _, plant, scene_graph, arm, context = panda
    pctx = plant.GetMyContextFromRoot(context)
    inspector = scene_graph.model_inspector()
    for name in PANDA_LINKS:
        body = plant.GetBodyByName(name, arm)
        M_sum = np.zeros((6, 6))
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            X_BG = inspector.GetPoseInFrame(geometry_id)
            M_G = CalcSpatialInertia(inspector.GetShape(geometry_id), 1.0)
            M_sum += M_G.ReExpress(X_BG.rotation()).Shift(-X_BG.translation()).CopyToFullMatrix6()
        M_B = body.CalcSpatialInertiaInBodyFrame(pctx).CopyToFullMatrix6()
        mass = M_B[3, 3]
        np.testing.assert_allclose(M_sum * (mass / M_sum[3, 3]), M_B, rtol=0, atol=1e-9 * mass, err_msg=name)


def test_panda_links_do_not_collide_with_each_other(panda):
    # The file's collision filter group removes self-contact (the primitives overlap at the
    # co-located joint axes); contact with the workcell remains.
    _, plant, scene_graph, arm, context = panda
    pctx = plant.GetMyMutableContextFromRoot(context)
    sg_context = scene_graph.GetMyContextFromRoot(context)
    rng = np.random.default_rng(11)
    for _ in range(10):
        plant.SetPositions(pctx, arm, rng.uniform(rm.PANDA_POSITION_LOWER, rm.PANDA_POSITION_UPPER))
        query = scene_graph.get_query_output_port().Eval(sg_context)
        inspector = query.inspector()
        for pair in query.ComputePointPairPenetration():
            names = {inspector.GetName(inspector.GetFrameId(pair.id_A)),
                     inspector.GetName(inspector.GetFrameId(pair.id_B))}
            assert not all("panda" in n or "flange" in n for n in names), names
    # and the arm does touch the floor when pushed into it (filter is not global)
    plant.SetPositions(pctx, arm, [0, 1.7, 0, -0.5, 0, 1.0, 0])
    assert scene_graph.get_query_output_port().Eval(sg_context).ComputePointPairPenetration()
