# Eye-to-hand IBVS with a wrong camera-to-base transform: the set-up of
# diagrams/eye_to_hand_ibvs.yaml, but the law believes the fixed camera is 5 deg and 1 cm off
# its true pose (platform.eye_to_hand.camera_pose_error) and the goal is given in the robot's
# frame, as joints (goal.q: the arm's pose that puts the tag 0.50 m head-on in front of the
# true camera).  The law's desired image is where its wrong camera model sees the tag at that
# pose.  The run still converges in the image (under 1 px RMS), but the tag ends about 41 mm
# and 5.0 deg off the goal pose, exactly the calibration error carried through: the seed's
# "converges to a wrong pose offset" made visible (summary final_position_error,
# final_rotation_error_deg).  With the goal given in the image instead (goal: !ObjectInCamera,
# eye_to_hand_ibvs.yaml plus this error) the same error only bends the path: no offset.
#   drake-vs run diagrams/eye_to_hand_wrong_extrinsics.yaml --out runs/eye_to_hand_wrong_extrinsics
name: eye_to_hand_wrong_extrinsics
description: eye-to-hand IBVS with a 5 deg / 1 cm camera-to-base error; converges in the image, off in pose
camera: {width: 640, height: 480, fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5}
target:
  tag: {id: 0, size: 0.1}
initial: !Joints
  q: [3.064371, -1.086885, 0.82939, 0.452791, 1.683406, 0.214225]
goal: !Joints
  q: [2.866311, -1.366503, 1.184374, 0.182123, 1.295517, 0.000002]
servo:
  scheme: !Ibvs {}
  interaction: current
  gain: !ConstantGain {value: 1.0}
  depth: !MeasuredDepth {}
stop: {max_steps: 240, pixel_error_threshold: 2.0, stop_at_threshold: false}
platform: !Robot
  plant_period: 0.001
  controller: !InverseDynamicsGains {kp: 100000.0, kd: 632.0}
  resolution: !JacobianDls {damping: 0.01}
  command_timeout: 0.2
  sensor: {fps: 30.0, capture_offset: 0.0, output_delay: 0.01, processing_delay: 0.005}
  meshcat: false
  eye_to_hand:
    camera_pose:
      translation: [1.15, 0.0, 0.55]
      theta_u_deg: [-69.282032, -69.282032, 69.282032]
    camera_pose_error:            # X_WC_estimate = X_WC * error: 5.0 deg, 10 mm
      translation: [0.0, 0.006, 0.008]
      theta_u_deg: [3.0, 4.0, 0.0]
    tag_mount:
      translation: [0.0, 0.0, 0.06]
      theta_u_deg: [0.0, 0.0, 0.0]
