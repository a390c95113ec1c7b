# The eye-in-hand arm of eye_in_hand_ibvs.yaml (IBVS on the tag's corners, 30 Hz camera,
# 1 kHz joints) under corner noise x hand-eye error x latency: the detected corners with
# 0 / 1 px Gaussian noise (each run its own noise seed), the law's hand-eye estimate 0 / 5 /
# 10 deg off about the flange's y axis, the camera's output delayed by 0 / 50 / 100 ms;
# 2 repeats, 36 full-diagram runs (about 20 s each).  Judged on the true image: converged
# when the tag's true corners are within 1 px of the goal (stop.pixel_error_threshold).
#   drake-vs campaign diagrams/campaign_robot_noise.yaml --out runs/robot_noise --workers 2
name: robot_noise
description: eye-in-hand IBVS under corner noise x hand-eye error x camera latency
scenario: eye_in_hand_ibvs.yaml
set:
  - "stop.pixel_error_threshold=1.0"
master_seed: 2027
repeats: 2
parameters:
  platform.sensor.corner_noise: !Grid {values: [0.0, 1.0]}
  platform.hand_eye_error.theta_u_deg[1]: !Grid {values: [0.0, 5.0, 10.0]}
  platform.sensor.output_delay: !Grid {values: [0.0, 0.05, 0.1]}
seed_keys: [platform.sensor.noise_seed]
metrics: [status, steps_to_threshold, final_pixel_error_norm, final_true_pixel_error_norm,
          final_position_error, final_rotation_error_deg, max_retreat, min_border_distance_px,
          peak_velocity_ratio, peak_acceleration_ratio, wall_time_s]
