# Learned pose regression VS (Bateux et al. 2018) on photometric_plane's scene: a small CNN
# on the stacked current and desired grey regions (220 x 300 px, pooled by 4, standardised
# per image) regresses the pose of the desired camera in the current one, less its output
# for the desired image itself; the PBVS law servoes it to zero.  The model
# is trained for this camera and scene by the first command (views within +/- 5 cm and
# +/- 5 deg of the goal, light, noise and occluder augmentations, seeded, cached), then run:
#   drake-vs train diagrams/learned_pose_plane.yaml --kind pose --out runs/learned_pose_model
#   drake-vs run diagrams/learned_pose_plane.yaml --out runs/learned_pose
# exit code: 1 -- the regressor trained by that command does not converge: at this 20 deg
# field of view a sideways translation and a rotation shift the image alike, the network
# tells them apart poorly and the loop drifts along that direction (docs/learned.md:
# measured correlations and final errors).
name: learned_pose_plane
description: learned pose regressor + PBVS on the textured plane, 320x240, a start 3 cm / 5 deg off
camera: {width: 320, height: 240, fx: 870.0, fy: 870.0, cx: 160.0, cy: 120.0}
target:
  texture: {size: [0.6, 0.43]}
initial: !CameraInWorld
  translation: [0.02, -0.015, -0.97]
  theta_u_deg: [2.0, -3.0, 4.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 1.0]
servo:
  scheme: !LearnedPose {model: runs/learned_pose_model, border: 10}
  interaction: current
  gain: !ConstantGain {value: 1.0}
stop: {max_steps: 200, image_error_threshold: 1.0, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
