"""The eye-in-hand arm and its workcell: model files and small Drake helpers.

The arm (``models/ur5e_class.urdf``) is our own 6-DoF model with UR5e-class
kinematics (the publicly documented UR5e DH table) and published link masses,
primitive geometry and uniform-density inertias; see ``models/README.md``.

Frames (all right-handed; units: m, rad, kg, N m):

* ``base_link`` (B): DH frame 0 -- origin on the floor at the base's centre, z up
  along the shoulder-pan axis.  :func:`add_arm` welds it to the world at ``X_WB``.
  (Unlike ROS' ``ur_description``, whose ``base_link`` is rotated by pi about z
  from the controller's base frame, ours *is* the DH base frame.)
* ``flange`` (E, :data:`FLANGE_FRAME`): DH frame 6 -- UR's ``tool0`` -- on the
  flange face, z out of the flange.  X_BE(q) = :func:`ur5e_dh_forward_kinematics`.
* ``camera_optical`` (C, :data:`CAMERA_FRAME`): the camera's optical frame, X
  right, Y down, Z forward (the optical axis), as in OpenCV and Drake's render
  cameras.  X_EC = :data:`X_FLANGE_CAMERA`, fixed by the camera bracket.

Joint angles q (rad) are in :data:`ARM_JOINT_NAMES` order and equal the DH
angles theta_i (the UR5e DH table has no joint offsets).
"""
from __future__ import annotations

import math
import os
import re
import sys
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

#: File names inside :func:`models_dir`.
ARM_URDF = "ur5e_class.urdf"
PANDA_URDF = "panda_class.urdf"
FLOOR_TABLE_SDF = "floor_table.sdf"

#: Model instance names given by the files.
ARM_MODEL_NAME = "ur5e_class"
FLOOR_TABLE_MODEL_NAME = "floor_table"

#: The arm's revolute joints, base to tip: the order of q, v and actuation.
ARM_JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
#: The actuator on each joint of :data:`ARM_JOINT_NAMES` (same order).
ARM_ACTUATOR_NAMES = tuple(n.replace("_joint", "_motor") for n in ARM_JOINT_NAMES)

BASE_FRAME = "base_link"
FLANGE_FRAME = "flange"
CAMERA_FRAME = "camera_optical"

#: UR5e DH parameters (standard DH: A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)), m / rad.
UR5E_DH_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
UR5E_DH_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
UR5E_DH_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)

#: Limits declared in the URDF (rad, rad/s, N m), :data:`ARM_JOINT_NAMES` order.
ARM_POSITION_UPPER = np.array([2 * math.pi, 2 * math.pi, math.pi,
                               2 * math.pi, 2 * math.pi, 2 * math.pi])
ARM_POSITION_LOWER = -ARM_POSITION_UPPER
ARM_VELOCITY_LIMIT = np.full(6, math.pi)
ARM_EFFORT_LIMIT = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
#: The built-in PD gains the URDF declares (drake:controller_gains): N m/rad, N m s/rad.
ARM_PD_KP = np.array([4000.0, 4000.0, 2000.0, 500.0, 500.0, 200.0])
ARM_PD_KD = np.array([200.0, 200.0, 100.0, 10.0, 10.0, 4.0])

#: Camera mount: roll about the flange's x axis (rad) and position of the optical
#: centre in the flange frame (m).  Must match the camera_optical_joint in the URDF.
CAMERA_MOUNT_RPY = (math.radians(-10.0), 0.0, 0.0)
CAMERA_MOUNT_XYZ = (0.0, -0.07, 0.05)
#: X_EC: pose of the camera optical frame C in the flange frame E.  The camera sits
#: 7 cm to the flange's -y side and 5 cm out from the flange face, its optical axis
#: tilted 10 deg towards the flange axis (it crosses the flange's z axis 0.447 m out
#: from the flange face).  ViSP's eMc; models/README.md has the matrix.
X_FLANGE_CAMERA = RigidTransform(RollPitchYaw(*CAMERA_MOUNT_RPY), np.array(CAMERA_MOUNT_XYZ))

#: A configuration (rad) with the camera 0.40 m straight above the table centre,
#: p_WC = (0.55, 0, 0.60), looking down (z_C = -z_W), image right = -y_W, image
#: down = -x_W (towards the arm); elbow up.  Base welded at identity.
Q_OVER_TABLE = np.array([2.844321787, -1.647076134, 1.302910078,
                         -1.393652808, -1.519910757, -0.293010529])

for _a in (ARM_POSITION_UPPER, ARM_POSITION_LOWER, ARM_VELOCITY_LIMIT, ARM_EFFORT_LIMIT,
           ARM_PD_KP, ARM_PD_KD, Q_OVER_TABLE):
    _a.setflags(write=False)      # shared constants: copy before modifying
del _a

#: Workcell (models/floor_table.sdf), world frame, m.  Floor top at z = 0.
TABLE_TOP_Z = 0.20
TABLE_CENTER_XY = (0.55, 0.0)
TABLE_TOP_SIZE = (0.60, 0.80, 0.04)     # x, y, thickness


def models_dir() -> Path:
    """Directory holding the model files (``ur5e_class.urdf``, ``floor_table.sdf``).

    Looked up, first hit wins: ``$DRAKE_VS_MODELS`` if set; ``drake_vs/models/``
    (the models shipped inside the package); ``<repo>/models/`` next to the package
    (a source checkout or an editable install); ``<sys.prefix>/share/drake-vs/models``
    (installed as data files).  Raises ``FileNotFoundError`` if none has the arm.
    """
    here = Path(__file__).resolve().parents[1]     # the drake_vs package
    candidates = []
    env = os.environ.get("DRAKE_VS_MODELS")
    if env:
        candidates.append(Path(env))
    candidates += [
        here / "models",
        here.parent / "models",
        Path(sys.prefix) / "share" / "drake-vs" / "models",
    ]
    for c in candidates:
        if (c / ARM_URDF).is_file():
            return c
    raise FileNotFoundError(
        f"drake_vs model files ({ARM_URDF}) not found; looked in: "
        + ", ".join(str(c) for c in candidates))


def arm_urdf_path() -> Path:
    """Path of the arm's URDF."""
    return models_dir() / ARM_URDF


def floor_table_sdf_path() -> Path:
    """Path of the floor-and-table SDFormat file."""
    return models_dir() / FLOOR_TABLE_SDF


def add_arm(plant: MultibodyPlant, parser: Optional[Parser] = None,
            X_WB: Optional[RigidTransform] = None, pd_gains: bool = False) -> ModelInstanceIndex:
    """Add the arm to an un-finalised ``plant`` and weld ``base_link`` at ``X_WB``.

    ``parser``: a ``Parser`` on ``plant`` (e.g. with a model-name prefix or
    auto-renaming, to add two arms); default ``Parser(plant)``, which registers
    geometry with the plant's SceneGraph if it has one.  ``X_WB``: pose of
    ``base_link`` in the world (default identity).  Returns the model instance
    (named ``ur5e_class`` unless the parser renames it).

    ``pd_gains``: also load the URDF's built-in PD gains (:data:`ARM_PD_KP`,
    :data:`ARM_PD_KD`, ``drake:controller_gains``).  Off by default, so that the
    actuation input port drives the arm by torque (e.g. from an
    ``InverseDynamicsController``): in Drake 1.51.1 with the default SAP-based
    discrete solver (kLagged, also kSap), a PD-gained actuator whose instance's
    ``desired_state`` port is left unconnected *ignores its actuation input* (the
    arm falls), although Drake documents a disarmed PD as having no effect.  For PD
    control pass ``pd_gains=True`` -- or set gains yourself after ``Finalize()``
    with ``set_controller_gains`` (that works on an arm loaded without them) -- and
    connect ``plant.get_desired_state_input_port(arm)``; the actuation input is then
    added to the PD torque (e.g. gravity compensation).
    """
    if parser is None:
        parser = Parser(plant)
    instances = parse_model(parser, arm_urdf_path(), pd_gains=pd_gains)
    if len(instances) != 1:
        raise RuntimeError(f"{ARM_URDF} should hold one model, got {len(instances)}")
    arm = instances[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_FRAME, arm),
                     X_WB if X_WB is not None else RigidTransform())
    return arm


def resolve_model_path(model: str) -> Path:
    """The model file ``model`` names: an absolute path, or one relative to
    :func:`models_dir`.  Raises ``ValueError`` if there is no such file or it is
    neither URDF nor SDFormat."""
    path = Path(model)
    if not path.is_absolute():
        path = models_dir() / path
    if path.suffix.lower() not in (".urdf", ".sdf"):
        raise ValueError(f"robot model '{model}': need a .urdf or .sdf file")
    if not path.is_file():
        raise ValueError(f"robot model '{model}': no such file ({path})")
    return path


_CONTROLLER_GAINS = re.compile(r"<drake:controller_gains\b[^>]*/>")
#: collision elements (URDF and SDFormat: ``<collision>``, never nested)
_COLLISION = re.compile(r"<collision\b[^>]*/>|<collision\b.*?</collision>", re.S)
#: a file reference: URDF ``filename="..."``, SDFormat ``<uri>...</uri>``
_FILE_REFERENCE = re.compile(r'(filename\s*=\s*")([^"]*)(")|(<uri>\s*)([^<]*?)(\s*</uri>)')


def parse_model(parser: Parser, path: Path, *, pd_gains: bool = True, collision: bool = True) -> list:
    """The model instances ``parser`` adds from file ``path``, as :func:`model_text` gives it
    (the file itself when nothing is taken out)."""
    text = model_text(path, pd_gains=pd_gains, collision=collision)
    if text is None:
        return parser.AddModels(str(path))
    return parser.AddModelsFromString(text, Path(path).suffix.lower().lstrip("."))


def model_text(path: Path, *, pd_gains: bool = True, collision: bool = True) -> str | None:
    """The text of model file ``path`` to parse, or None to parse the file as it is: without
    its ``drake:controller_gains`` unless ``pd_gains``, without its collision geometry
    unless ``collision`` (a scenario without contact: the discrete plant then makes no
    contact query, which would push every geometry pose to the renderer at every step).
    The text is parsed from a string, so its relative file references (meshes) are made
    absolute against the file's folder."""
    text = Path(path).read_text()
    changed = text
    if not pd_gains:
        changed = _CONTROLLER_GAINS.sub("", changed)
    if not collision:
        changed = _COLLISION.sub("", changed)
    if changed == text:
        return None
    folder = Path(path).resolve().parent

    def absolute(m):
        head, ref, tail = (m.group(1), m.group(2), m.group(3)) if m.group(1) else (m.group(4), m.group(5), m.group(6))
        if "://" in ref or os.path.isabs(ref) or not ref:
            return m.group(0)
        return f"{head}{folder / ref}{tail}"
    return _FILE_REFERENCE.sub(absolute, changed)


def model_has_controller_gains(path: Path) -> bool:
    """Whether the model file declares ``drake:controller_gains`` (built-in PD gains)."""
    return _CONTROLLER_GAINS.search(Path(path).read_text()) is not None


def add_model(plant: MultibodyPlant, path: Path, parser: Optional[Parser] = None,
              X_WB: Optional[RigidTransform] = None, pd_gains: bool = False,
              collision: bool = True) -> ModelInstanceIndex:
    """Add one arm model (URDF or SDFormat file ``path``) to an un-finalised ``plant``
    and weld its root body (the one body of the model that no joint has as child) to
    the world at ``X_WB`` (default identity).

    ``pd_gains``: keep the file's ``drake:controller_gains``.  Without them (the
    default) the gains are stripped from the text before parsing -- the Drake 1.51
    workaround described in :func:`add_arm`.  ``collision``: keep the file's collision
    geometry (:func:`model_text`).  Raises ``ValueError`` if the file holds other than one
    model, or has no single root body (e.g. it welds itself to the world: then
    ``X_WB`` must be None).
    """
    path = Path(path)
    if parser is None:
        parser = Parser(plant)
    instances = parse_model(parser, path, pd_gains=pd_gains, collision=collision)
    if len(instances) != 1:
        raise ValueError(f"robot model {path.name} should hold one model, got {len(instances)}")
    arm = instances[0]
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(arm)}
    roots = [b for b in plant.GetBodyIndices(arm) if b not in children]
    if len(roots) == 1:
        plant.WeldFrames(plant.world_frame(), plant.get_body(roots[0]).body_frame(),
                         X_WB if X_WB is not None else RigidTransform())
    elif not roots and X_WB is None:
        pass                                     # the model attaches itself to the world
    else:
        raise ValueError(f"robot model {path.name}: need exactly one root body to weld to the "
                         f"world, found {[plant.get_body(b).name() for b in roots]}")
    return arm


def add_floor_table(plant: MultibodyPlant, parser: Optional[Parser] = None,
                    collision: bool = True) -> ModelInstanceIndex:
    """Add the static floor (top at z = 0) and table (top at :data:`TABLE_TOP_Z`).

    Anchored visual (+ ``collision``) boxes, no degrees of freedom; see
    ``models/README.md`` for the dimensions.  Returns the model instance.
    """
    if parser is None:
        parser = Parser(plant)
    return parse_model(parser, floor_table_sdf_path(), collision=collision)[0]


def make_arm_control_plant(time_step: float = 0.0,
                           X_WB: Optional[RigidTransform] = None) -> MultibodyPlant:
    """A finalised plant holding only the arm (no SceneGraph), for controllers.

    E.g. the model of an ``InverseDynamicsController`` or a differential-IK
    solver.  Its q, v are the arm's, in :data:`ARM_JOINT_NAMES` order; it has no
    built-in PD gains (a controller model needs none).
    """
    plant = MultibodyPlant(time_step=time_step)
    add_arm(plant, X_WB=X_WB, pd_gains=False)
    plant.Finalize()
    return plant


#: Panda-class arm (models/panda_class.urdf): Franka Emika Panda's published modified-DH
#: table (Craig: T_i = Rx(alpha_i) Tx(a_i) Rz(theta_i) Tz(d_i), theta_i = q_i), m / rad.
PANDA_DH_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
PANDA_DH_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
PANDA_DH_ALPHA = (0.0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2)
PANDA_FLANGE_D = 0.107
PANDA_MODEL_NAME = "panda_class"
PANDA_BASE_FRAME = "panda_link0"
PANDA_JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_POSITION_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_POSITION_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
PANDA_VELOCITY_LIMIT = np.array([2.175] * 4 + [2.61] * 3)
PANDA_EFFORT_LIMIT = np.array([87.0] * 4 + [12.0] * 3)
PANDA_PD_KP = np.array([2000.0, 2000.0, 1500.0, 1500.0, 200.0, 200.0, 100.0])
PANDA_PD_KD = np.array([100.0, 100.0, 60.0, 60.0, 5.0, 5.0, 2.0])
for _a in (PANDA_POSITION_LOWER, PANDA_POSITION_UPPER, PANDA_VELOCITY_LIMIT, PANDA_EFFORT_LIMIT,
           PANDA_PD_KP, PANDA_PD_KD):
    _a.setflags(write=False)
del _a


def panda_dh_forward_kinematics(q: Sequence[float]) -> np.ndarray:
    """X_{link0, flange}(q), 4x4: the product of modified-DH transforms
    T_i = Rx(alpha_i) Tx(a_i) Rz(q_i) Tz(d_i) (:data:`PANDA_DH_A`, ...) and the
    flange's Tz(:data:`PANDA_FLANGE_D`).  Plain numpy (the Panda URDF's test truth)."""
    F = np.eye(4)
    F[2, 3] = PANDA_FLANGE_D
    return _dh_chain(q, 7, PANDA_DH_D, PANDA_DH_A, PANDA_DH_ALPHA, _modified_dh) @ F


def ur5e_dh_forward_kinematics(q: Sequence[float]) -> np.ndarray:
    """X_BE(q) as a 4x4 homogeneous matrix: the flange (DH frame 6) in the base (frame 0).

    The closed-form product A_1 ... A_6 of standard DH transforms
    A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i) with the UR5e table
    (:data:`UR5E_DH_D`, :data:`UR5E_DH_A`, :data:`UR5E_DH_ALPHA`); q in rad,
    translation in m.  Plain numpy, independent of Drake (the URDF's test truth).
    """
    return _dh_chain(q, 6, UR5E_DH_D, UR5E_DH_A, UR5E_DH_ALPHA, _standard_dh)


def _standard_dh(ct, st, ca, sa, d, a):
    """A_i = Rz(q) Tz(d) Tx(a) Rx(alpha)."""
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


def _modified_dh(ct, st, ca, sa, d, a):
    """T_i = Rx(alpha) Tx(a) Rz(q) Tz(d) (Craig's modified convention)."""
    return np.array([[ct, -st, 0.0, a], [st * ca, ct * ca, -sa, -d * sa],
                     [st * sa, ct * sa, ca, d * ca], [0.0, 0.0, 0.0, 1.0]])


def _dh_chain(q, n, D, A, ALPHA, link) -> np.ndarray:
    """The product of the n link transforms ``link(cos q, sin q, cos alpha, sin alpha, d, a)``."""
    T = np.eye(4)
    for theta, d, a, alpha in zip(np.asarray(q, dtype=float).reshape(n), D, A, ALPHA):
        T = T @ link(math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha), d, a)
    return T
