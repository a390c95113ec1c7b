# The classic 4-point IBVS example (as in ViSP's tutorial): a 20 cm square target,
# the camera starts 1 m away, offset and rotated, and must reach the view from
# 0.75 m straight ahead.  Current interaction matrix, true depth.
#   drake-vs run diagrams/ibvs_four_points.yaml --out runs/four_points
name: ibvs_four_points
description: 4 coplanar points, goal pose 0.75 m ahead, lambda 0.5, T 40 ms, 300 steps
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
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
