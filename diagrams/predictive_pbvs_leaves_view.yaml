# Visual predictive control (drake_vs/core/predictive.py; Allibert, Courtial & Chaumette,
# IEEE T-RO 2010) of PBVS, from the start of pbvs_leaves_view.yaml where plain PBVS takes the
# features out of the image: over a horizon of 10 servo periods the camera pose is
# integrated and the target re-projected (model: global, 2 SQP iterations of OSQP QPs), the
# error driven along (1 - lambda T)^j e, every point kept 20 px inside the image at every
# step of the horizon; the first command is applied.  It converges (0.5 px at step 368)
# with the smallest border distance 20.00 px over the run; no step softened; the solves
# take 3.6 ms median per frame here.
#   drake-vs compare diagrams/predictive_pbvs_leaves_view.yaml --schemes pbvs,predictive,qp --failures-are-data --out runs/vpc_leaves
name: predictive_pbvs_leaves_view
description: PBVS under visual predictive control (global model, N = 10) keeps the target in view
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
  scheme: !PredictiveServo {scheme: !Pbvs {form: cdtc, pose: pnp}, margin_px: 20, horizon: 10, model: global}
  interaction: current
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 600, pixel_error_threshold: 0.5, stop_at_threshold: true}
platform: !FreeFlying {period: 0.04}
