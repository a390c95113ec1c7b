"""Design of diagrams/eye_in_hand_moments.yaml and eye_in_hand_mixed.yaml: the goal view
and the starts, by inverse kinematics.

The tag lies where diagrams/eye_in_hand_ibvs.yaml has it; the printed plate (target.plate)
is beside it, its centre at (0.135, 0) in the tag frame O.  The goal camera looks straight
down on the point (0.07, 0) of O (between the tag and the plate) from 0.45 m, the scene
turned by 60 deg from upright (see GOAL_TURN).  The moments start is the goal turned by 170 deg about the
optical axis and moved a little; the mixed start is 25 deg and about 8 cm away.  Run:
python diagrams/design_eye_in_hand_features.py and paste the printed values into the scenarios.
"""
import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from drake_vs.core import se3
from drake_vs.diagrams.station import CAMERA_FRAME, RobotConfig, camera_pose_at, make_control_plant

TAG_X_WO = se3.pose([0.55, 0.0, 0.2005], np.radians([0.0, 0.0, -90.0]))
X_CdO_UPRIGHT = RigidTransform(RotationMatrix.MakeXRotation(math.pi), [-0.09, 0.0, 0.40])
#: the goal view is turned by -60 deg about the optical axis: the arm turns the camera from
#: -120 to +140 deg about it (from the upright view) before its elbow straightens, so the start
#: at +170 deg from the goal (+110 from upright) is reachable
GOAL_TURN = se3.pose([0.0, 0.0, 0.0], np.radians([0.0, 0.0, -60.0]))
X_CdO = (X_CdO_UPRIGHT.inverse() @ GOAL_TURN).inverse()
Q_GUESS = [2.844321787, -1.647076134, 1.302910078, -1.393652808, -1.519910757, -0.293010529]
STARTS = {"moments": se3.pose([0.01, -0.01, -0.04], np.radians([0.0, 0.0, 170.0])),
          "mixed": se3.pose([0.03, 0.02, -0.06], np.radians([6.0, -6.0, 22.0]))}
ROBOT = RobotConfig()


def solve(plant, X_WC, q_guess):
    C = plant.GetFrameByName(CAMERA_FRAME)
    ik = InverseKinematics(plant)
    ik.AddPositionConstraint(C, np.zeros(3), plant.world_frame(), X_WC.translation() - 1e-5,
                             X_WC.translation() + 1e-5)
    ik.AddOrientationConstraint(C, RotationMatrix(), plant.world_frame(), X_WC.rotation(), 1e-5)
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(len(q_guess)), q_guess, ik.q())
    prog.SetInitialGuess(ik.q(), q_guess)
    result = Solve(prog)
    assert result.is_success(), result.get_solution_result()
    return result.GetSolution(ik.q())


def main():
    plant = make_control_plant(ROBOT)
    X_goal = TAG_X_WO @ X_CdO.inverse()
    q_goal = solve(plant, X_goal, np.array(Q_GUESS))
    print("goal.q:", np.round(q_goal, 9).tolist())
    X_WO_check = camera_pose_at(ROBOT, q_goal).inverse() @ TAG_X_WO
    print("goal X_CO:", np.round(X_WO_check.translation(), 5).tolist(),
          np.round(np.degrees(se3.theta_u(X_WO_check.rotation())), 3).tolist())
    for name, delta in STARTS.items():
        q0 = np.array(q_goal)         # continuation: the start reached in 20 steps from the goal
        p, thu = delta.translation(), se3.theta_u(delta.rotation())
        for k in range(1, 21):
            q0 = solve(plant, X_goal @ se3.pose(k / 20.0 * p, k / 20.0 * thu), q0)
        dp, dr = se3.pose_error(camera_pose_at(ROBOT, q0), X_goal)
        print(f"{name} initial.q:", np.round(q0, 6).tolist(), f"({dp * 100:.1f} cm, {math.degrees(dr):.1f} deg)")


if __name__ == "__main__":
    main()
