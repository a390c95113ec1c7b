# Robustness where both learned schemes work (learned_pose_wide.yaml's 56 deg camera, goal
# 0.4 m ahead), from its start (1.3 cm / 3 deg off): with the light brightened by 30 % at
# t = 2 s (target.texture.light_changes), and with a black box over 20 % of every image (its
# bottom-right corner, moving with the camera) from t = 2 s (target.texture.occlusion);
# 300 steps of 40 ms, then the final pose errors.  The models come from the first two commands:
#   drake-vs train diagrams/learned_pose_wide.yaml --kind embedding --translation 0.02 --out runs/learned_feature_wide_model
#   drake-vs train diagrams/learned_pose_wide.yaml --kind pose --translation 0.02 --out runs/learned_pose_wide_model
#   drake-vs campaign diagrams/campaign_learned_wide_robustness.yaml --out runs/learned_wide_robustness
name: learned_wide_robustness
description: photometric, PCA, learned embedding and learned pose under a 30 % light change and a 20 % occluder, 56 deg camera
scenario: learned_pose_wide.yaml
set:
  - "stop={max_steps: 300, image_error_threshold: 5.0, stop_at_threshold: false}"
master_seed: 18
parameters:
  servo: !Grid
    values:
      - "{scheme: !Photometric {border: 10, depth: 0.4}, interaction: desired, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 0.4}, interaction: mean, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 0.4, subspace: !Pca {k: 32, views: 200, position_noise: 0.01, roll_deg: 2.0, seed: 0}}, interaction: desired, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !Photometric {border: 10, depth: 0.4, subspace: !Learned {model: runs/learned_feature_wide_model}}, interaction: mean, gain: !ConstantGain {value: 30.0}, inverse: !LevenbergMarquardt {mu: 0.01, schedule: [[3.6, 1.0e-04]]}}"
      - "{scheme: !LearnedPose {model: runs/learned_pose_wide_model, border: 10}, interaction: current, gain: !ConstantGain {value: 1.0}, inverse: !PseudoInverse {}}"
    labels: ["photometric", "photometric L mean", "PCA", "learned f(I)", "learned pose"]
  target.texture: !Grid
    values:
      - "{size: [0.6, 0.43]}"
      - "{size: [0.6, 0.43], light_changes: [[2.0, 1.3]]}"
      - "{size: [0.6, 0.43], occlusion: {start: 2.0, area: 0.2, grey: 0.0}}"
    labels: ["none", "light +30 %", "occluder 20 %"]
metrics: [status, steps_to_threshold, final_position_error, final_rotation_error_deg, final_error_norm,
          wall_time_s]
