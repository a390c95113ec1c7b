# The convergence domain of six schemes (free-flying camera, the 20 cm square of
# ibvs_four_points.yaml, goal 0.75 m ahead): the start rotated 0-180 deg about the optical
# axis and offset sideways, 1 m from the target.  Judged on the true image: converged when
# every point is within 1 px (stop.pixel_error_threshold) in 400 steps of 40 ms.
#   drake-vs campaign diagrams/campaign_convergence_domain.yaml --out runs/convergence_domain
name: convergence_domain
description: IBVS (L current / desired / mean), PBVS, 2.5D and partitioned over rotation x offset
scenario: ibvs_four_points.yaml
set:
  - "initial={translation: [0.0, 0.0, 1.0], theta_u_deg: [0.0, 0.0, 0.0]}"
  - "servo.gain.value=1.0"
  - "stop={max_steps: 400, error_threshold: null, pixel_error_threshold: 1.0, stop_at_threshold: true}"
master_seed: 2026
parameters:
  servo: !Grid
    values:
      - "{scheme: !Ibvs {}, interaction: current}"
      - "{scheme: !Ibvs {}, interaction: desired}"
      - "{scheme: !Ibvs {}, interaction: mean}"
      - "{scheme: !Pbvs {}}"
      - "{scheme: !Hybrid25d {}}"
      - "{scheme: !Partitioned {}}"
    labels: ["IBVS L(s)", "IBVS L(s*)", "IBVS mean", "PBVS", "2.5D", "partitioned"]
  initial.theta_u_deg[2]: !Grid {start: 0, stop: 180, num: 13}
  initial.translation[0]: !Grid {start: -0.2, stop: 0.2, num: 5}
metrics: [status, steps_to_threshold, final_pixel_error_norm, final_position_error,
          final_rotation_error_deg, max_retreat, min_border_distance_px, max_condition_number, wall_time_s]
