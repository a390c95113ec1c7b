# Image moments measured on rendered images on the free-flying camera: the non-symmetric
# pentagon of ibvs_moments.yaml printed dark on a white plate (target.plate), rendered by
# Drake (RenderEngineVtk) at the camera's pose each step and measured as a dark region
# (Otsu, the grey-level coverage of its edge, every pixel a unit square: pixel: square;
# drake_vs/perception/region_features.py).  s = (xn, yn, an, alpha, r1, r2) (Tahri &
# Chaumette 2005); s* measured on the view rendered at the goal pose (desired: image), a*
# from that view too (goal_area: image, so an* = Z*), and L from the moments measured on
# each image (interaction_moments: measured; the plane from the true pose).  From the same
# 170 deg turn about the optical axis it reaches 0.5 px at step 426 (ibvs_moments.yaml, the
# moments of the model polygon: step 359), the camera never leaving 0.749 .. 0.751 m of the
# target; run on to 800 steps it rests 3.6 mm / 0.28 deg (0.20 px) from the goal pose: the
# six measured moments fix the tilt only to that (cond(L) 1.5e3 at the parallel goal).
#   drake-vs run diagrams/ibvs_moments_rendered.yaml --out runs/moments_rendered
name: ibvs_moments_rendered
description: image moments of a printed pentagon measured on Drake renders, free-flying, 170 deg about the optical axis
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:
  - [-0.08, -0.06, 0.0]
  - [0.1, -0.07, 0.0]
  - [0.06, 0.05, 0.0]
  - [-0.02, 0.09, 0.0]
  - [-0.09, 0.02, 0.0]
  plate: {size: [0.3, 0.3], center: [0.0, 0.0]}
initial: !ObjectInCamera
  translation: [0.02, -0.01, 0.75]
  theta_u_deg: [0.0, 0.0, 170.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
  theta_u_deg: [0.0, 0.0, 0.0]
servo:
  scheme: !Features
    features:
    - !Moments
      polygon: [[-0.08, -0.06, 0.0], [0.1, -0.07, 0.0], [0.06, 0.05, 0.0], [-0.02, 0.09, 0.0], [-0.09, 0.02, 0.0]]
      interaction_moments: measured
      goal_area: image
    measure: image
    desired: image
    pixel: square
  interaction: current
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 800, pixel_error_threshold: 0.5}
platform: !FreeFlying {period: 0.04}
