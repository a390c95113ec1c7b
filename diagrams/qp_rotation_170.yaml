# Constrained IBVS (drake_vs/core/constrained.py): the 4-point square turned by 170 deg
# about the optical axis (Chaumette 1998's retreat case) with the law solved as a QP each
# frame, min ||L u + lambda e||^2, under a depth bound (no target point farther than 1.0 m:
# Z + T dZ/dt <= 1.0, one step ahead) and visibility (every point 20 px inside the image).
# Plain IBVS retreats to 9.4 m (8.66 m farther than the start, a 17.3 m camera path); the
# QP keeps the depth within 0.750 .. 1.000 m (path 0.50 m) and converges, 0.5 px at step
# 426 (plain IBVS: step 351); the depth rows are active on 124 steps, no step softened,
# the solve 0.17 ms median (OSQP).
#   drake-vs compare diagrams/qp_rotation_170.yaml --schemes ibvs,qp --failures-are-data --out runs/qp_rot170
name: qp_rotation_170
description: IBVS as a QP with a depth bound and visibility, 170 deg about the optical axis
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
  translation: [0.0, 0.0, 0.75]
  theta_u_deg: [0.0, 0.0, 170.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
servo:
  scheme: !QpServo {scheme: !Ibvs {}, margin_px: 20, max_depth: 1.0}
  interaction: current
  gain: !ConstantGain {value: 0.5}
  depth: !MeasuredDepth {}
stop: {max_steps: 1000, pixel_error_threshold: 0.5, stop_at_threshold: true, depth_limit_factor: 20.0}
platform: !FreeFlying {period: 0.04}
