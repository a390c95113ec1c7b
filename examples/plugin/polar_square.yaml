# The classic 4-point start with the square's corners servoed in polar coordinates
# (rho, theta) -- a feature drake-vs does not ship, from this example plugin.  Install the
# plugin beside drake-vs, then run it:
#   pip install examples/plugin
#   drake-vs run examples/plugin/polar_square.yaml --out runs/polar_square
name: polar_square
description: 4 corners as polar image points (rho, theta), the 4-point start, lambda 0.5, T 40 ms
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
servo:
  scheme: !Features
    features:
    - !PolarPoint {point: [-0.1, -0.1, 0.0]}
    - !PolarPoint {point: [0.1, -0.1, 0.0]}
    - !PolarPoint {point: [0.1, 0.1, 0.0]}
    - !PolarPoint {point: [-0.1, 0.1, 0.0]}
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 400, pixel_error_threshold: 0.5}
platform: !FreeFlying {period: 0.04}
