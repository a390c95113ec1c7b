"""Layer 2, measurement: from images and models to what the features are computed from
(AprilTag model and detection, PnP).  Imports only :mod:`drake_vs.core`."""
