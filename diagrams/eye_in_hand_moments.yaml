# Eye-in-hand image moments measured on the rendered images: a dark non-symmetric pentagon
# printed on a plate beside the AprilTag (target.plate), s = (xn, yn, an, alpha, r1, r2)
# (Tahri & Chaumette 2005) from the grey-level moments of its region (Otsu, the component
# nearest the prediction of the tag's PnP pose; drake_vs/perception/region_features.py).
# The arm starts turned by 170 deg about the optical axis (and 3.5 cm off); the PnP pose
# gives L its plane and the matching its prediction.  Full-frame renders (roi_margin: null).
# Values from diagrams/design_eye_in_hand_features.py.
#   drake-vs run diagrams/eye_in_hand_moments.yaml --out runs/eih_moments
name: eye_in_hand_moments
description: eye-in-hand image moments of a printed pentagon measured on renders, from 170 deg about the optical axis
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.08}
  X_WO:
    translation: [0.55, 0.0, 0.2005]
    theta_u_deg: [0.0, 0.0, -90.0]
  plate: {size: [0.18, 0.18], center: [0.145, 0.0]}
initial: !Joints
  q: [2.920839, -1.19248, 0.595537, -0.951303, -1.743881, 1.701057]
goal: !Joints
  q: [2.557865152, -1.445217637, 1.045675057, -1.160664063, -1.39658439, -1.631840051]
servo:
  scheme: !Features
    features:
    - !Moments
      polygon:
      - [0.081, -0.048, 0.0]
      - [0.225, -0.056, 0.0]
      - [0.193, 0.04, 0.0]
      - [0.129, 0.072, 0.0]
      - [0.073, 0.016, 0.0]
    pose: pnp
    measure: image
    desired: image
  interaction: current
  gain: !ConstantGain {value: 1.5}
  saturation: {max_linear: 0.1, max_angular: 0.8}
stop: {max_steps: 300, pixel_error_threshold: 0.5, stop_at_threshold: false}
platform: !Robot
  plant_period: 0.001
  controller: !InverseDynamicsGains {kp: 100000.0, kd: 632.0}
  resolution: !JacobianDls {damping: 0.01}
  command_timeout: 0.2
  sensor: {fps: 30.0, capture_offset: 0.0, output_delay: 0.01, processing_delay: 0.005, roi_margin: null}
