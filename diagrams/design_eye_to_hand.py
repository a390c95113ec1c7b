"""Design of diagrams/eye_to_hand_ibvs.yaml: where the fixed camera stands and where the arm starts.

The camera stands beyond the table (X_WC below: 1.15 m out along the world x, 0.55 m up,
looking back at the arm along -x, level).  The goal is the tag 0.50 m in front of it,
head-on and upright (cdMo: R_CO = diag(1, -1, -1)).  The start is the goal tag pose
moved by DELTA (in the goal tag frame; about 10 cm and 20 deg), reached by inverse
kinematics near an elbow-up configuration; the goal joints too (for reference).  Run:
    python diagrams/design_eye_to_hand.py
and paste the printed values into the scenario.
"""
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from drake_vs.core import se3
from drake_vs.core.se3 import Pose
from drake_vs.diagrams.station import TAG_FRAME, EyeToHandConfig, RobotConfig, make_control_plant

R_WC = RotationMatrix(np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]))
X_WC = RigidTransform(R_WC, [1.15, 0.0, 0.55])
X_CdO = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.0, 0.0, 0.50])
DELTA = se3.pose([0.06, -0.04, 0.07], np.radians([10.0, -12.0, 12.0]))     # in the goal tag frame
Q_GUESS = np.array([np.pi, -1.2, 1.6, -0.4, 1.5708, 0.0])      # elbow up, reaching along +x


def pose_block(X: RigidTransform) -> Pose:
    return Pose(translation=[round(float(v), 6) for v in X.translation()],
                theta_u_deg=[round(float(v), 6) for v in np.degrees(se3.theta_u(X.rotation()))])


ROBOT = RobotConfig(eye_to_hand=EyeToHandConfig(camera_pose=pose_block(X_WC)))


def solve(plant, X_WT: RigidTransform, guess) -> np.ndarray:
    T = plant.GetFrameByName(TAG_FRAME)
    ik = InverseKinematics(plant)
    ik.AddPositionConstraint(T, np.zeros(3), plant.world_frame(), X_WT.translation() - 1e-7,
                             X_WT.translation() + 1e-7)
    ik.AddOrientationConstraint(T, RotationMatrix(), plant.world_frame(), X_WT.rotation(), 1e-7)
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(plant.num_positions()), guess, ik.q())
    prog.SetInitialGuess(ik.q(), guess)
    result = Solve(prog)
    assert result.is_success(), "no IK solution"
    return result.GetSolution(ik.q())


def main():
    plant = make_control_plant(ROBOT)
    X_WC_used = ROBOT.eye_to_hand.camera_pose.transform()
    X_WT_goal = X_WC_used @ X_CdO
    q_goal = solve(plant, X_WT_goal, Q_GUESS)
    q_start = solve(plant, X_WT_goal @ DELTA, q_goal)
    print("camera_pose:", pose_block(X_WC_used))
    print("goal (cdMo):", pose_block(X_CdO))
    print("goal q:", np.round(q_goal, 6).tolist())
    print("initial q:", np.round(q_start, 6).tolist())
    X_C0O = X_WC_used.inverse() @ X_WT_goal @ DELTA
    print("start cMo:", pose_block(X_C0O), "offset", np.linalg.norm(DELTA.translation()),
          "m", np.degrees(np.linalg.norm(se3.theta_u(DELTA.rotation()))), "deg")


if __name__ == "__main__":
    main()
