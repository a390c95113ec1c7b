# PBVS moves the camera on a straight line in 3D and its features leave the field of
# view; IBVS, whose features move on (nearly) straight image lines between a start and
# a goal inside the image, keeps them in (Chaumette 1998).  The 4-point square, goal
# 0.75 m ahead; the start (found by a search over random starts) sees the target
# off-centre and turned by 82 deg about the optical axis, tilted by 23 deg.
#   drake-vs compare diagrams/pbvs_leaves_view.yaml --schemes ibvs,pbvs --failures-are-data --out runs/leaves
name: pbvs_leaves_view
description: PBVS drives the features out of the image, IBVS keeps them in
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
  translation: [-0.115, -0.064, 1.059]
  theta_u_deg: [-0.4, 22.7, -81.6]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
servo:
  scheme: !Pbvs {form: cdtc, pose: pnp}
  interaction: current
  gain: !ConstantGain {value: 0.5}
  depth: !MeasuredDepth {}
stop: {max_steps: 600, pixel_error_threshold: 0.5, stop_at_threshold: true}
platform: !FreeFlying {period: 0.04}
