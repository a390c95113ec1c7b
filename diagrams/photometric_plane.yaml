# Direct (photometric) visual servoing, the reference example's geometry (ViSP's
# photometricVisualServoing): a 320x240 camera (fx = fy = 870 px, centre (160, 120)) and a
# 0.6 x 0.43 m textured plane (our 1/f noise texture); the desired camera 1 m in front of
# it, the start at (0, 0, 1.2) m rotated (15, -5, 20) deg in theta-u; the error is the
# grey image minus the desired one; L at the desired image, Levenberg-Marquardt
# (lambda 30, mu 0.01, then 1e-4 after 90 iterations, 3.6 s), T = 0.04 s.
#   drake-vs run diagrams/photometric_plane.yaml --out runs/photometric
name: photometric_plane
description: photometric VS of a textured plane, 320x240, Levenberg-Marquardt, the reference example's start
camera: {width: 320, height: 240, fx: 870.0, fy: 870.0, cx: 160.0, cy: 120.0}
target:
  texture: {size: [0.6, 0.43]}
initial: !ObjectInCamera
  translation: [0.0, 0.0, 1.2]
  theta_u_deg: [15.0, -5.0, 20.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 1.0]
servo:
  scheme: !Photometric {border: 10, depth: 1.0}
  interaction: desired
  gain: !ConstantGain {value: 30.0}
  inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}
stop: {max_steps: 400, image_error_threshold: 0.5, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
