# The eye-in-hand arm of eye_in_hand_ibvs.yaml tracking a tag that slides over the
# table at 1.1 cm/s (the tag moves on its own SceneGraph frame and is rendered where it
# is).  Plain IBVS lags the tag by ~v/lambda; servo.feedforward: !GivenFeedforward adds the tag's
# own image motion (given) and removes the lag.  The log's pixel_error_norm is the
# tracking error.
#   drake-vs run diagrams/moving_tag.yaml --set 'servo.feedforward=!GivenFeedforward {}'
name: moving_tag
description: eye-in-hand tracking of a tag moving at constant velocity
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.1}
  X_WO:
    translation: [0.55, 0.0, 0.2005]
    theta_u_deg: [0.0, 0.0, -90.0]
  motion:
    velocity: [0.01, 0.005, 0.0]
    amplitude: [0.0, 0.0, 0.0]
    frequency_hz: 0.0
initial: !Joints
  q: [2.820022, -1.631548, 1.087002, -1.292759, -1.475705, 0.121669]
goal: !Joints
  q: [2.844321787, -1.647076134, 1.302910078, -1.393652808, -1.519910757, -0.293010529]
servo:
  scheme: !Ibvs {}
  interaction: current
  gain: !ConstantGain {value: 1.0}
  depth: !MeasuredDepth {}
stop: {max_steps: 240, pixel_error_threshold: 2.0, stop_at_threshold: false}
platform: !Robot
  plant_period: 0.001
  controller: !InverseDynamicsGains {kp: 100000.0, kd: 632.0}
  resolution: !JacobianDls {damping: 0.01}
  hand_eye_error:
    translation: [0.0, 0.0, 0.0]
    theta_u_deg: [0.0, 0.0, 0.0]
  command_timeout: 0.2
  sensor: {fps: 30.0, capture_offset: 0.0, output_delay: 0.01, processing_delay: 0.005}
  meshcat: false
