# The four edges of the 0.2 m square as image lines (rho, theta) (servo.scheme: !Features
# {features: [!Lines {}]}), on the start of the classic 4-point example.  The lines are
# evaluated from the camera's true pose (free-flying, pose: truth); a single line
# (!Line {p1, p2}) constrains 2 directions only: the task's rank is 2 and the camera moves
# only in those.
#   drake-vs compare diagrams/ibvs_lines.yaml --schemes ibvs,features --out runs/lines
name: ibvs_lines
description: 4 lines of a square, lambda 0.5, T 40 ms, 450 steps
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:
  - [-0.1, -0.1, 0.0]
  - [0.1, -0.1, 0.0]
  - [0.1, 0.1, 0.0]
  - [-0.1, 0.1, 0.0]
initial: !ObjectInCamera
  translation: [0.15, -0.1, 1.0]
  theta_u_deg: [10.0, -10.0, 50.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
  theta_u_deg: [0.0, 0.0, 0.0]
servo:
  scheme: !Features
    features:
    - !Lines {}
  interaction: current
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 450, pixel_error_threshold: 0.5}
platform: !FreeFlying {period: 0.04}
