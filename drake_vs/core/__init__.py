"""Layer 1, the science in plain numpy (and OpenCV's SVD / homography, Drake's RigidTransform):
camera model, SE(3), features with their interaction matrices, the one servo law, gains,
inverses, depth estimation, the analytic stability models.  Imports nothing above it."""
