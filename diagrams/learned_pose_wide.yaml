# The learned pose regressor where it works: the same textured plane seen by the robot's
# wide camera (photometric_robot.yaml's: 320x240, fx = fy = 300 px, a 56 deg field of view),
# the goal 0.4 m ahead, free-flying.  With this view a sideways translation and a rotation
# change the image differently enough for the network to tell them apart (docs/learned.md).  Converged: the RMS image error below 5 grey levels (about 2 mm from the goal
# at this view: the regressor ends within a few mm, not at photometric VS's micrometres).
# Trained within +/- 2 cm and +/- 5 deg of the goal, then run:
#   drake-vs train diagrams/learned_pose_wide.yaml --kind pose --translation 0.02 --out runs/learned_pose_wide_model
#   drake-vs run diagrams/learned_pose_wide.yaml --out runs/learned_pose_wide
name: learned_pose_wide
description: learned pose regressor + PBVS on the textured plane with a 56 deg camera, a start 1.3 cm / 3 deg off
camera: {width: 320, height: 240, fx: 300.0, fy: 300.0, cx: 159.5, cy: 119.5}
target:
  texture: {size: [0.6, 0.43]}
initial: !CameraInWorld
  translation: [0.008, -0.006, -0.392]
  theta_u_deg: [1.5, -2.0, 2.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.4]
servo:
  scheme: !LearnedPose {model: runs/learned_pose_wide_model, border: 10}
  interaction: current
  gain: !ConstantGain {value: 1.0}
stop: {max_steps: 200, image_error_threshold: 5.0, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
