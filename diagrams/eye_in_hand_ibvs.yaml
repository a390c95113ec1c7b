# Eye-in-hand IBVS on a UR5e-class arm (models/): a 640x480 RGB-D camera at 30 Hz on
# the flange, an AprilTag (tag36h11, 10 cm) flat on the table.  The goal view is
# taught at goal.q (camera 0.40 m above the tag); the arm starts 9.7 cm and 25.5 deg
# away (values from diagrams/design_eye_in_hand.py).  Plant and joint loop at 1 kHz.
#   drake-vs run diagrams/eye_in_hand_ibvs.yaml --out runs/demo
name: eye_in_hand_ibvs
description: eye-in-hand IBVS, AprilTag corners detected in Drake renders, 1 kHz arm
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
  scheme: !Ibvs {}
  interaction: current
  gain: !ConstantGain {value: 1.0}
  depth: !MeasuredDepth {}
stop: {max_steps: 300, pixel_error_threshold: 2.0, stop_at_threshold: false}
platform: !Robot
  plant_period: 0.001
  controller: !InverseDynamicsGains {kp: 100000.0, kd: 632.0}
  resolution: !JacobianDls {damping: 0.01}
  hand_eye_error:
    translation: [0.0, 0.0, 0.0]
    theta_u_deg: [0.0, 0.0, 0.0]
  command_timeout: 0.2
  sensor: {fps: 30.0, capture_offset: 0.0, output_delay: 0.01, processing_delay: 0.005}
  meshcat: true
