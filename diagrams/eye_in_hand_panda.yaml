# Eye-in-hand IBVS with our 7-joint Panda-class arm (models/panda_class.urdf): the same tag
# and camera as eye_in_hand_ibvs.yaml; the redundant joint is resolved by damped least
# squares with joint centering in the Jacobian's null space (robot.centering_gain).
#   drake-vs run diagrams/eye_in_hand_panda.yaml --out runs/panda
name: eye_in_hand_panda
description: 7-joint Panda-class arm, flange camera, AprilTag on the table, 30 Hz IBVS
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.1}                       # size: side of the black square, m
  X_WO: {translation: [0.55, 0.0, 0.2005], theta_u_deg: [0.0, 0.0, -90.0]}
initial:        # the goal moved by 9.7 cm and 25.5 deg (as the UR5e-class scenario)
  q: [-0.260062, -0.344106, 0.19397, -1.75246, 0.091932, 1.696045, 1.934741]
goal:           # camera 0.40 m above the tag, looking straight down
  q: [-0.197473, -0.320567, 0.162036, -1.92318, 0.058946, 1.780838, 1.524421]
servo:
  interaction: current
  gain: {value: 1.0}                            # 1/s
sensor:
  fps: 30.0
  output_delay: 0.01                            # s
  processing_delay: 0.005                       # s
robot:
  model: panda_class.urdf
  flange_frame: flange
  plant_period: 0.001
  controller: inverse_dynamics                  # kp 1e5 1/s^2, kd 632 1/s (the defaults)
  resolution: dls
  damping: 0.01
  centering_gain: 1.0                           # 1/s, the 7th joint toward mid-range
  command_timeout: 0.2
stop:
  max_steps: 300                                # 10 s at 30 Hz
  pixel_error_threshold: 2.0                    # px, norm over 4 corners = 1 px RMS
  stop_at_threshold: false
meshcat: true
