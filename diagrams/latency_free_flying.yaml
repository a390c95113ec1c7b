# Near the goal, the free-flying IBVS loop with a command delay of delay_steps samples
# behaves like e[k+1] = e[k] - lambda T e[k-d] (drake_vs/core/stability.py): stable iff
# lambda T < 2 sin(pi / (2 (2d + 1))).  drake-vs analyze reads the budget and the
# bound; --sweep-gain finds where the simulated loop stops converging.
#   drake-vs analyze diagrams/latency_free_flying.yaml --out runs/latency --sweep-gain
name: latency_free_flying
description: 4-point IBVS near the goal with a delayed command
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
  translation: [0.004, -0.003, 0.76]
  theta_u_deg: [0.4, -0.3, 1.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
servo:
  scheme: !Ibvs {}
  interaction: current
  gain: !ConstantGain {value: 5.0}
  depth: !MeasuredDepth {}
stop: {max_steps: 400, pixel_error_threshold: 0.05, stop_at_threshold: true}
platform: !FreeFlying {period: 0.04, delay_steps: 1}
