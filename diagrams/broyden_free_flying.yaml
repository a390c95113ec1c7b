# Uncalibrated IBVS (Broyden): the law knows no intrinsics and no depth; it servos the
# pixels of 4 points with a Jacobian it estimates online, starting here from 0.7 times the
# true pixel interaction matrix at the start (servo.scheme.model_scale) and correcting it
# from every measured motion (beta 1).  The same 20 cm square and start as
# ibvs_four_points.yaml, a smaller rotation; lambda T = 0.3 per step.  It reaches < 1 px in
# 15 steps (summary.json: steps_to_threshold; log.csv: pixel_error_norm, broyden_updates,
# jacobian_error = ||J - J_true|| / ||J_true||, 0.30 at the start).
#   drake-vs run diagrams/broyden_free_flying.yaml --out runs/broyden_free_flying
name: broyden_free_flying
description: Broyden-updated Jacobian from 0.7x the true one, pixels only, lambda T 0.3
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
  translation: [0.1, -0.05, 0.9]
  theta_u_deg: [5.0, -5.0, 20.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
servo:
  scheme: !Broyden {beta: 1.0, min_motion: 1.0e-6, init: model, model_scale: 0.7}
  gain: !ConstantGain {value: 3.0}
  inverse: !PseudoInverse {rcond: 1.0e-06}
stop: {max_steps: 100, pixel_error_threshold: 1.0, stop_at_threshold: false}
platform: !FreeFlying {period: 0.1}
