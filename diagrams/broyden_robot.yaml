# Uncalibrated (Broyden) IBVS on the UR5e-class arm of eye_in_hand_ibvs.yaml, with a
# wrong model: the law's intrinsics 20 % off (fx = fy = 720 px, true 600) and the
# hand-eye estimate 10 deg off.  The Broyden law uses neither: it explores each joint
# (+/- 0.01 rad, central differences), then servos the tag's pixels to the goal image with
# joint velocities and a Jacobian updated from every measured motion: 0.056 px, 1.5 mm /
# 0.21 deg from the true goal pose.  The calibrated IBVS with the same wrong model (its
# goal computed from the goal pose through the model, desired: computed) converges in its
# own view (0.04 px) but ends 42.6 px / 67 mm off the true goal.  (With desired: taught,
# the goal image, that IBVS converges too: a wrong model alone does not stop IBVS here.)
# compare writes one folder per scheme (broyden/, ibvs/: log.csv, summary.json):
#   drake-vs compare diagrams/broyden_robot.yaml --schemes broyden,ibvs --failures-are-data --out runs/broyden_robot
name: broyden_robot
description: Broyden IBVS in joint space vs. calibrated IBVS, intrinsics 20 % and hand-eye 10 deg wrong
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.1}
  X_WO:
    translation: [0.55, 0.0, 0.2005]
    theta_u_deg: [0.0, 0.0, -90.0]
initial: !Joints
  q: [2.820022, -1.631548, 1.087002, -1.292759, -1.475705, 0.121669]
goal: !Joints
  q: [2.844321787, -1.647076134, 1.302910078, -1.393652808, -1.519910757, -0.293010529]
servo:
  scheme: !Broyden {beta: 1.0, min_motion: 1.0e-4, init: explore, explore_step: 0.01}
  gain: !ConstantGain {value: 2.0}
  camera_model: {fx: 720.0, fy: 720.0, desired: computed}
stop: {max_steps: 240, pixel_error_threshold: 2.0, stop_at_threshold: false}
platform: !Robot
  plant_period: 0.001
  controller: !InverseDynamicsGains {kp: 100000.0, kd: 632.0}
  resolution: !JacobianDls {damping: 0.01}
  hand_eye_error:
    translation: [0.0, 0.0, 0.0]
    theta_u_deg: [0.0, 10.0, 0.0]
  command_timeout: 0.2
  sensor: {fps: 30.0, capture_offset: 0.0, output_delay: 0.01, processing_delay: 0.005}
  meshcat: false
