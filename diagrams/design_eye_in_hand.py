"""Design of diagrams/eye_in_hand_ibvs.yaml: where the tag sits and where the arm starts.

The goal view is taught at Q_OVER_TABLE (camera 0.40 m above the table centre,
looking down).  The tag lies flat on the table under it, upright in the image.
The start is the goal camera pose moved by DELTA (about 10 cm and 25 deg), reached
by inverse kinematics.  Run:  python diagrams/design_eye_in_hand.py
and paste the printed values into the scenario.
"""
import math

import numpy as np
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from pydrake.math import RotationMatrix

from drake_vs.diagrams import robot_model
from drake_vs.core import se3
from drake_vs.diagrams.station import CAMERA_FRAME, RobotConfig, camera_pose_at, make_control_plant

TAG_X_WO = se3.pose([0.55, 0.0, 0.2005], np.radians([0.0, 0.0, -90.0]))
DELTA = se3.pose([0.03, 0.02, -0.09], np.radians([6.0, -6.0, 24.0]))   # in the goal camera frame


ROBOT = RobotConfig()      # the UR5e-class arm, default camera mount


def main():
    q_goal = np.array(robot_model.Q_OVER_TABLE)
    X_goal = camera_pose_at(ROBOT, q_goal)
    plant = make_control_plant(ROBOT)           # for the inverse kinematics
    C = plant.GetFrameByName(CAMERA_FRAME)
    X_start = X_goal @ DELTA
    ik = InverseKinematics(plant)
    ik.AddPositionConstraint(C, np.zeros(3), plant.world_frame(), X_start.translation() - 1e-6,
                             X_start.translation() + 1e-6)
    ik.AddOrientationConstraint(C, RotationMatrix(), plant.world_frame(), X_start.rotation(), 1e-6)
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(6), q_goal, ik.q())
    prog.SetInitialGuess(ik.q(), q_goal)
    result = Solve(prog)
    assert result.is_success(), result.get_solution_result()
    q0 = result.GetSolution(ik.q())
    X_start_reached = camera_pose_at(ROBOT, q0)
    dp, dr = se3.pose_error(X_start_reached, X_goal)
    print("initial.q:", np.round(q0, 6).tolist())
    print("goal.q:   ", np.round(q_goal, 9).tolist())
    print(f"start offset from the goal: {dp * 100:.1f} cm, {math.degrees(dr):.1f} deg")
    from drake_vs.core.camera import CameraIntrinsics, project_points
    from drake_vs.perception.tag import tag_corners_O
    cam = CameraIntrinsics(640, 480, 600.0, 600.0, 319.5, 239.5)
    for label, X in (("start", X_start_reached), ("goal", X_goal)):
        p_W = tag_corners_O(0.1) @ TAG_X_WO.rotation().matrix().T + TAG_X_WO.translation()
        X_CW = X.inverse()
        proj = project_points(cam, p_W @ X_CW.rotation().matrix().T + X_CW.translation())
        print(f"{label} corners (px):", np.round(proj.uv, 1).tolist(),
              "min border distance", np.round(cam.border_distance(proj.uv).min(), 1))
    print("tag X_WO translation:", TAG_X_WO.translation().tolist(),
          "theta_u_deg:", np.round(np.degrees(se3.theta_u(TAG_X_WO.rotation())), 6).tolist())


if __name__ == "__main__":
    main()
