# Constrained IBVS on the 7-joint Panda-class arm (drake_vs/core/constrained.py): the start
# and goal of eye_in_hand_panda.yaml, where plain IBVS (with the arm's clamps after the law)
# takes joint 4 to 1.147 rad of its lower limit, with the law solved as a QP each frame
# over the joint velocities (command: joints, the default on a robot; the camera twist is
# J_c(q) qdot, so the redundant joint's null space is the QP's to use) whose joint rows keep
# every joint 1.2 rad inside its limits, starting from where the command finds the joints
# (the capture-to-command latency) and braking within the chain's acceleration.  Joints 2
# and 4 stay 1.197 and 1.199 rad or more from their limits and the arm still reaches the
# goal image within the 2 px threshold (at step 129; 0.57 px at the end, the camera 5.4 mm
# / 0.76 deg off the goal pose: the margin keeps the arm out of the goal's configuration).
# Joint 7 starts 0.963 rad from its limit, inside the margin: 8 steps are softened (slack
# up to 0.15 rad).  Visibility rows keep the tag 20 px inside the image.
#   drake-vs compare diagrams/qp_panda_joint_margin.yaml --schemes ibvs,qp --failures-are-data --out runs/qp_panda
name: qp_panda_joint_margin
description: IBVS as a QP on the 7-joint arm keeps every joint 1.2 rad from its limits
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
  scheme: !QpServo {scheme: !Ibvs {}, margin_px: 20, joint_margin: 1.2}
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
