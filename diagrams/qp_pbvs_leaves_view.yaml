# Constrained PBVS (drake_vs/core/constrained.py): the start of pbvs_leaves_view.yaml, where
# PBVS's straight 3-D path takes the features out of the image at step 27, with the law
# solved as a QP each frame -- min ||L u + lambda e||^2 under visibility rows keeping every
# target point 20 px inside the image one step ahead (x + T L_x u within the image less
# the margin).  It converges (0.5 px at step 368) with the smallest border distance
# 20.02 px over the run; the rows are active on 24 steps, none softened, the solve 0.17 ms
# median (OSQP).  IBVS (step 331, path 0.87 m) keeps the points in too but retreats.
#   drake-vs compare diagrams/qp_pbvs_leaves_view.yaml --schemes pbvs,qp,ibvs --failures-are-data --out runs/qp_leaves
name: qp_pbvs_leaves_view
description: PBVS as a QP with visibility rows keeps the target in view where plain PBVS loses it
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
  translation: [-0.115, -0.064, 1.059]
  theta_u_deg: [-0.4, 22.7, -81.6]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
servo:
  scheme: !QpServo {scheme: !Pbvs {form: cdtc, pose: pnp}, margin_px: 20}
  interaction: current
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 600, pixel_error_threshold: 0.5, stop_at_threshold: true}
platform: !FreeFlying {period: 0.04}
