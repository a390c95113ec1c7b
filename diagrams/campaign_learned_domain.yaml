# The learned schemes against photometric VS (L at the desired image, the reference's, and
# the mean of L and L*) and its PCA variant on the same scene
# (photometric_plane's textured plane, 320x240 camera, goal 1 m ahead) from the same 20
# random starts within the training range: camera offsets uniform in +/- 4 cm per axis and
# theta-u uniform in +/- 4 deg per component (numpy default_rng(15), written out below so
# every scheme sees the same starts).  Judged on the true image: converged when the RMS
# grey-level error over the region is below 1 (stop.image_error_threshold) at the end of
# 300 steps of 40 ms (the final pose errors are those after the 300 steps).  The two models come from the first two commands (the learned scenarios' own):
#   drake-vs train diagrams/learned_feature_plane.yaml --kind embedding --out runs/learned_feature_model
#   drake-vs train diagrams/learned_pose_plane.yaml --kind pose --out runs/learned_pose_model
#   drake-vs campaign diagrams/campaign_learned_domain.yaml --out runs/learned_domain
name: learned_domain
description: photometric, PCA, learned embedding and learned pose from 20 random starts in the training range
scenario: learned_feature_plane.yaml
set:
  - "stop={max_steps: 300, image_error_threshold: 1.0, stop_at_threshold: false}"
master_seed: 15
parameters:
  servo: !Grid
    values:
      - "{scheme: !Photometric {border: 10, depth: 1.0}, interaction: desired, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 1.0}, interaction: mean, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 1.0, subspace: !Pca {k: 32, views: 200, position_noise: 0.01, roll_deg: 2.0, seed: 0}}, interaction: desired, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 1.0, subspace: !Learned {model: runs/learned_feature_model}}, interaction: mean, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !LearnedPose {model: runs/learned_pose_model, border: 10}, interaction: current, gain: !ConstantGain {value: 1.0}, inverse: !PseudoInverse {}}"
    labels: ["photometric", "photometric L mean", "PCA", "learned f(I)", "learned pose"]
  initial: !Grid
    values:
      - "!CameraInWorld {translation: [0.0154, 0.0253, -1.0124], theta_u_deg: [-3.64, 0.57, -2.83]}"
      - "!CameraInWorld {translation: [0.0175, -0.0124, -1.0034], theta_u_deg: [3.81, 2.25, 2.75]}"
      - "!CameraInWorld {translation: [0.0044, 0.0353, -1.0385], theta_u_deg: [3.11, -0.88, -2.15]}"
      - "!CameraInWorld {translation: [0.0028, 0.0356, -1.0135], theta_u_deg: [3.27, -0.26, 3.74]}"
      - "!CameraInWorld {translation: [0.0211, 0.0227, -1.0111], theta_u_deg: [0.70, -2.01, 2.40]}"
      - "!CameraInWorld {translation: [-0.0193, 0.0138, -1.0340], theta_u_deg: [-2.03, -1.14, -2.62]}"
      - "!CameraInWorld {translation: [-0.0192, -0.0239, -1.0368], theta_u_deg: [-1.26, -0.25, -0.66]}"
      - "!CameraInWorld {translation: [0.0320, -0.0329, -0.9901], theta_u_deg: [-1.21, -3.79, 2.18]}"
      - "!CameraInWorld {translation: [-0.0062, 0.0381, -0.9780], theta_u_deg: [2.95, 0.53, -1.28]}"
      - "!CameraInWorld {translation: [0.0284, -0.0069, -0.9703], theta_u_deg: [3.31, -1.17, 1.80]}"
      - "!CameraInWorld {translation: [0.0251, 0.0398, -1.0034], theta_u_deg: [-2.39, -1.93, -0.95]}"
      - "!CameraInWorld {translation: [-0.0343, 0.0154, -1.0355], theta_u_deg: [-0.28, 3.98, -0.77]}"
      - "!CameraInWorld {translation: [-0.0232, -0.0073, -1.0191], theta_u_deg: [-2.38, -1.91, -1.55]}"
      - "!CameraInWorld {translation: [-0.0034, -0.0174, -0.9889], theta_u_deg: [2.86, -3.81, -0.28]}"
      - "!CameraInWorld {translation: [0.0093, -0.0020, -0.9871], theta_u_deg: [-2.36, 3.48, 3.97]}"
      - "!CameraInWorld {translation: [0.0263, 0.0068, -0.9734], theta_u_deg: [1.38, 2.92, -0.01]}"
      - "!CameraInWorld {translation: [-0.0174, 0.0046, -1.0004], theta_u_deg: [-2.32, 1.38, 1.85]}"
      - "!CameraInWorld {translation: [-0.0189, -0.0269, -0.9935], theta_u_deg: [-0.33, 1.80, 1.95]}"
      - "!CameraInWorld {translation: [-0.0385, -0.0232, -0.9707], theta_u_deg: [1.38, 2.32, 1.95]}"
      - "!CameraInWorld {translation: [0.0075, -0.0141, -1.0171], theta_u_deg: [0.97, 0.94, 3.35]}"
    labels: ["start 0", "start 1", "start 2", "start 3", "start 4", "start 5", "start 6", "start 7", "start 8", "start 9", "start 10", "start 11", "start 12", "start 13", "start 14", "start 15", "start 16", "start 17", "start 18", "start 19"]
metrics: [status, steps_to_threshold, final_position_error, final_rotation_error_deg, final_error_norm,
          wall_time_s]
