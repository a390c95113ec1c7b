# Learned-feature VS (Bateux et al. 2018's embedding) on photometric_plane's scene: s = f(I),
# the 16 outputs of a small CNN on the grey region (220 x 300 px, pooled by 4, standardised
# per image), with its interaction matrix L_f = (df/dI) L_I by automatic differentiation
# through the network and the luminance interaction matrix; the mean of L_f and L_f*,
# Levenberg-Marquardt as photometric_plane.  The model is trained for this camera and scene
# by the first command (views within +/- 5 cm and +/- 5 deg of the goal, augmented, seeded,
# cached; the encoder supervised by the corners' image motion and the relative pose), then:
#   drake-vs train diagrams/learned_feature_plane.yaml --kind embedding --out runs/learned_feature_model
#   drake-vs run diagrams/learned_feature_plane.yaml --out runs/learned_feature
name: learned_feature_plane
description: learned embedding f(I) with L_f = (df/dI) L_I on the textured plane, a start 1.9 cm / 2.7 deg off
camera: {width: 320, height: 240, fx: 870.0, fy: 870.0, cx: 160.0, cy: 120.0}
target:
  texture: {size: [0.6, 0.43]}
initial: !CameraInWorld
  translation: [0.01, -0.005, -0.985]
  theta_u_deg: [1.0, -1.5, 2.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 1.0]
servo:
  scheme: !Photometric {border: 10, depth: 1.0, subspace: !Learned {model: runs/learned_feature_model}}
  interaction: mean
  gain: !ConstantGain {value: 30.0}
  inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}
stop: {max_steps: 300, image_error_threshold: 1.0, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
