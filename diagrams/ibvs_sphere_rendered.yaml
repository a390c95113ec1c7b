# A black ball standing on a white plate, rendered by Drake (RenderEngineVtk) at the
# free-flying camera's pose each step and measured as a dark region: its image is the
# ellipse s = (xg, yg, n20, n11, n02) of the ball's limb (rank 3: the image depends on the
# centre only), measured from the region's grey-level moments as a printed disc's is
# (drake_vs/perception/region_features.py); two marks on the ball's near cap (their
# projections: the free-flying camera has no tag to detect) fix the three turns about the
# centre.  s* is measured on the view rendered at the goal pose (desired: image): the
# renderer's tessellated ball images 0.4 % smaller in n20, n02 than the exact sphere, a
# bias the taught s* cancels.  It converges to 0.05 px at step 420 (ibvs_sphere.yaml, the
# same task evaluated from the true pose: step 412), 0.08 mm / 0.007 deg off the goal pose,
# cond(L) below 84.
#   drake-vs run diagrams/ibvs_sphere_rendered.yaml --out runs/sphere_rendered
name: ibvs_sphere_rendered
description: a rendered black ball (sphere image moments measured on Drake renders) and two marks, lambda 0.5, T 40 ms
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5}
target:
  points:
  - [0.06, 0.0, -0.18]
  - [0.0, 0.06, -0.18]
  - [-0.06, 0.0, -0.18]
  - [0.0, -0.06, -0.18]
  plate: {size: [0.5, 0.5], center: [0.0, 0.0]}
initial: !ObjectInCamera
  translation: [0.1, -0.05, 1.0]
  theta_u_deg: [10.0, -10.0, 30.0]
goal: !ObjectInCamera
  translation: [0.0, 0.0, 0.75]
  theta_u_deg: [0.0, 0.0, 0.0]
servo:
  scheme: !Features
    features:
    - !Sphere {center: [0.0, 0.0, -0.1], radius: 0.1}
    - !Points {indices: [0, 1]}
    measure: image
    desired: image
  interaction: current
  gain: !ConstantGain {value: 0.5}
stop: {max_steps: 600, pixel_error_threshold: 0.05}
platform: !FreeFlying {period: 0.04}
