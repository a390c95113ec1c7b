# A disc: the image of its rim is an ellipse, s = (xg, yg, n20, n11, n02) (5 constraints:
# the turn about the disc's axis is free), plus the image of one mark on the rim to fix it.
# target.points are marks on the rim (the image error is measured on them).  The features
# are evaluated from the camera's true pose (free-flying, pose: truth).  A 0.2 m disc seen
# from 0.75 m hardly tells a sideways shift from a tilt (cond(L) up to 3e5): at 0.5 px
# of image error the camera is still 15 mm / 1.1 deg off, hence the 0.05 px threshold
# (1.6 mm / 0.12 deg, step 572).
#   drake-vs run diagrams/ibvs_ellipse.yaml --out runs/ellipse
name: ibvs_ellipse
description: a disc (ellipse moments) and one rim mark, lambda 0.5, T 40 ms
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:
  - [0.1, 0.0, 0.0]
  - [0.0, 0.1, 0.0]
  - [-0.1, 0.0, 0.0]
  - [0.0, -0.1, 0.0]
initial: !ObjectInCamera
  translation: [0.1, -0.05, 1.0]
  theta_u_deg: [10.0, -10.0, 30.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
  theta_u_deg: [0.0, 0.0, 0.0]
servo:
  scheme: !Features
    features:
    - !Ellipse {center: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], radius: 0.1}
    - !Points {indices: [0]}
  interaction: current
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 600, pixel_error_threshold: 0.05}
platform: !FreeFlying {period: 0.04}
