# Tracking a moving target with the free-flying camera: the 4-point square moves at
# constant velocity (2 cm/s along x; for the sinusoidal case set
# target.motion.amplitude and frequency_hz).  Plain IBVS lags by about v / lambda;
# feed-forward of the target's image motion (!GivenFeedforward, or !EstimatedFeedforward from the image)
# removes the lag.  The log's pixel_error_norm is the tracking error.
#   drake-vs run diagrams/moving_target.yaml --set 'servo.feedforward=!EstimatedFeedforward {}' --out runs/ff
name: moving_target
description: constant-velocity target, IBVS with optional feed-forward
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:
  - [-0.1, -0.1, 0.0]
  - [0.1, -0.1, 0.0]
  - [0.1, 0.1, 0.0]
  - [-0.1, 0.1, 0.0]
  X_WO:
    translation: [0.0, 0.0, 0.0]
  motion:
    velocity: [0.02, 0.0, 0.0]
    amplitude: [0.0, 0.0, 0.0]
    frequency_hz: 0.0
initial: !ObjectInCamera
  translation: [0.02, -0.01, 0.8]
  theta_u_deg: [2.0, -2.0, 5.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
servo:
  scheme: !Ibvs {}
  interaction: current
  gain: !ConstantGain {value: 1.0}
  depth: !MeasuredDepth {}
stop: {max_steps: 400, pixel_error_threshold: 1.0, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
