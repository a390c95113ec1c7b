# Goal given in pixels (as in Corke's Robotics, Vision & Control IBVS example):
# a 1000x1000 camera, f = 800 px, a 0.5 m square 3 m ahead in the world; the
# camera starts at (1, 1, -3), rotated 0.6 rad about its optical axis.
#   drake-vs run diagrams/ibvs_pixels.yaml --out runs/pixels
name: ibvs_pixels
description: desired pixels, lambda 0.08 per step (T = 1 s), stop below 0.5 px
camera: {width: 1000, height: 1000, fx: 800.0, fy: 800.0, cx: 500.0, cy: 500.0}
target:
  points:
  - [-0.25, -0.25, 0.0]
  - [-0.25, 0.25, 0.0]
  - [0.25, 0.25, 0.0]
  - [0.25, -0.25, 0.0]
  X_WO:
    translation: [0.0, 0.0, 3.0]
initial: !CameraInWorld
  translation: [1.0, 1.0, -3.0]
  theta_u_deg: [0.0, 0.0, 34.37746770784939]
goal: !Pixels
  pixels:
  - [300, 300]
  - [300, 700]
  - [700, 700]
  - [700, 300]
servo:
  scheme: !Ibvs {}
  interaction: current
  units: pixels
  gain: !ConstantGain {value: 0.08}
  depth: !MeasuredDepth {}
stop: {max_steps: 500, pixel_error_threshold: 0.5, stop_at_threshold: true}
platform: !FreeFlying {period: 1.0}
