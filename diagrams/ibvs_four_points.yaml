# The classic 4-point IBVS example (as in ViSP's tutorial): a 20 cm square target,
# the camera starts 1 m away, offset and rotated, and must reach the view from
# 0.75 m straight ahead.  Current interaction matrix, true depth.
name: ibvs_four_points
description: 4 coplanar points, goal pose 0.75 m ahead, lambda 0.5, T 40 ms, 300 steps
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:                      # object frame O, m
    - [-0.1, -0.1, 0.0]
    - [ 0.1, -0.1, 0.0]
    - [ 0.1,  0.1, 0.0]
    - [-0.1,  0.1, 0.0]
  X_WO: {translation: [0.0, 0.0, 0.0]}          # object at the world origin
initial:
  cMo: {translation: [0.15, -0.1, 1.0], theta_u_deg: [10.0, -10.0, 50.0]}
goal:
  cdMo: {translation: [0.0, 0.0, 0.75]}         # object 0.75 m straight ahead
servo:
  interaction: current         # current | desired | mean
  units: normalized            # normalized | pixels
  gain: {value: 0.5}           # 1/s
  inverse: {method: pinv, rcond: 1.0e-6}
  depth: {mode: "true"}        # true | constant | estimated
period: 0.04                   # s
stop:
  max_steps: 300
  error_threshold: 0.002       # ||s - s*|| in normalised units: "converged"
  stop_at_threshold: false     # run all 300 steps
