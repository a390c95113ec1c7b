# IBVS whose interaction matrix uses the inverse-depth observer's estimate (De Luca, Oriolo &
# Robuffo Giordano 2008; servo.depth: !ObservedDepth) instead of the measured depth: the
# scene and start of ibvs_four_points.yaml, the first guess 2 m for every point (true
# 1.0 .. 1.04 m at the start).  The camera's own translation across the rays excites the
# observer: within 1 % of the true depths after about 7 steps (log.csv: depth_used* against
# depth*); summary.json's depth_observer gives each point's excitation (error time
# constants), the claim time and the final relative error.  Translation along a point's ray
# does not excite it (that point is then not claimed observed).
#   drake-vs run diagrams/depth_observer.yaml --out runs/depth_observer
name: depth_observer
description: 4-point IBVS with observed depths from a 2 m first guess, lambda 0.5, T 40 ms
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
  depth: !ObservedDepth {gain: 20.0, gamma: 1.0e+5, initial: 2.0, min_time_constants: 5.0}
stop: {max_steps: 300, error_threshold: 0.002, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
