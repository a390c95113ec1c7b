# The learned schemes against photometric VS where the pose regressor works: the textured
# plane seen by the wide camera of learned_pose_wide.yaml (fx = 300 px, goal 0.4 m ahead),
# from the same 20 random starts within the training range (+/- 1.6 cm per axis, +/- 4 deg
# per theta-u component; numpy default_rng(17), written out below).  Judged after 300 steps
# of 40 ms: converged when the RMS image error is below 5 grey levels (about 2 mm here); the
# final pose errors are the table's.  The models come from the first two commands:
#   drake-vs train diagrams/learned_pose_wide.yaml --kind embedding --translation 0.02 --out runs/learned_feature_wide_model
#   drake-vs train diagrams/learned_pose_wide.yaml --kind pose --translation 0.02 --out runs/learned_pose_wide_model
#   drake-vs campaign diagrams/campaign_learned_wide.yaml --out runs/learned_wide
name: learned_wide
description: photometric, learned embedding and learned pose from 20 random starts, 56 deg camera
scenario: learned_pose_wide.yaml
set:
  - "stop={max_steps: 300, image_error_threshold: 5.0, stop_at_threshold: false}"
master_seed: 17
parameters:
  servo: !Grid
    values:
      - "{scheme: !Photometric {border: 10, depth: 0.4}, interaction: desired, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 0.4}, interaction: mean, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 0.4, subspace: !Learned {model: runs/learned_feature_wide_model}}, interaction: mean, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !LearnedPose {model: runs/learned_pose_wide_model, border: 10}, interaction: current, gain: !ConstantGain {value: 1.0}, inverse: !PseudoInverse {}}"
    labels: ["photometric", "photometric L mean", "learned f(I)", "learned pose"]
  initial: !Grid
    values:
      - "!CameraInWorld {translation: [0.0110, -0.0108, -0.3982], theta_u_deg: [-1.06, -2.28, -0.91]}"
      - "!CameraInWorld {translation: [-0.0023, 0.0036, -0.3924], theta_u_deg: [-3.88, -1.97, 0.83]}"
      - "!CameraInWorld {translation: [-0.0133, 0.0159, -0.3894], theta_u_deg: [-3.71, 0.54, 0.87]}"
      - "!CameraInWorld {translation: [-0.0158, -0.0103, -0.4107], theta_u_deg: [-0.30, 0.54, -0.38]}"
      - "!CameraInWorld {translation: [0.0134, 0.0101, -0.4032], theta_u_deg: [-2.37, -1.13, 2.90]}"
      - "!CameraInWorld {translation: [-0.0048, 0.0157, -0.3979], theta_u_deg: [-2.11, 1.27, 1.28]}"
      - "!CameraInWorld {translation: [0.0005, -0.0071, -0.3958], theta_u_deg: [-0.17, 1.23, 0.34]}"
      - "!CameraInWorld {translation: [-0.0121, 0.0131, -0.4154], theta_u_deg: [-1.51, -2.63, -1.26]}"
      - "!CameraInWorld {translation: [0.0038, 0.0016, -0.3931], theta_u_deg: [-0.08, 2.73, -1.22]}"
      - "!CameraInWorld {translation: [0.0015, 0.0001, -0.4153], theta_u_deg: [-2.18, -3.33, -2.01]}"
      - "!CameraInWorld {translation: [-0.0158, -0.0066, -0.4040], theta_u_deg: [1.17, 2.75, -0.68]}"
      - "!CameraInWorld {translation: [0.0042, 0.0006, -0.4086], theta_u_deg: [-2.41, -0.38, 2.35]}"
      - "!CameraInWorld {translation: [0.0030, 0.0064, -0.3926], theta_u_deg: [0.97, -2.05, -0.47]}"
      - "!CameraInWorld {translation: [0.0004, -0.0156, -0.4065], theta_u_deg: [-1.13, -3.92, 0.50]}"
      - "!CameraInWorld {translation: [0.0016, -0.0131, -0.4080], theta_u_deg: [3.23, -0.49, -1.92]}"
      - "!CameraInWorld {translation: [0.0116, -0.0014, -0.3960], theta_u_deg: [3.23, 0.36, -2.74]}"
      - "!CameraInWorld {translation: [0.0068, 0.0139, -0.4026], theta_u_deg: [1.29, 2.99, -2.75]}"
      - "!CameraInWorld {translation: [0.0090, -0.0008, -0.3983], theta_u_deg: [3.39, 2.51, -2.93]}"
      - "!CameraInWorld {translation: [-0.0027, 0.0056, -0.3900], theta_u_deg: [-2.71, 1.61, 0.15]}"
      - "!CameraInWorld {translation: [-0.0135, 0.0006, -0.4016], theta_u_deg: [-0.45, -1.86, -1.08]}"
    labels: ["start 0", "start 1", "start 2", "start 3", "start 4", "start 5", "start 6", "start 7", "start 8", "start 9", "start 10", "start 11", "start 12", "start 13", "start 14", "start 15", "start 16", "start 17", "start 18", "start 19"]
metrics: [status, steps_to_threshold, final_position_error, final_rotation_error_deg, final_error_norm,
          wall_time_s]
