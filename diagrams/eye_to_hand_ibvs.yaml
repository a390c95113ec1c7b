# Eye-to-hand IBVS on the UR5e-class arm (models/): a 640x480 RGB-D camera at 30 Hz fixed on
# a stand 1.15 m out in front of the arm, 0.55 m up, looking back at the workspace; an
# AprilTag (tag36h11, 10 cm) on the flange, 6 cm out, facing away from it.  The goal is the
# tag 0.50 m in front of the camera, head-on and upright (cdMo); the arm starts with the tag
# 10 cm and 19.7 deg away (values from diagrams/design_eye_to_hand.py).  The law's twist is
# the camera's relative to the tag; the tag is moved with minus that twist through the fixed
# camera's pose and the arm's kinematics (drake_vs/core/eye_to_hand.py).  It converges:
# under 1 px RMS, the tag within 2 mm / 0.5 deg of the goal pose.
#   drake-vs run diagrams/eye_to_hand_ibvs.yaml --out runs/eye_to_hand
name: eye_to_hand_ibvs
description: eye-to-hand IBVS, a fixed camera watching an AprilTag on the flange, 1 kHz arm
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.1}
initial: !Joints
  q: [3.064371, -1.086885, 0.82939, 0.452791, 1.683406, 0.214225]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.5]
  theta_u_deg: [180.0, 0.0, 0.0]
servo:
  scheme: !Ibvs {}
  interaction: current
  gain: !ConstantGain {value: 1.0}
  depth: !MeasuredDepth {}
stop: {max_steps: 240, pixel_error_threshold: 2.0, stop_at_threshold: false}
platform: !Robot
  plant_period: 0.001
  controller: !InverseDynamicsGains {kp: 100000.0, kd: 632.0}
  resolution: !JacobianDls {damping: 0.01}
  command_timeout: 0.2
  sensor: {fps: 30.0, capture_offset: 0.0, output_delay: 0.01, processing_delay: 0.005}
  meshcat: false
  eye_to_hand:
    camera_pose:
      translation: [1.15, 0.0, 0.55]
      theta_u_deg: [-69.282032, -69.282032, 69.282032]
    camera_pose_error:
      translation: [0.0, 0.0, 0.0]
      theta_u_deg: [0.0, 0.0, 0.0]
    tag_mount:
      translation: [0.0, 0.0, 0.06]
      theta_u_deg: [0.0, 0.0, 0.0]
