"""Meshcat for a run: the camera frustum following the camera and its path, a close view of
the workcell, the camera's first and last frames beside it, and serving it (waiting for a
viewer before the run, serving until Ctrl-C after it)."""
from __future__ import annotations

import contextlib
import logging
import os
import tempfile
import time

import cv2
import numpy as np
from pydrake.geometry import Mesh, Meshcat, MeshcatParams, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core import se3
from drake_vs.core.camera import CameraIntrinsics

FRUSTUM_PATH = "/drake_vs/camera_frustum"
CAMERA_PATH_PATH = "/drake_vs/camera_path"
#: the camera's frames shown beside the workcell: IMAGES_PATH + "/first", "/last"
IMAGES_PATH = "/drake_vs/camera_images"
#: height of a shown camera frame in the 3D scene (m); its width follows the image's aspect
IMAGE_HEIGHT = 0.36


def frustum_segments(camera: CameraIntrinsics, depth: float = 0.1):
    """(start, end) 3 x m arrays of the frustum's edges in the camera frame (m)."""
    corners_px = np.array([[-0.5, -0.5], [camera.width - 0.5, -0.5],
                           [camera.width - 0.5, camera.height - 0.5], [-0.5, camera.height - 0.5]])
    xy = camera.normalize(corners_px)
    far = np.column_stack([xy * depth, np.full(4, depth)])
    starts = [np.zeros(3)] * 4 + [far[i] for i in range(4)]
    ends = [far[i] for i in range(4)] + [far[(i + 1) % 4] for i in range(4)]
    return np.array(starts).T, np.array(ends).T


def draw_camera_path(meshcat, log: dict, camera: CameraIntrinsics) -> None:
    """Draw the camera's path (polyline) and a frustum animated along it in the recording."""
    p = np.vstack([log["X_WC_x"], log["X_WC_y"], log["X_WC_z"]])
    meshcat.SetLine(CAMERA_PATH_PATH, p, 2.0, Rgba(1.0, 0.5, 0.0, 1.0))
    start, end = frustum_segments(camera)
    meshcat.SetLineSegments(FRUSTUM_PATH, start, end, 1.5, Rgba(0.1, 0.4, 1.0, 1.0))
    for k, t in enumerate(log["t"]):
        X = se3.pose(p[:, k], [log["X_WC_rx"][k], log["X_WC_ry"][k], log["X_WC_rz"][k]])
        meshcat.SetTransform(FRUSTUM_PATH, X, float(t))


# --- serving -----------------------------------------------------------------------------

@contextlib.contextmanager
def drake_log_level(level: int = logging.WARNING):
    """Drake's log (the ``drake`` Python logger, which pydrake syncs to its C++ spdlog level)
    at ``level`` inside the block, then as it was."""
    logger = logging.getLogger("drake")
    before = logger.level
    logger.setLevel(level)
    try:
        yield
    finally:
        logger.setLevel(before)


def live_meshcat():
    """A Meshcat served at localhost (Drake logs its "Meshcat listening for connections" URL)."""
    return Meshcat(MeshcatParams(host="localhost"))


def recording_meshcat():
    """A Meshcat only to record a run into ``meshcat.html``: no "listening for connections"
    line (it still serves on a localhost port while it lives: Drake has no offline Meshcat)."""
    with drake_log_level(logging.WARNING):
        return live_meshcat()


def wait_for_viewer(meshcat, timeout: float, *, poll: float = 0.1, say=print,
                    sleep=time.sleep, clock=time.monotonic) -> bool:
    """Wait until a browser is connected to ``meshcat`` (``GetNumActiveConnections() > 0``),
    at most ``timeout`` s; say what happened.  True when a viewer is connected."""
    url = meshcat.web_url()
    if meshcat.GetNumActiveConnections() > 0:
        say(f"meshcat        viewer connected at {url}")
        return True
    if timeout <= 0:
        say(f"meshcat        no viewer connected at {url}; simulating anyway")
        return False
    say(f"meshcat        open {url} in a browser: waiting up to {timeout:g} s for a viewer "
        "(--meshcat-wait), Ctrl-C to skip")
    end = clock() + timeout
    try:
        while clock() < end:
            sleep(min(poll, max(0.0, end - clock())))
            if meshcat.GetNumActiveConnections() > 0:
                say("meshcat        viewer connected; simulating")
                return True
    except KeyboardInterrupt:
        say("meshcat        stopped waiting; simulating anyway")
        return False
    say(f"meshcat        no viewer after {timeout:g} s; simulating anyway")
    return False


def serve_until_interrupted(meshcat, *, timeout: float | None = None, poll: float = 0.2,
                            say=print, sleep=time.sleep, clock=time.monotonic) -> str:
    """Keep ``meshcat`` served (this process alive) until Ctrl-C, or ``timeout`` s (None:
    no limit).  Returns ``"interrupted"`` or ``"timeout"``."""
    say(f"meshcat        serving at {meshcat.web_url()}; Ctrl-C to stop")
    end = None if timeout is None else clock() + timeout
    try:
        while end is None or clock() < end:
            sleep(poll if end is None else min(poll, max(0.0, end - clock())))
    except KeyboardInterrupt:
        say("meshcat        stopped")
        return "interrupted"
    return "timeout"


# --- the view and the images -------------------------------------------------------------

def workcell_view(p_base, p_target) -> tuple[np.ndarray, np.ndarray, float]:
    """(camera position, look-at point, distance) in the world (m) for a view of the arm
    standing at ``p_base`` working on ``p_target``: from the front-left and above, at a
    distance that frames the arm and the table (Meshcat's camera: 75 deg vertical field)."""
    p_base, p_target = np.asarray(p_base, float), np.asarray(p_target, float)
    reach = p_target - p_base
    a = np.array([reach[0], reach[1], 0.0])
    a = a / np.linalg.norm(a) if np.linalg.norm(a) > 1e-6 else np.array([1.0, 0.0, 0.0])
    side = np.cross([0.0, 0.0, 1.0], a)                    # to the arm's left
    look_at = 0.5 * (p_base + p_target) + np.array([0.0, 0.0, 0.15])
    direction = 0.55 * a - 1.0 * side + 0.55 * np.array([0.0, 0.0, 1.0])
    span = max(float(np.linalg.norm(reach)), 0.4)
    distance = 0.8 + 1.0 * span
    eye = look_at + distance * direction / np.linalg.norm(direction)
    return eye, look_at, distance


def arm_base_position(plant, arm) -> np.ndarray:
    """Where the arm (model instance ``arm`` of ``plant``) stands: its first body's origin
    in the world (m), at the plant's default state."""
    body = plant.get_body(plant.GetBodyIndices(arm)[0])
    return plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), body).translation()


def set_workcell_view(meshcat, p_base, p_target) -> tuple[np.ndarray, np.ndarray]:
    """Point Meshcat's camera (live viewers and the recorded page) at the workcell."""
    eye, look_at, _ = workcell_view(p_base, p_target)
    meshcat.SetCameraPose(eye, look_at)
    return eye, look_at


def _view_frame(eye, look_at) -> RotationMatrix:
    """Rotation whose x is the view's right, y its up, z towards the viewer."""
    f = np.asarray(look_at, float) - np.asarray(eye, float)
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return RotationMatrix(np.column_stack([r, u, -f]))


def show_images(meshcat, images: list[tuple[str, np.ndarray]], eye, look_at, *,
                height: float = IMAGE_HEIGHT) -> list[str]:
    """Show BGR ``images`` (name, image) as upright pictures facing the view (eye -> look_at),
    stacked to the right of the workcell (the first on top, the lowest above the floor);
    returns their Meshcat paths (:data:`IMAGES_PATH` / name).

    Each is an OBJ quad whose MTL's ``map_Ke`` / ``map_Kd`` is the image as a PNG (emissive:
    its colours whatever the lights); Drake embeds the PNG in the scene, so the recorded
    page shows it without a server.
    """
    R = _view_frame(eye, look_at)
    right, up = R.col(0), R.col(1)
    distance = float(np.linalg.norm(np.asarray(eye, float) - np.asarray(look_at, float)))
    paths, centres = [], []
    with tempfile.TemporaryDirectory(prefix="drake_vs_meshcat_") as tmp:
        for k, (name, image) in enumerate(images):
            h, w = image.shape[:2]
            width = height * w / h
            cv2.imwrite(os.path.join(tmp, f"{name}.png"), image)
            obj = os.path.join(tmp, f"{name}.obj")
            _write_quad(obj, f"{name}.mtl", f"{name}.png", width, height)
            path = f"{IMAGES_PATH}/{name}"
            meshcat.SetObject(path, Mesh(obj))        # reads the files now: the folder may go
            paths.append(path)
            toward_viewer = 0.25 * R.col(2)       # 25 cm nearer than the arm: not hidden by the table
            centres.append(np.asarray(look_at, float) + right * (0.6 * distance) + toward_viewer
                           + up * ((len(images) - 1) / 2.0 - k) * (height + 0.04)
                           - 0.5 * height * abs(up[2]) * np.array([0.0, 0.0, 1.0])
                           - 0.5 * width * abs(right[2]) * np.array([0.0, 0.0, 1.0]))
    # centres hold each picture's lowest point for now: lift the stack 5 cm above z = 0
    lift = max(0.0, 0.05 - min(c[2] for c in centres))
    for path, low, (_, image) in zip(paths, centres, images):
        width = height * image.shape[1] / image.shape[0]
        centre = low + np.array([0.0, 0.0, lift + 0.5 * height * abs(up[2]) + 0.5 * width * abs(right[2])])
        meshcat.SetTransform(path, RigidTransform(R, centre))
    return paths


def _write_quad(obj_path: str, mtl_name: str, png_name: str, width: float, height: float) -> None:
    """An OBJ rectangle width x height (m) centred at the origin in its x-y plane, facing +z,
    textured with ``png_name`` (the image upright when seen from +z)."""
    x, y = width / 2.0, height / 2.0
    with open(os.path.join(os.path.dirname(obj_path), mtl_name), "w", encoding="utf-8") as f:
        # emissive: the picture shows its own colours whatever Meshcat's lights
        f.write(f"newmtl frame\nKa 0 0 0\nKd 0 0 0\nKs 0 0 0\nKe 1 1 1\nmap_Ke {png_name}\n"
                f"map_Kd {png_name}\n")
    with open(obj_path, "w", encoding="utf-8") as f:
        f.write(f"mtllib {mtl_name}\n"
                f"v {-x} {-y} 0\nv {x} {-y} 0\nv {x} {y} 0\nv {-x} {y} 0\n"
                "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nusemtl frame\n"
                "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
