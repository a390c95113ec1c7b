# Eye-in-hand mixed features measured on the rendered images: two of the tag's detected
# corners as image points, the tag's four outer edges as image lines (rho, theta) detected
# with LSD and sub-pixel edge profiles (drake_vs/perception/line_detection.py) and a dark
# disc of 3 cm radius printed on a plate beside the tag (target.plate) as an ellipse
# (xg, yg, n20, n11, n02) from its region's grey-level moments
# (drake_vs/perception/region_features.py), stacked with per-feature weights into the one
# law.  The PnP pose of the tag's corners gives L its depths and planes and the line and
# region matching their predictions; s* is measured on the goal view (desired: image).
# Full-frame renders (roi_margin: null).  Values from diagrams/design_eye_in_hand_features.py.
#   drake-vs run diagrams/eye_in_hand_mixed.yaml --out runs/eih_mixed
name: eye_in_hand_mixed
description: eye-in-hand mixed features (2 points, 4 lines, an ellipse) measured on renders
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.08}
  X_WO:
    translation: [0.55, 0.0, 0.2005]
    theta_u_deg: [0.0, 0.0, -90.0]
  plate: {size: [0.18, 0.18], center: [0.145, 0.0]}
initial: !Joints
  q: [2.502497, -1.368841, 0.796412, -0.949327, -1.29089, -1.297799]
goal: !Joints
  q: [2.557865152, -1.445217637, 1.045675057, -1.160664063, -1.39658439, -1.631840051]
servo:
  scheme: !Features
    features:
    - !Points {indices: [0, 2], weight: 1.0}
    - !Lines {weight: 1.0}
    - !Ellipse {center: [0.145, 0.0, 0.0], normal: [0.0, 0.0, 1.0], radius: 0.03, weight: 2.0}
    pose: pnp
    measure: image
    desired: image
  interaction: current
  gain: !ConstantGain {value: 1.0}
stop: {max_steps: 300, pixel_error_threshold: 0.5, stop_at_threshold: false}
platform: !Robot
  plant_period: 0.001
  controller: !InverseDynamicsGains {kp: 100000.0, kd: 632.0}
  resolution: !JacobianDls {damping: 0.01}
  command_timeout: 0.2
  sensor: {fps: 30.0, capture_offset: 0.0, output_delay: 0.01, processing_delay: 0.005, roi_margin: null}
