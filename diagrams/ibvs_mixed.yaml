# A task of mixed features (servo.scheme: !Features): two of the square's corners as image
# points, its four edges as image lines (rho, theta) and a printed disc of 5 cm radius at its
# centre as an ellipse, stacked with per-feature weights into the one law (weighted least
# squares).  The start is the classic 4-point example's.  The features are evaluated from
# the camera's true pose (free-flying, pose: truth).
#   drake-vs run diagrams/ibvs_mixed.yaml --out runs/mixed
name: ibvs_mixed
description: mixed features (2 points, 4 lines, an ellipse) on the 4-point start, lambda 0.5, T 40 ms, 450 steps
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:
  - [-0.1, -0.1, 0.0]
  - [0.1, -0.1, 0.0]
  - [0.1, 0.1, 0.0]
  - [-0.1, 0.1, 0.0]
initial: !ObjectInCamera
  translation: [0.15, -0.1, 1.0]
  theta_u_deg: [10.0, -10.0, 50.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
  theta_u_deg: [0.0, 0.0, 0.0]
servo:
  scheme: !Features
    features:
    - !Points {indices: [0, 2], weight: 1.0}
    - !Lines {weight: 1.0}
    - !Ellipse {center: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], radius: 0.05, weight: 2.0}
  interaction: current
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 450, pixel_error_threshold: 0.5}
platform: !FreeFlying {period: 0.04}
