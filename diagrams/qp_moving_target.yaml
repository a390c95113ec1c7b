# Constrained PBVS on a moving target (drake_vs/core/constrained.py): the start of
# pbvs_leaves_view.yaml with the square drifting at (1, 0.5) mm/s and lambda = 1 1/s.
# Plain PBVS takes the features out of the image; the QP law -- min ||L u + lambda e||^2
# under visibility rows keeping every point 20 px inside, one step ahead -- keeps the
# smallest border distance at 20.08 px and tracks: within the 3 px threshold from step 143,
# 1.19 px RMS per point over the last 2 s, the lag 1.0 s (1 / lambda: no feed-forward; with
# servo.feedforward the QP takes the target's image motion into its cost and its rows).
# The rows are active on 12 steps, none softened, the solve 0.15 ms median (OSQP).
#   drake-vs compare diagrams/qp_moving_target.yaml --schemes pbvs,qp,ibvs --failures-are-data --out runs/qp_moving
name: qp_moving_target
description: PBVS as a QP with visibility rows tracks a drifting target where plain PBVS loses it
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:
  - [-0.1, -0.1, 0.0]
  - [0.1, -0.1, 0.0]
  - [0.1, 0.1, 0.0]
  - [-0.1, 0.1, 0.0]
  motion: {velocity: [0.001, 0.0005, 0.0], amplitude: [0.0, 0.0, 0.0], frequency_hz: 0.0}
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
  gain: !ConstantGain {value: 1.0}
stop: {max_steps: 500, pixel_error_threshold: 3.0, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
