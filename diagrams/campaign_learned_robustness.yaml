# Robustness of the learned schemes, photometric VS and PCA on the same scene, from the
# start of learned_feature_plane.yaml (1.9 cm / 2.7 deg off): with the light brightened by
# 30 % at t = 2 s (target.texture.light_changes), and with a black box over 20 % of every
# image (its bottom-right corner, moving with the camera) from t = 2 s
# (target.texture.occlusion); 300 steps of 40 ms, then the final pose and image errors.
# The models come from the first two commands (the learned scenarios' own):
#   drake-vs train diagrams/learned_feature_plane.yaml --kind embedding --out runs/learned_feature_model
#   drake-vs train diagrams/learned_pose_plane.yaml --kind pose --out runs/learned_pose_model
#   drake-vs campaign diagrams/campaign_learned_robustness.yaml --out runs/learned_robustness
name: learned_robustness
description: photometric, PCA, learned embedding and learned pose under a 30 % light change and a 20 % occluder
scenario: learned_feature_plane.yaml
set:
  - "stop={max_steps: 300, image_error_threshold: 1.0, stop_at_threshold: false}"
master_seed: 16
parameters:
  servo: !Grid
    values:
      - "{scheme: !Photometric {border: 10, depth: 1.0}, interaction: desired, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 1.0}, interaction: mean, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 1.0, subspace: !Pca {k: 32, views: 200, position_noise: 0.01, roll_deg: 2.0, seed: 0}}, interaction: desired, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 1.0, subspace: !Learned {model: runs/learned_feature_model}}, interaction: mean, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !LearnedPose {model: runs/learned_pose_model, border: 10}, interaction: current, gain: !ConstantGain {value: 1.0}, inverse: !PseudoInverse {}}"
    labels: ["photometric", "photometric L mean", "PCA", "learned f(I)", "learned pose"]
  target.texture: !Grid
    values:
      - "{size: [0.6, 0.43]}"
      - "{size: [0.6, 0.43], light_changes: [[2.0, 1.3]]}"
      - "{size: [0.6, 0.43], occlusion: {start: 2.0, area: 0.2, grey: 0.0}}"
    labels: ["none", "light +30 %", "occluder 20 %"]
metrics: [status, steps_to_threshold, final_position_error, final_rotation_error_deg, final_error_norm,
          wall_time_s]
