# Subspace photometric VS (Marchand 2019, 2020) from the reference example's start
# (photometric_plane.yaml): the error is the image projected on k = 32 basis images.
# PCA (this file): the basis is the 32 leading principal components of 200 views rendered
# around the goal (+/- 1 cm, +/- 2 deg of roll, seed 0), trained once and cached in
# .drake-vs-cache beside the run folder.  From this start PCA's success depends on the
# training set: seeds 0 and 2 converged, seed 1 (and 120 views with seed 0 or 1) did not
# (docs/direct_vs.md).  DCT: the first 32 zig-zag coefficients, no training:
#   drake-vs run diagrams/subspace_plane.yaml --out runs/pca
#   drake-vs run diagrams/subspace_plane.yaml --set 'servo.scheme.subspace=!Dct {k: 32}' --out runs/dct
name: subspace_plane
description: PCA (or DCT) subspace photometric VS of a textured plane, the reference example's start
camera: {width: 320, height: 240, fx: 870.0, fy: 870.0, cx: 160.0, cy: 120.0}
target:
  texture: {size: [0.6, 0.43]}
initial: !ObjectInCamera
  translation: [0.0, 0.0, 1.2]
  theta_u_deg: [15.0, -5.0, 20.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 1.0]
servo:
  scheme: !Photometric
    border: 10
    depth: 1.0
    subspace: !Pca {k: 32, views: 200, position_noise: 0.01, roll_deg: 2.0, seed: 0}
  interaction: desired
  gain: !ConstantGain {value: 30.0}
  inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}
stop: {max_steps: 400, image_error_threshold: 0.5, stop_at_threshold: false}
platform: !FreeFlying {period: 0.04}
