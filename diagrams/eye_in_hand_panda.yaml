# Eye-in-hand IBVS with our 7-joint Panda-class arm (models/panda_class.urdf): the same tag
# and camera as eye_in_hand_ibvs.yaml; the redundant joint is resolved by damped least
# squares with joint centering in the Jacobian's null space (platform.resolution.centering_gain).
#   drake-vs run diagrams/eye_in_hand_panda.yaml --out runs/panda
name: eye_in_hand_panda
description: 7-joint Panda-class arm, flange camera, AprilTag on the table, 30 Hz IBVS
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.1}
  X_WO:
    translation: [0.55, 0.0, 0.2005]
    theta_u_deg: [0.0, 0.0, -90.0]
initial: !Joints
  q: [-0.260062, -0.344106, 0.19397, -1.75246, 0.091932, 1.696045, 1.934741]
goal: !Joints
  q: [-0.197473, -0.320567, 0.162036, -1.92318, 0.058946, 1.780838, 1.524421]
servo:
  scheme: !Ibvs {}
  interaction: current
  gain: !ConstantGain {value: 1.0}
stop: {max_steps: 300, pixel_error_threshold: 2.0, stop_at_threshold: false}
platform: !Robot
  model: panda_class.urdf
  flange_frame: flange
  plant_period: 0.001
  controller: !InverseDynamicsGains {}
  resolution: !JacobianDls {damping: 0.01, centering_gain: 1.0}
  command_timeout: 0.2
  sensor: {fps: 30.0, output_delay: 0.01, processing_delay: 0.005}
  meshcat: true
