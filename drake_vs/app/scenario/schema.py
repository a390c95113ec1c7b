"""The scenario schema: small typed dataclasses, variants selected by YAML tags.

In the style of Drake's ``hardware_sim.py``: a field that can be one of several kinds is a
``typing.Union`` of dataclasses and the YAML tag names the kind, e.g.
``gain: !AdaptiveGain {gain_at_zero: 4, gain_at_infinity: 0.4, slope_at_zero: 30}``; an
untagged mapping is the first kind listed (``gain: {value: 0.5}`` is a ConstantGain).
Defaults live here.  Loading and checking: :mod:`drake_vs.app.scenario.loader`.  Units: m, rad
(angles in files: degrees where the key says ``_deg``), s, px.
"""
# no "from __future__ import annotations": the extension fields' types are set as objects
# (refresh_extensions)

import dataclasses
import math
import typing

from drake_vs.core.features.config import FEATURES, load_builtin_features
from drake_vs.core.features.ellipse import Ellipse  # noqa: F401 (re-exported: the built-in feature blocks)
from drake_vs.core.features.image_moments import Moments  # noqa: F401
from drake_vs.core.features.line import Line, Lines  # noqa: F401
from drake_vs.core.features.three_d import Point3d, Points, ThetaU, Translation  # noqa: F401
from drake_vs.core.gain import AdaptiveGain, ConstantGain  # noqa: F401 (the servo.gain blocks)
from drake_vs.core.linalg import DampedLeastSquares, LevenbergMarquardt, PseudoInverse  # noqa: F401 (servo.inverse)
from drake_vs.core.registry import DEPTHS, GAINS, INVERSES, SCHEMES, bounded, load_plugins
from drake_vs.core.scheme_blocks import (Broyden, Features, Hybrid25d, Ibvs, Partitioned, Pbvs,  # noqa: F401
                                         SchemeConfig, Switching)
from drake_vs.core.task import Saturation  # noqa: F401 (the servo.saturation block)
from drake_vs.core.se3 import Pose
from drake_vs.diagrams.servo import (ConstantDepth, EstimatedDepth, EstimatedFeedforward,  # noqa: F401
                                     GivenFeedforward, KalmanFeedforward, MeasuredDepth, ObservedDepth)
from drake_vs.diagrams.station import InverseDynamicsGains, PdGains
from drake_vs.diagrams.station import SensorConfig as Sensor
from drake_vs.diagrams.station import TagConfig as Tag

# --- the camera and the target -----------------------------------------------------------


@dataclasses.dataclass
class Camera:
    """Intrinsics in pixels, OpenCV convention (centre of the top-left pixel at (0, 0))."""
    width: int = 640
    height: int = 480
    """image size, px"""
    fx: float = 800.0
    fy: float = 800.0
    """focal lengths, px"""
    cx: float = 319.5
    cy: float = 239.5
    """principal point, px"""
    distortion: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0, 0.0])
    """the true lens's OpenCV distortion [k1, k2, p1, p2, k3] (the pinhole render is warped
    with cv2.remap, drake_vs/perception/lens.py); |k| <= 2, |p| <= 0.1, one-to-one over the image"""


@dataclasses.dataclass
class Motion:
    """Target motion: p_WO(t) = p_WO(0) + velocity t + amplitude sin(2 pi f t) (m, m/s, Hz).
    With a robot the tag moves on its own SceneGraph frame (it is rendered where it is).
    The goal pose moves with the target; the summary's ``tracking`` figures (steady-state
    errors against the moving goal, lag) are taken over the last ``tracking_window`` s."""
    velocity: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    amplitude: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    frequency_hz: float = 0.0
    tracking_window: float = 2.0


@dataclasses.dataclass
class Plate:
    """Robot: a white plate beside the tag, printed with the dark shapes the features measure
    on the images (``servo.scheme: !Features {measure: image}``: each !Moments polygon and
    each !Ellipse disc), in the tag's plane z = 0 of O: ``size`` [w, h] m, centred at
    ``center`` [x, y] m in O (it must not overlap the tag's plate)."""
    size: list[float] = dataclasses.field(default_factory=lambda: [0.14, 0.14])
    center: list[float] = dataclasses.field(default_factory=lambda: [0.135, 0.0])


@dataclasses.dataclass
class Occlusion:
    """From ``start`` (s) on, a box of grey level ``grey`` covers ``area`` (a share in (0, 1))
    of every image at its bottom-right corner, with the image's aspect ratio: something that
    moves with the camera (a gripper jaw in an eye-in-hand view), drawn in the image."""
    start: float = 0.0
    area: float = 0.2
    grey: float = 0.0


@dataclasses.dataclass
class Texture:
    """A textured planar panel, the scene of photometric VS: ``image`` an image file OpenCV
    reads (absolute, relative to the scenario file or the working folder, or in drake_vs/models/textures;
    ``"skimage:NAME"``: a sample image bundled in scikit-image, e.g. coffee, astronaut;
    null: our pink_noise.png, 1/f noise), stretched over ``size`` [w, h] m and rendered in
    grey; its frame O is at the panel's centre, x right, y down, z into the panel (a camera at
cMo = (0, 0, d), no rotation, sees it upright: the reference example's convention).
    ``light_changes``: [[t, scale], ...] -- from t (s) on the light is ``scale`` times the
    renderer's default (brightness constancy broken on purpose); ``occlusion``: a box over
    part of every image from a time on (:class:`Occlusion`)."""
    image: typing.Optional[str] = None
    size: list[float] = dataclasses.field(default_factory=lambda: [0.6, 0.43])
    light_changes: list[list[float]] = dataclasses.field(default_factory=list)
    occlusion: typing.Optional[Occlusion] = None


@dataclasses.dataclass
class Target:
    """The target in its object frame O and the pose X_WO of O in the world: ``points``
    (m, free-flying camera), ``tag`` (its 4 corners are the points; rendered and
    detected in the robot diagram) or ``texture`` (a textured panel: photometric VS)."""
    points: list[list[float]] = dataclasses.field(default_factory=list)
    tag: typing.Optional[Tag] = None
    X_WO: Pose = dataclasses.field(default_factory=Pose)
    motion: typing.Optional[Motion] = None
    plate: typing.Optional[Plate] = None
    texture: typing.Optional[Texture] = None


# --- where the run starts and where it should end ----------------------------------------


@dataclasses.dataclass
class ObjectInCamera(Pose):
    """The target's pose in the camera frame: cMo at the start, cdMo as the goal."""


@dataclasses.dataclass
class CameraInWorld(Pose):
    """The camera's pose in the world, X_WC (free-flying start)."""


@dataclasses.dataclass
class LookAt:
    """A free-flying start given as a view: the camera at ``eye`` looking at ``at`` (both m,
    in the target frame O), rolled by ``roll_deg`` about its optical axis.  At roll 0 the
    camera's x axis is perpendicular to O's y axis and to the line of sight, x = unit(y_O x z)
    (so a camera on O's -z axis looking at O's origin has O's orientation: cMo = (0, 0, d), no
    rotation); a
    positive roll turns the camera about its +z (optical) axis.  The look-at starts of the
    direct and learned VS protocols (SamFlt/dlvs, ``inference/pose_generators.py``)."""
    eye: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, -1.0])
    at: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    roll_deg: float = 0.0


@dataclasses.dataclass
class Joints:
    """Robot joint positions q (rad), in the model's joint order."""
    q: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Pixels:
    """The desired (u, v) of each target point, in order; ``depth`` (m) gives Z* where the
    servo needs it (desired or mean interaction matrix, constant depth from Z*).  With 4 or
    more points the target model is fitted to the pixels (PnP) at load time, and pixels that
    no view reproduces within ``max_reprojection_px`` (px RMS) are refused (null: run anyway)."""
    pixels: list[list[float]] = dataclasses.field(default_factory=list)
    depth: typing.Optional[float] = None
    max_reprojection_px: typing.Optional[float] = 2.0   # refuse pixels no view gives; null: run anyway


Initial = typing.Union[ObjectInCamera, CameraInWorld, LookAt, Joints]
Goal = typing.Union[ObjectInCamera, Pixels, Joints]

# --- the servo law ---------------------------------------------------------------------


# --- robust weighting and feature filtering ----------------------------------------------------


@dataclasses.dataclass
class MEstimator:
    """Robust weights of the error rows (iteratively reweighted, ViSP / Comport 2006):
    ``kind`` huber, tukey or cauchy; ``c`` the tuning constant (null: the kind's standard
    one, on residuals scaled by sigma = 1.4826 MAD); ``per`` row or point (a point's two rows
    share the weight of its residual norm); ``min_scale`` the floor of sigma (normalised
    units; times fx with servo.units: pixels).  The law inverts W L for W e."""
    kind: str = "tukey"
    c: typing.Optional[float] = None
    per: str = "row"
    min_scale: float = 0.0017


@dataclasses.dataclass
class Ransac:
    """Outlier rejection before the law: the points that disagree by more than
    ``threshold_px`` with the pose RANSAC finds (cv2.solvePnPRansac on the target model)
    are replaced by where that pose puts them; needs at least 5 points."""
    threshold_px: float = 3.0


@dataclasses.dataclass
class Kalman:
    """A constant-velocity Kalman filter per feature coordinate, with the camera's own image
    motion as the known input: ``q`` process noise ((normalised)^2 / s^3: small = a slow
    filter that trusts the model), ``noise_px`` the measurement noise std (px),
    ``rate_std0`` the initial std of the target-motion estimate (normalised / s)."""
    q: float = 1e-3
    noise_px: float = 1.0
    rate_std0: float = 0.01


@dataclasses.dataclass
class LowPass:
    """A first-order low-pass of each feature coordinate (``time_constant`` s); with
    ``use_camera_motion`` it predicts the camera's own image motion between samples."""
    time_constant: float = 0.2
    use_camera_motion: bool = True


# --- features of a mixed task (servo.scheme: !Features) ---------------------------------------
# Each feature's block is its config class, registered beside the feature's math in
# drake_vs/core/features/ (or by a plugin): drake_vs.core.features.config.  The field's type is
# the union of the registered classes, refreshed when plugins load (refresh_extensions).

load_builtin_features()



@dataclasses.dataclass
class Pca:
    """PCA subspace (Marchand 2019): the first ``k`` principal components of ``views`` training
    images rendered by the scenario's camera around the goal -- each from the goal position
    moved by a uniform offset in a box of +/- ``position_noise`` m, looking at the panel point
    the goal looks at, rolled by a uniform +/- ``roll_deg`` about its optical axis; seeded by
    ``seed``.  Small displacements train the basis that servos: with +/- 5 cm and 10 deg the
    components span content changes and the reference start (and a 2 cm one) diverges; with
    +/- 1 cm and 2 deg they span the image's motion directions and the reference start
    converges for some training sets, not all (200 views: seeds 0 and 2, not 1;
    docs/direct_vs.md).  The basis is cached on disk (``.drake-vs-cache`` beside the
    run folder)."""
    k: int = bounded(32, 1, 4096)
    views: int = bounded(200, 1, 5000)
    position_noise: float = bounded(0.01, 0.0, 10.0)
    roll_deg: float = bounded(2.0, 0.0, 180.0)
    seed: int = bounded(0, 0, 2**32 - 1)


@dataclasses.dataclass
class Dct:
    """DCT subspace (Marchand 2020): the first ``k`` coefficients of the region's 2D DCT in
    zig-zag order (the region's sides must be even)."""
    k: int = bounded(32, 1, 4096)


@dataclasses.dataclass
class Learned:
    """A learned embedding f(I) (:mod:`drake_vs.perception.learned_embedding`) trained by
    ``drake-vs train`` for this scenario's camera and scene: ``model`` the model folder
    (absolute, or relative to the scenario file, else the working folder); s = f(I), L = (df/dI) L_I.  ``threads``:
    PyTorch's CPU threads for the network (process-wide; default 1, which does not compete
    with other work for the cores: :mod:`drake_vs.perception.learned_threads`; a campaign's
    workers use one each)."""
    model: str = ""
    threads: int = bounded(1, 1, 256)      # learned_threads.INFERENCE_THREADS, MAX_THREADS (tested)


@SCHEMES.register
@dataclasses.dataclass
class Photometric(SchemeConfig):
    """Direct (photometric) VS (Collewet & Marchand 2011) on target.texture: the error is the
    grey image minus the desired one over the image less ``border`` px per side; ``depth``:
    the constant Z (m) of every pixel in L_I (null: per pixel, from the depth image);
    ``subspace``: null (the luminance itself), !Pca, !Dct or !Learned.  servo.interaction picks L at
    the desired image (the reference's), the current one or their mean; servo.inverse
    !LevenbergMarquardt is the reference law (!PseudoInverse: Gauss-Newton)."""
    name = "photometric"
    textured = True
    border: int = bounded(10, 3, 10000)
    depth: typing.Optional[float] = bounded(1.0, 0.0, 1e3, low_open=True)
    subspace: typing.Optional[typing.Union[Pca, Dct, Learned]] = None


@SCHEMES.register
@dataclasses.dataclass
class LearnedPose(SchemeConfig):
    """Learned pose regression VS (Bateux et al. 2018) on target.texture: a network trained by
    ``drake-vs train --kind pose`` for this scenario's camera and scene (``model``: its folder)
    regresses, from the current and the desired grey region (the image less ``border`` px per
    side, as !Photometric's), the pose of the desired camera in the current one; the PBVS law
    (cd t c, theta u; servo.interaction, gain, inverse, saturation as for !Pbvs) servoes it
    to zero.  ``threads``: PyTorch's CPU threads for the network, as !Learned's."""
    name = "learned_pose"
    textured = True
    model: str = ""
    border: int = bounded(10, 3, 10000)
    threads: int = bounded(1, 1, 256)      # learned_threads.INFERENCE_THREADS, MAX_THREADS (tested)



@dataclasses.dataclass
class KeypointPose:
    """The coarse stage's pose estimate (!CoarseToFine): keypoints of the current grey region
    matched to the desired one's, whose 3D points the desired depth gives, then PnP on the
    RANSAC inliers (:mod:`drake_vs.perception.keypoint_pose`; no training).  ``detector``:
    sift (Lowe 2004), akaze or orb; ``max_features``: the detector's cap (0: none);
    ``contrast``: SIFT's contrastThreshold (null: 0.01, where the photographs' far views keep
    enough matches; OpenCV's default is 0.04; sift only); ``ratio``: Lowe's ratio test; ``ransac``: homography (a plane's) or
    pnp; ``ransac_px``: the RANSAC threshold (px); ``min_inliers``: fewer in an image and the
    step gives no command (the desired image needs as many keypoints, else exit 2)."""
    detector: str = "sift"
    max_features: int = bounded(0, 0, 100_000)
    contrast: typing.Optional[float] = bounded(None, 0.0, 1.0, low_open=True)
    ratio: float = bounded(0.8, 0.0, 1.0, low_open=True, high_open=True)
    ransac: str = "homography"
    ransac_px: float = bounded(2.0, 0.0, 100.0, low_open=True)
    min_inliers: int = bounded(8, 4, 100_000)

    def __post_init__(self):
        choices = {"detector": ("sift", "akaze", "orb"), "ransac": ("homography", "pnp")}
        for key, allowed in choices.items():
            if getattr(self, key) not in allowed:
                raise ValueError(f"{key}: one of {', '.join(allowed)}, got {getattr(self, key)!r}")
        if self.detector != "sift" and self.contrast is not None:
            raise ValueError(f"contrast: SIFT's threshold; null with detector {self.detector}")


@SCHEMES.register
@dataclasses.dataclass
class CoarseToFine(SchemeConfig):
    """Coarse-to-fine VS on target.texture (docs/protocols/coarse_to_fine.md): far from the
    goal, PBVS (cd t c, theta u) on the ``coarse`` stage's keypoint pose estimate; once the
    estimate is within ``switch_mm`` and ``switch_deg`` of the goal, the ``fine`` stage's
    photometric VS (!Photometric: its border, depth and subspace, with servo.interaction,
    gain and inverse); back to the coarse stage when the image error grows past its value at
    the switch and the estimate is beyond ``back_factor`` times the thresholds.
    ``coarse_gain``: the PBVS gain (1/s; null: servo.gain's value), L at the current pose,
    the pseudo-inverse."""
    name = "coarse_to_fine"
    textured = True
    coarse: KeypointPose = dataclasses.field(default_factory=KeypointPose)
    fine: Photometric = dataclasses.field(default_factory=Photometric)
    switch_mm: float = bounded(10.0, 0.0, 1e4, low_open=True)
    switch_deg: float = bounded(1.0, 0.0, 180.0, low_open=True)
    back_factor: float = bounded(3.0, 1.0, 1e3, low_open=True)
    coarse_gain: typing.Optional[float] = bounded(None, 0.0, 1e4, low_open=True)

    # the fine stage's region and photometric keys, where the photometric checks read them
    @property
    def border(self) -> int:
        return self.fine.border

    @property
    def depth(self):
        return self.fine.depth

    @property
    def subspace(self):
        return self.fine.subspace

def scheme_kinds() -> dict[str, type]:
    """The scheme names of ``drake-vs compare --schemes`` and their config classes (every
    registered scheme, plugins' included)."""
    return {kind.name: kind for kind in SCHEMES.kinds().values()}


def scheme_name(scheme) -> str:
    return type(scheme).name


@dataclasses.dataclass
class CameraModel:
    """The law's model of the camera, when it differs from the true ``camera`` (a
    calibration's estimate, or an error to study): each null field is the true camera's.
    The law turns pixels into normalised coordinates (and back) with this model; renders,
    ground truth and the true errors in the summary use the true camera.  ``desired``: how
    the law's goal features s* are formed for a goal pose -- ``taught``: the true camera's
    image at the goal read through the model (teach by showing: s* is what the camera saw
    there), ``computed``: projected from the goal pose through the model (an error in the
    model moves the place where the law converges).  A goal in pixels is read through the
    model either way."""
    fx: typing.Optional[float] = None
    fy: typing.Optional[float] = None
    # focal lengths, px (null: the true camera's)
    cx: typing.Optional[float] = None
    cy: typing.Optional[float] = None
    # principal point, px, OpenCV convention (null: the true camera's)
    distortion: typing.Optional[list[float]] = None
    # (k1, k2, p1, p2, k3) (null: the true camera's)
    desired: str = "taught"               # taught | computed


@dataclasses.dataclass
class Servo:
    """The one servo law and the scheme whose task it runs; ``robust``: M-estimator weights
    of the error rows (ibvs and features schemes); ``feature_filter``: the point features
    filtered before the law (a Kalman filter or a low-pass)."""
    scheme: SCHEMES.union() = dataclasses.field(default_factory=Ibvs)
    interaction: str = "current"          # current | desired | mean
    units: str = "normalized"             # normalized | pixels (ibvs)
    gain: GAINS.union() = dataclasses.field(default_factory=ConstantGain)
    inverse: INVERSES.union() = dataclasses.field(default_factory=PseudoInverse)
    depth: DEPTHS.union() = dataclasses.field(default_factory=MeasuredDepth)
    continuity_mu: typing.Optional[float] = None     # 1/s; null: off
    saturation: typing.Optional[Saturation] = None
    feedforward: typing.Optional[typing.Union[GivenFeedforward, EstimatedFeedforward,
                                              KalmanFeedforward]] = None
    robust: typing.Optional[MEstimator] = None
    outlier_rejection: typing.Optional[Ransac] = None
    feature_filter: typing.Optional[typing.Union[Kalman, LowPass]] = None
    camera_model: typing.Optional[CameraModel] = None     # null: the law uses the true camera


@dataclasses.dataclass
class Stop:
    """Run length and stopping rule.

    At most ``max_steps`` servo steps.  Converged when the error norm is at most
    ``error_threshold`` (task units) or the pixel error norm ||s - s*|| (px) at most
    ``pixel_error_threshold``; with ``stop_at_threshold`` the run ends there.  Diverged
    when a feature leaves the image or goes behind the camera, the error norm exceeds
    ``divergence_factor`` times its initial value, or a point gets ``depth_limit_factor``
    times deeper than the larger of its initial and desired depths (null: no limit).
    Converged means at the threshold on ``settle_steps`` consecutive samples that had the
    features (a sample without them, e.g. a dropped frame, neither counts nor breaks the
    streak); photometric VS: converged when the RMS grey-level error over the region is
    at most ``image_error_threshold``; with a robot the pixel threshold is judged on the true image of the tag
    (the analytic projection from the true camera pose), not on the detected corners, so
    detection noise does not flip the verdict.  A run is stopped after
    ``wall_time_limit`` s of wall-clock time (status wall_time_exceeded), so no input can
    make it hang.
    """
    max_steps: int = 300
    error_threshold: typing.Optional[float] = None
    pixel_error_threshold: typing.Optional[float] = None
    image_error_threshold: typing.Optional[float] = None
    stop_at_threshold: bool = True
    divergence_factor: float = 10.0
    depth_limit_factor: typing.Optional[float] = 10.0
    wall_time_limit: float = 3600.0       # s of wall-clock time before the run is stopped
    settle_steps: int = 1                 # consecutive samples at the threshold that make "converged"


# --- the platform: a free-flying camera or a robot ---------------------------------------


@dataclasses.dataclass
class FreeFlying:
    """A camera that moves as commanded: wMc <- wMc exp(v T) every ``period`` T (s); the
    command acts ``delay_steps`` periods late; ``predictor``: Smith-style prediction of
    the features at the time the command acts (IBVS).  Measurement faults (for robust laws
    and filters; the log and the verdict keep the true image): ``feature_noise_px``
    Gaussian noise std (px) on every measured coordinate, seeded by ``noise_seed``;
    ``outlier_point`` (an index, or null) measured ``outlier_px`` (du, dv) px off at every
    sample; ``image_noise``: Gaussian noise std (grey levels) on every pixel of every grey image
    a photometric servo reads (target.texture), seeded by ``noise_seed``."""
    period: float = 0.04
    delay_steps: int = 0
    predictor: bool = False
    feature_noise_px: float = 0.0
    outlier_point: typing.Optional[int] = None
    outlier_px: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    noise_seed: int = 0
    image_noise: float = 0.0


@dataclasses.dataclass
class Occluder:
    """A box in the world that the camera sees (a fault: it can hide part of the tag):
    ``size`` (m), ``pose`` of its centre in the world, ``color`` RGBA in [0, 1]."""
    size: list[float] = dataclasses.field(default_factory=lambda: [0.05, 0.05, 0.05])
    pose: Pose = dataclasses.field(default_factory=Pose)
    color: list[float] = dataclasses.field(default_factory=lambda: [0.3, 0.3, 0.8, 1.0])


@dataclasses.dataclass
class JacobianDls:
    """Joint velocities by damped least squares on the flange Jacobian (``damping``); an
    arm with more than 6 joints moves toward ``nominal_q`` (null: mid-range of the
    limits) at ``centering_gain`` (1/s) in the Jacobian's null space."""
    damping: float = 0.01
    centering_gain: float = 1.0
    nominal_q: typing.Optional[list[float]] = None


@dataclasses.dataclass
class DiffIk:
    """Drake's differential IK (a QP with joint position / velocity limits and, if set,
    ``acceleration_limit`` rad/s^2)."""
    acceleration_limit: typing.Optional[float] = None


def _default_tag_mount() -> Pose:
    return Pose(translation=[0.0, 0.0, 0.06])


@dataclasses.dataclass
class EyeToHand:
    """Eye-to-hand: the camera fixed in the world, target.tag on the flange.
    ``camera_pose``: X_WC of the fixed camera (optical frame: X right, Y down, Z forward);
    ``camera_pose_estimate``: the X_WC the law uses (null: camera_pose times
    ``camera_pose_error``, X_WC_estimate = X_WC * error); ``tag_mount``: X_FT, the tag frame
    in the flange frame (default 6 cm out along the flange's z, printed face away from the
    flange).  target.X_WO, platform.camera_mount and the hand-eye keys do not apply.  The
    goal is the tag pose in the camera (``goal: !ObjectInCamera``, cdMo) or ``!Joints`` (the
    tag where the arm puts it at goal.q, in the world; the law's desired image is where its
    estimate X_WC_estimate sees it there, so a wrong estimate ends off that pose)."""
    camera_pose: Pose = dataclasses.field(default_factory=Pose)
    camera_pose_estimate: typing.Optional[Pose] = None
    camera_pose_error: Pose = dataclasses.field(default_factory=Pose)
    tag_mount: Pose = dataclasses.field(default_factory=_default_tag_mount)


@dataclasses.dataclass
class Robot:
    """An arm with a camera on its flange, joint control at ``plant_period`` (s).

    ``model``: URDF/SDF path (absolute, relative to the scenario file or in drake_vs/models: ``ur5e_class.urdf``,
    ``panda_class.urdf``), ``flange_frame``, ``camera_mount`` (X_FC, the camera optical
    frame in the flange; null: our bracket's), ``base_pose`` (in the world).
    ``controller``: Drake's inverse dynamics (accelerations kp 1e5 1/s^2, kd 632 1/s:
    316 rad/s, critically damped, fast enough that the latency model holds) or the
    plant's PD with gravity compensation (null gains: the model file's).
    ``hand_eye_error``: the law's X_FC estimate is the true mount times this;
    ``hand_eye_estimate``: the law's X_FC itself (e.g. ``drake-vs calibrate hand-eye``'s
    result; null: the true mount times ``hand_eye_error``; not both).
    Limits are enforced where a real controller has them: the desired joint velocity is
    clipped to the model's velocity limits and its rate to ``joint_acceleration_limit``
    (rad/s^2), the inverse-dynamics torques to the model's effort limits; a run whose arm
    still exceeds a limit says so (summary ``limits``, exit 7).
    ``command_timeout``: without a fresh detection the command decays to zero within
    this time (s); ``lost_timeout``: s without the tag before the run ends.
    ``resolution_rate``: ``servo`` resolves the joint velocities once per servo command, from
    the arm's state at the servo's instant, and holds them until the next (nothing in Python
    runs at the joint loop's rate); ``joint_loop`` resolves at every joint-loop tick from the
    current state, holding the flange twist instead (slower; the trajectories differ by
    second-order terms over one frame, see the docs).
    ``meshcat``: record the run into meshcat.html.  ``contact``: load the models' collision
    geometry, so the plant computes contact (nothing in the shipped scenarios touches: off,
    the plant then skips its contact query at every step).
    """
    model: str = "ur5e_class.urdf"
    flange_frame: str = "flange"
    camera_mount: typing.Optional[Pose] = None
    base_pose: Pose = dataclasses.field(default_factory=Pose)
    plant_period: float = 0.001
    controller: typing.Union[InverseDynamicsGains, PdGains] = dataclasses.field(
        default_factory=InverseDynamicsGains)
    resolution: typing.Union[JacobianDls, DiffIk] = dataclasses.field(default_factory=JacobianDls)
    resolution_rate: str = "servo"        # servo | joint_loop
    hand_eye_error: Pose = dataclasses.field(default_factory=Pose)
    hand_eye_estimate: typing.Optional[Pose] = None
    joint_acceleration_limit: float = 50.0
    command_timeout: float = 0.2
    lost_timeout: float = 1.0
    sensor: Sensor = dataclasses.field(default_factory=Sensor)
    occluders: list[Occluder] = dataclasses.field(default_factory=list)
    meshcat: bool = True
    eye_to_hand: typing.Optional[EyeToHand] = None      # the camera in the world, the tag on the flange
    contact: bool = False


Platform = typing.Union[FreeFlying, Robot]


@dataclasses.dataclass
class Scenario:
    """A run: the camera, the target, where it starts and should end, the servo law, the
    stopping rule and the platform.  ``plugins``: the distributions whose tags the file uses
    (``name`` or ``name==version``; loading refuses the file when one is not installed, or
    another version is); ``controller``: your own servo law replacing the built-in one, a
    factory ``MODULE:FUNCTION`` or ``FILE.py:FUNCTION`` (:mod:`drake_vs.app.custom_controller`;
    ``drake-vs run --controller`` overrides it).  A run folder's scenario.yaml records both."""
    name: str = ""
    description: str = ""
    camera: Camera = dataclasses.field(default_factory=Camera)
    target: Target = dataclasses.field(default_factory=Target)
    initial: typing.Optional[Initial] = None
    goal: typing.Optional[Goal] = None
    servo: Servo = dataclasses.field(default_factory=Servo)
    stop: Stop = dataclasses.field(default_factory=Stop)
    platform: Platform = dataclasses.field(default_factory=FreeFlying)
    plugins: list[str] = dataclasses.field(default_factory=list)
    controller: typing.Optional[str] = None

    @property
    def is_robot(self) -> bool:
        return isinstance(self.platform, Robot)

    @property
    def servo_period(self) -> float:
        """The servo period (s): the free-flying period, or the robot camera's 1/fps."""
        return 1.0 / self.platform.sensor.fps if self.is_robot else self.platform.period


def refresh_extensions() -> list[dict]:
    """Load the plugins (once) and give the extension fields the union of every registered
    kind, so a plugin's tag is valid in a scenario; returns the loaded plugins."""
    plugins = load_plugins()
    _set_field_type(Features, "features", list[FEATURES.union()])
    _set_field_type(Servo, "gain", GAINS.union())
    _set_field_type(Servo, "scheme", SCHEMES.union())
    _set_field_type(Servo, "inverse", INVERSES.union())
    _set_field_type(Servo, "depth", DEPTHS.union())
    return plugins


def _set_field_type(cls, name: str, schema) -> None:
    cls.__annotations__[name] = schema          # what typing.get_type_hints reads (the loader)
