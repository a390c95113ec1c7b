# Camera calibration in simulation: the 4-point IBVS example's camera with a barrel lens
# (k1 -0.2, k2 0.05, applied to Drake's pinhole renders with cv2.remap).  The command renders
# a ChArUco board from 50 seeded views, calibrates with cv2.calibrateCameraExtended and writes
# calibration.yaml (this camera's servo.camera_model), calibration.json, views.csv and
# coverage.png (about 15 s):
#   drake-vs calibrate camera diagrams/calibrate_camera_distorted.yaml --out runs/calibrate_distorted --fix-k3
# Then servo with the calibrated model: paste the printed "--set 'servo.camera_model={...}'" into
#   drake-vs run diagrams/calibrate_camera_distorted.yaml --out runs/distorted_calibrated
# (without it the law assumes the true camera, lens included).
name: calibrate_camera_distorted
description: ibvs_four_points with a barrel lens (k1 -0.2, k2 0.05) on the true camera
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5,
         distortion: [-0.2, 0.05, 0.0, 0.0, 0.0]}
target:
  points:
  - [-0.1, -0.1, 0.0]
  - [0.1, -0.1, 0.0]
  - [0.1, 0.1, 0.0]
  - [-0.1, 0.1, 0.0]
  X_WO:
    translation: [0.0, 0.0, 0.0]
initial: !ObjectInCamera
  translation: [0.15, -0.1, 1.0]
  theta_u_deg: [10.0, -10.0, 50.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
servo:
  scheme: !Ibvs {}
  interaction: current
  units: normalized
  gain: !ConstantGain {value: 0.5}
  inverse: !PseudoInverse {rcond: 1.0e-06}
  depth: !MeasuredDepth {}
stop: {max_steps: 300, error_threshold: 0.002, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
