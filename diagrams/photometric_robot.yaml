# Eye-in-hand photometric VS: the UR5e-class arm servos its 30 Hz flange camera (320x240,
# fx = fy = 300 px) to a textured panel (0.6 x 0.43 m, our 1/f noise texture) lying on the
# table where eye_in_hand_ibvs has its tag, on the grey images Drake renders; no feature
# is extracted.  The goal view is the camera 0.40 m above the panel (goal.q of
# eye_in_hand_ibvs); the arm starts 1.5 cm and 2.5 deg away (from 3.8 cm and 6.2 deg, lambda
# 10-30, it did not converge in 150-300 steps).  Levenberg-Marquardt with L
# at the desired image; the arm loop (hand-eye, joint-velocity resolution, 1 kHz plant)
# is the point diagrams'.
#   drake-vs run diagrams/photometric_robot.yaml --out runs/photometric_robot
name: photometric_robot
description: eye-in-hand photometric VS of a textured panel, rendered grey images in the loop, 1 kHz arm
camera: {width: 320, height: 240, fx: 300.0, fy: 300.0, cx: 159.5, cy: 119.5}
target:
  texture: {size: [0.6, 0.43]}
  X_WO:
    translation: [0.55, 0.0, 0.2005]
    theta_u_deg: [127.279221, -127.279221, 0.0]
initial: !Joints
  q: [2.864322, -1.659076, 1.32291, -1.381653, -1.499911, -0.245011]
goal: !Joints
  q: [2.844321787, -1.647076134, 1.302910078, -1.393652808, -1.519910757, -0.293010529]
servo:
  scheme: !Photometric {border: 10, depth: 0.4}
  interaction: desired
  gain: !ConstantGain {value: 15.0}
  inverse: !LevenbergMarquardt {mu: 0.01}
stop: {max_steps: 240, image_error_threshold: 1.0, stop_at_threshold: false}
platform: !Robot
  plant_period: 0.001
  controller: !InverseDynamicsGains {kp: 100000.0, kd: 632.0}
  resolution: !JacobianDls {damping: 0.01}
  command_timeout: 0.2
  sensor: {fps: 30.0, capture_offset: 0.0, output_delay: 0.01, processing_delay: 0.005, roi_margin: null}
  meshcat: true
