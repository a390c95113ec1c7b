"""Our ChArUco calibration board: the OpenCV board, its texture, its panel model, detection.

Board (:data:`DEFAULT_BOARD`): 7 x 5 squares of 40 mm, ArUco markers of 30 mm from
``DICT_4X4_50`` in the white squares, the top-left square black (OpenCV's current, non-legacy
pattern), so 6 x 4 = 24 inner chessboard corners.  The texture is made by
``cv2.aruco.CharucoBoard.generateImage`` at ``px_per_square`` texels per square, with a white
margin of ``margin_squares`` squares around the board (the outer squares' edges then have a
white background, and a marker is never cut by the panel's edge).

Frames: the panel is :mod:`drake_vs.perception.texture`'s -- frame O at the centre of the
panel, x right, y down (the rows of the image), z into the panel; the printed face is seen
from z < 0.  OpenCV's board frame B (``board.getChessboardCorners()``) has its origin at the
top-left corner of the top-left square, x along the columns, y along the rows, z into the
board (x, y, z right-handed), so it is O shifted: p_O = p_B - (squares_x, squares_y, 0) *
square_length / 2 (the margin does not enter).  :func:`detect_board` returns object
points in O; ``cv2.solvePnP`` on them gives X_CO.

Texture resolution: the default 40 texels per square (30 per marker, 5 per marker cell) is
magnified or near 1:1 at calibration distances (square 30-80 px on screen for a 640 px
wide image); RenderEngineVtk samples it bilinearly, so edges get a ~1 px ramp whose grey
levels carry the sub-pixel position (a much finer texture is minified and aliases, see
:mod:`drake_vs.perception.tag`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import os

import cv2
import numpy as np

from drake_vs.perception.tag import DEFAULT_CACHE_DIR, _write_atomic
from drake_vs.perception.texture import PanelFiles, write_panel_model


@dataclasses.dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board: ``squares`` (columns, rows), ``square_length`` and
    ``marker_length`` (m), the ArUco ``dictionary`` (an OpenCV ArUco dictionary name such as ``DICT_4X4_50``), the
    texture's ``px_per_square`` and the white ``margin_squares`` around the board."""
    squares: tuple = (10, 7)
    square_length: float = 0.03
    marker_length: float = 0.018
    dictionary: str = "DICT_4X4_50"
    px_per_square: int = 40
    margin_squares: float = 0.5

    def __post_init__(self):
        sx, sy = self.squares
        if not (int(sx) == sx >= 3 and int(sy) == sy >= 3):
            raise ValueError(f"a ChArUco board needs at least 3 x 3 whole squares, got {self.squares}")
        if not 0 < self.marker_length < self.square_length:
            raise ValueError("the marker must be smaller than the square: 0 < marker_length < square_length")
        if not hasattr(cv2.aruco, self.dictionary):
            raise ValueError(f"no ArUco dictionary cv2.aruco.{self.dictionary}")
        if (sx * sy) // 2 > self.aruco_dictionary().bytesList.shape[0]:
            raise ValueError(f"{self.dictionary} has too few markers for {sx} x {sy} squares")

    def aruco_dictionary(self):
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))

    @property
    def board_size(self) -> tuple[float, float]:
        """(w, h) m of the chessboard (the margin excluded)."""
        return (self.squares[0] * self.square_length, self.squares[1] * self.square_length)

    @property
    def panel_size(self) -> tuple[float, float]:
        """(w, h) m of the panel: the board and its white margin."""
        m = 2 * self.margin_squares * self.square_length
        w, h = self.board_size
        return (w + m, h + m)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["squares"] = list(self.squares)
        return d


DEFAULT_BOARD = BoardSpec()


def make_board(spec: BoardSpec = DEFAULT_BOARD):
    """The ``cv2.aruco.CharucoBoard`` of ``spec``."""
    return cv2.aruco.CharucoBoard(tuple(int(s) for s in spec.squares), float(spec.square_length),
                                  float(spec.marker_length), spec.aruco_dictionary())


def board_image(spec: BoardSpec = DEFAULT_BOARD) -> np.ndarray:
    """Grey uint8 texture of the panel: ``board.generateImage`` with the white margin."""
    margin = int(round(spec.margin_squares * spec.px_per_square))
    size = (int(spec.squares[0] * spec.px_per_square + 2 * margin),
            int(spec.squares[1] * spec.px_per_square + 2 * margin))
    img = make_board(spec).generateImage(size, marginSize=margin, borderBits=1)
    return img


def B_to_O(spec: BoardSpec = DEFAULT_BOARD) -> np.ndarray:
    """(3,) offset added to OpenCV board points (frame B) to express them in the panel frame O."""
    w, h = spec.board_size
    return np.array([-w / 2.0, -h / 2.0, 0.0])


def corners_O(spec: BoardSpec = DEFAULT_BOARD) -> np.ndarray:
    """(n, 3) all inner chessboard corners in O (m), in OpenCV's id order."""
    return np.asarray(make_board(spec).getChessboardCorners(), dtype=float).reshape(-1, 3) + B_to_O(spec)


def write_board_panel(spec: BoardSpec = DEFAULT_BOARD, cache_dir: str | None = None) -> PanelFiles:
    """The panel model files (PNG / MTL / OBJ, :func:`drake_vs.perception.texture.write_panel_model`)
    of the board, in ``cache_dir`` (default the tag cache folder)."""
    out = os.path.abspath(cache_dir or DEFAULT_CACHE_DIR)
    os.makedirs(out, exist_ok=True)
    img = board_image(spec)
    ok, png = cv2.imencode(".png", img)
    if not ok:
        raise RuntimeError("PNG encoding of the ChArUco board failed")
    key = hashlib.sha1(png.tobytes()).hexdigest()[:16]
    path = os.path.join(out, f"charuco_{key}.png")
    _write_atomic(path, png.tobytes())
    return write_panel_model(path, spec.panel_size, out)


@dataclasses.dataclass(frozen=True)
class BoardDetection:
    """ChArUco corners found in one image: ``ids`` (n,), ``image_points`` (n, 2) px (OpenCV
    convention) and their ``object_points`` (n, 3) in the panel frame O (m)."""
    ids: np.ndarray
    image_points: np.ndarray
    object_points: np.ndarray

    @property
    def count(self) -> int:
        return int(self.ids.size)


_DETECTORS: dict = {}


def _detector(spec: BoardSpec):
    det = _DETECTORS.get(spec)
    if det is None:
        params = cv2.aruco.DetectorParameters()
        # cornerSubPix of the chessboard corners: the defaults stop once a step is < 0.1 px
        params.cornerRefinementMaxIterations = 100
        params.cornerRefinementMinAccuracy = 1e-4
        det = cv2.aruco.CharucoDetector(make_board(spec), cv2.aruco.CharucoParameters(), params)
        _DETECTORS[spec] = det
    return det


#: cornerSubPix half-window (px): the corner's clearance minus :data:`WINDOW_CLEARANCE`,
#: clamped to [MIN_WINDOW, MAX_WINDOW].  The clearance is the Chebyshev (max-coordinate)
#: distance from the corner to the nearest other thing with an edge: another chessboard
#: corner, or a point of a detected marker's outline.  The window is a square of half-side
#: w, so it then holds only the two edges that cross at the corner; any other edge inside it
#: pulls cornerSubPix off (on a tilted, sheared board a marker corner can be 4-5 px away
#: while the squares are 25 px wide: a window from the corner spacing alone put a corner
#: 1.9 px off at 54 deg tilt).
WINDOW_CLEARANCE, MIN_WINDOW, MAX_WINDOW = 1.5, 2, 5


def _outline_points(marker_corners, per_edge: int = 16) -> np.ndarray:
    """(m, 2) points along the outlines of the detected markers ((k, 1, 4, 2) corners)."""
    if marker_corners is None or len(marker_corners) == 0:
        return np.zeros((0, 2))
    quads = np.asarray(marker_corners, float).reshape(-1, 4, 2)
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)[None, None, :, None]
    a, b = quads[:, :, None, :], np.roll(quads, -1, axis=1)[:, :, None, :]
    return (a + t * (b - a)).reshape(-1, 2)


def window_half_sizes(corners, marker_corners=None) -> np.ndarray:
    """(n,) int cornerSubPix half-window of each chessboard corner (n, 2): its Chebyshev
    clearance to the other corners and the marker outlines, minus :data:`WINDOW_CLEARANCE`,
    clamped to [:data:`MIN_WINDOW`, :data:`MAX_WINDOW`]."""
    c = np.asarray(corners, float).reshape(-1, 2)
    d = np.abs(c[:, None, :] - c[None, :, :]).max(axis=-1)
    np.fill_diagonal(d, np.inf)
    clearance = d.min(axis=1) if len(c) > 1 else np.full(len(c), np.inf)
    outline = _outline_points(marker_corners)
    if len(outline):
        clearance = np.minimum(clearance, np.abs(c[:, None, :] - outline[None, :, :]).max(axis=-1).min(axis=1))
    half = np.floor(clearance - WINDOW_CLEARANCE)
    return np.clip(np.nan_to_num(half, posinf=MAX_WINDOW), MIN_WINDOW, MAX_WINDOW).astype(int)


def refine_corners(grey: np.ndarray, corners, marker_corners=None) -> np.ndarray:
    """(n, 1, 2) float32 chessboard corners re-refined with ``cv2.cornerSubPix`` to 1e-5 px, a
    window per corner from its clearance (:func:`window_half_sizes`).

    ``CharucoDetector``'s own refinement left 0.4-0.5 px RMS errors on near (magnified) boards
    in our renders (its window grows with the square; against the analytic projection); this
    pass gives about 0.04 px on the same images (tests/perception/test_charuco.py)."""
    c = np.asarray(corners, np.float32).reshape(-1, 2)
    half = window_half_sizes(c, marker_corners)
    out = c.copy()
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-5)
    for w in np.unique(half):
        sel = half == w
        out[sel] = cv2.cornerSubPix(grey, c[sel].reshape(-1, 1, 2).copy(), (int(w), int(w)), (-1, -1),
                                    criteria).reshape(-1, 2)
    return out.reshape(-1, 1, 2)


def detect_board(image, spec: BoardSpec = DEFAULT_BOARD, refine: bool = True) -> BoardDetection:
    """The board's corners in ``image`` (grey, RGB or RGBA uint8): ``cv2.aruco.CharucoDetector``,
    then (``refine``) :func:`refine_corners`, then ``board.matchImagePoints``; no corner found:
    empty arrays."""
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2GRAY if img.shape[2] == 4 else cv2.COLOR_RGB2GRAY)
    img = np.ascontiguousarray(img)
    corners, ids, marker_corners, _ = _detector(spec).detectBoard(img)
    if ids is None or len(ids) == 0:
        return BoardDetection(np.zeros(0, int), np.zeros((0, 2)), np.zeros((0, 3)))
    if refine:
        corners = refine_corners(img, corners, marker_corners)
    obj, pts = make_board(spec).matchImagePoints(corners, ids)
    return BoardDetection(ids.reshape(-1).astype(int), np.asarray(pts, float).reshape(-1, 2),
                          np.asarray(obj, float).reshape(-1, 3) + B_to_O(spec))


__all__ = ["BoardSpec", "DEFAULT_BOARD", "make_board", "board_image", "B_to_O", "corners_O",
           "write_board_panel", "BoardDetection", "detect_board", "refine_corners", "window_half_sizes"]
