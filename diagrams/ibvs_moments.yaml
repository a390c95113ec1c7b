# Image moments (Tahri & Chaumette 2005) of a non-symmetric pentagon, from a 170 deg rotation
# about the optical axis: s = (xn, yn, an, alpha, r1, r2), nearly decoupled (at parallel poses
# (xn, yn, an) against (vx, vy, vz) is -I and alpha against wz is -1), so the camera turns
# without the retreat of point IBVS (compare: --schemes ibvs,features).  The moments are
# evaluated from the camera's true pose (free-flying, pose: truth).
#   drake-vs compare diagrams/ibvs_moments.yaml --schemes ibvs,features --failures-are-data --out runs/moments
name: ibvs_moments
description: image moments of a pentagon, 170 deg about the optical axis, lambda 0.5, T 40 ms
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:
  - [-0.08, -0.06, 0.0]
  - [0.1, -0.07, 0.0]
  - [0.06, 0.05, 0.0]
  - [-0.02, 0.09, 0.0]
  - [-0.09, 0.02, 0.0]
initial: !ObjectInCamera
  translation: [0.02, -0.01, 0.75]
  theta_u_deg: [0.0, 0.0, 170.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
  theta_u_deg: [0.0, 0.0, 0.0]
servo:
  scheme: !Features
    features:
    - !Moments {}
  interaction: current
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 800, pixel_error_threshold: 0.5}
platform: !FreeFlying {period: 0.04}
