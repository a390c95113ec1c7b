# A wrist limit that stalls plain IBVS, and the QP law over the joint velocities that does
# not (drake_vs/core/constrained.py), on the 7-joint Panda-class arm: the goal is the start
# turned about the optical axis by 5.0 rad of joint 7 the long way (joint 7 from -2.15 to
# 2.85 rad, limits +/-2.897), i.e. -1.28 rad the short way, which joint 7 alone cannot turn.
# Plain IBVS (DLS resolution, the joint clamp after it) drives joint 7 into its limit and
# stalls there: 76.8 px and 21.5 deg from the goal after 400 steps.  The QP law, whose
# joint rows keep every joint 0.05 rad inside its limits and whose variables are the joint
# velocities, turns the camera with the other joints instead: at the 2 px threshold from
# step 142, 0.001 px at the end, joint 7 held 0.049 rad from its limit.  Both runs exceed
# the arm's acceleration limit at the start (1.62x: the joint loop's transient from this
# configuration, also at half the gain), so the run exits 7 with a converged verdict.
#   drake-vs compare diagrams/qp_panda_wrist_limit.yaml --schemes ibvs,qp --failures-are-data --out runs/qp_wrist
name: qp_panda_wrist_limit
description: the QP law turns the camera with the other joints where plain IBVS stalls at the wrist limit
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.1}
  X_WO:
    translation: [0.55, 0.0, 0.2005]
    theta_u_deg: [0.0, 0.0, -90.0]
initial: !Joints
  q: [-0.197473, -0.320567, 0.162036, -1.92318, 0.058946, 1.780838, -2.15]
goal: !Joints
  q: [-0.197473, -0.320567, 0.162036, -1.92318, 0.058946, 1.780838, 2.85]
servo:
  scheme: !QpServo {scheme: !Ibvs {}, margin_px: 10, joint_margin: 0.05}
  interaction: current
  gain: !ConstantGain {value: 1.0}
stop: {max_steps: 400, pixel_error_threshold: 2.0, stop_at_threshold: false}
platform: !Robot
  model: panda_class.urdf
  flange_frame: flange
  plant_period: 0.001
  controller: !InverseDynamicsGains {}
  resolution: !JacobianDls {damping: 0.01, centering_gain: 1.0}
  command_timeout: 0.2
  sensor: {fps: 30.0, output_delay: 0.01, processing_delay: 0.005}
  meshcat: true
