"""Camera intrinsics and lens distortion from a ChArUco board, and undistorted frames.

A real camera's lens bends straight lines; the table calibration (``vision.calibrate``: a
homography from the four table markers) and the parallax correction assume a pinhole camera,
so frames must be **undistorted before detection**. This module measures the camera matrix and
the distortion coefficients (OpenCV's model: k1, k2, p1, p2, k3) from several views of a ChArUco
board (a chessboard with ArUco markers in its white squares, so every corner is identified even
when the board is partly hidden) and wraps a camera so that every frame it gives is undistorted.

The board (``BOARD``) uses DICT_5X5_100, a dictionary apart from the table's DICT_4X4_50
markers, so the two never confuse each other. Print it with ``board_image`` at the stated
square size and measure the printed square: ``calibrate_intrinsics`` takes the true size.

**Check.** OpenCV's RMS reprojection error of the fit is reported and a fit over
``MAX_RMS_PX`` pixels is refused (a bent print, motion blur, or too few views);
``python -m iida_lite robot calibrate-camera`` saves the result, and ``--intrinsics FILE``
makes the UR backend undistort every frame with it (the log records the file's numbers).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.io import read_json_file, write_json
from iida_lite.robot.contract import CalibrationError

INTRINSICS_FORMAT = "iida-lite-camera-intrinsics"
#: The ChArUco board: squares across and down, square side (m), marker side (m).
BOARD_SQUARES = (7, 5)
BOARD_SQUARE_M = 0.03
BOARD_MARKER_M = 0.022
#: The most a fit's RMS reprojection error may be, px (assumed: well-calibrated webcams reach
#: 0.2-0.5 px; above 1 px a view is blurred or the print is bent).
MAX_RMS_PX = 1.0
#: Views needed, and ChArUco corners needed in a view for it to count.
MIN_VIEWS = 4
MIN_CORNERS = 6


def board(square_m: float = BOARD_SQUARE_M, marker_m: float = BOARD_MARKER_M) -> Any:
    """The course's ChArUco board (``cv2.aruco.CharucoBoard``, DICT_5X5_100)."""
    import cv2

    if not 0 < marker_m < square_m:
        raise ValueError(f"the marker side must lie in (0, square side); got {marker_m} m for "
                         f"{square_m} m squares")
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100)
    return cv2.aruco.CharucoBoard(BOARD_SQUARES, square_m, marker_m, dictionary)


def board_image(px_per_square: int = 100, margin_px: int = 40) -> np.ndarray:
    """The board as a grey ``uint8`` image to print (``(rows, cols)`` pixels)."""
    cols, rows = BOARD_SQUARES
    size = (cols * px_per_square + 2 * margin_px, rows * px_per_square + 2 * margin_px)
    return board().generateImage(size, marginSize=margin_px)


@dataclass(frozen=True)
class Intrinsics:
    """A camera's intrinsics.

    Attributes:
        camera_matrix: 9 numbers, row-major 3x3 ``K`` (px).
        dist_coeffs: OpenCV's ``(k1, k2, p1, p2, k3)``.
        image_size: ``(width, height)`` px the calibration was made at.
        rms_px: RMS reprojection error of the fit, px; n_views: views used.
    """

    camera_matrix: tuple[float, ...]
    dist_coeffs: tuple[float, ...]
    image_size: tuple[int, int]
    rms_px: float
    n_views: int

    @property
    def k(self) -> np.ndarray:
        return np.asarray(self.camera_matrix, dtype=np.float64).reshape(3, 3)

    @property
    def dist(self) -> np.ndarray:
        return np.asarray(self.dist_coeffs, dtype=np.float64)

    def undistort(self, frame: np.ndarray) -> np.ndarray:
        """``frame`` as a pinhole camera with the same ``K`` would have taken it. Raises
        ``CalibrationError`` for a frame of another size than the calibration's."""
        import cv2

        h, w = frame.shape[:2]
        if (w, h) != tuple(self.image_size):
            raise CalibrationError(f"a {w}x{h} frame, but the intrinsics were measured at "
                                   f"{self.image_size[0]}x{self.image_size[1]}: calibrate the "
                                   "camera at the size it runs at")
        return cv2.undistort(frame, self.k, self.dist)

    def save(self, path: str | Path) -> Path:
        """Write it as JSON, atomically."""
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        return write_json(path, {"format": INTRINSICS_FORMAT, "version": 1, **self.__dict__})

    @classmethod
    def load(cls, path: str | Path) -> Intrinsics:
        """Read a file written by ``save``; refuses another format or a fit over
        ``MAX_RMS_PX``."""
        path = Path(path)
        try:
            doc = read_json_file(path, INTRINSICS_FORMAT, 1, "camera-intrinsics")
        except (OSError, ValueError) as err:
            raise CalibrationError(str(err)) from None
        try:
            out = cls(tuple(doc["camera_matrix"]), tuple(doc["dist_coeffs"]),
                      tuple(doc["image_size"]), float(doc["rms_px"]), int(doc["n_views"]))
        except (KeyError, TypeError, ValueError) as err:
            raise CalibrationError(f"{path} lacks a field of camera intrinsics: {err}") from None
        if len(out.camera_matrix) != 9 or len(out.dist_coeffs) != 5 or out.rms_px > MAX_RMS_PX:
            raise CalibrationError(f"{path}: not a 3x3 matrix with 5 distortion coefficients "
                                   f"and an RMS error of at most {MAX_RMS_PX} px")
        return out


def calibrate_intrinsics(frames: Sequence[np.ndarray], square_m: float = BOARD_SQUARE_M,
                         marker_m: float = BOARD_MARKER_M) -> Intrinsics:
    """Fit ``K`` and the distortion from views of the board (``frames``: RGB or grey
    ``uint8``, all of one size; ``square_m``, ``marker_m``: the printed board's measured sides,
    m). Views with fewer than ``MIN_CORNERS`` corners are skipped; raises
    ``CalibrationError`` with fewer than ``MIN_VIEWS`` usable views or an RMS reprojection
    error over ``MAX_RMS_PX``."""
    import cv2

    if not frames:
        raise CalibrationError("no frames of the board")
    b = board(square_m, marker_m)
    detector = cv2.aruco.CharucoDetector(b)
    obj_pts, img_pts, size = [], [], None
    for frame in frames:
        frame = np.asarray(frame)
        grey = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        here = (grey.shape[1], grey.shape[0])
        if size is not None and here != size:
            raise CalibrationError(f"frames of different sizes: {size} and {here}")
        size = here
        corners, ids, _, _ = detector.detectBoard(grey)
        if ids is None or len(ids) < MIN_CORNERS:
            continue
        obj, img = b.matchImagePoints(corners, ids)
        obj_pts.append(obj.astype(np.float32))
        img_pts.append(img.astype(np.float32))
    if len(obj_pts) < MIN_VIEWS:
        raise CalibrationError(f"the board was found in {len(obj_pts)} of {len(frames)} frames "
                               f"(need {MIN_VIEWS} with at least {MIN_CORNERS} corners each): "
                               "show the whole board, tilted differently in each view")
    rms, k, dist, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    if rms > MAX_RMS_PX:
        raise CalibrationError(f"the fit's RMS reprojection error is {rms:.2f} px (allowed "
                               f"{MAX_RMS_PX} px): take sharper views of a flat print")
    return Intrinsics(tuple(float(v) for v in k.reshape(-1)),
                      tuple(float(v) for v in dist.reshape(-1)[:5]), (int(size[0]), int(size[1])),
                      float(rms), len(obj_pts))


class UndistortedCamera:
    """A ``vision.Camera`` whose frames are undistorted with ``intrinsics`` before anything
    detects in them."""

    def __init__(self, camera: Any, intrinsics: Intrinsics) -> None:
        self.camera = camera
        self.intrinsics = intrinsics

    def grab(self) -> np.ndarray:
        return self.intrinsics.undistort(self.camera.grab())

    def close(self) -> None:
        self.camera.close()


def synthetic_views(k: np.ndarray, dist: np.ndarray, size: tuple[int, int] = (640, 480),
                    n: int = 8, seed: int = 0) -> list[np.ndarray]:
    """``n`` grey views of the board through a camera with ``K = k`` and distortion ``dist``
    (tests and the calibration's dry run): the board image mapped by the pinhole homography of
    a random pose, then bent by the distortion (``cv2.remap`` with the undistorted position of
    every pixel)."""
    import cv2

    rng = np.random.default_rng(seed)
    img = board_image(px_per_square=120, margin_px=60)
    cols, rows = BOARD_SQUARES
    m_per_px = BOARD_SQUARE_M / 120.0
    # board-image pixel -> board plane (m): the board's own frame, origin at its first corner
    px_to_plane = np.array([[m_per_px, 0, -60 * m_per_px], [0, m_per_px, -60 * m_per_px],
                            [0, 0, 1]])
    w, h = size
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    pts = np.stack([xs.ravel(), ys.ravel()], axis=1)[:, None, :]
    und = cv2.undistortPoints(pts, k, dist, P=k).reshape(h, w, 2)
    views = []
    centre = np.array([cols * BOARD_SQUARE_M / 2, rows * BOARD_SQUARE_M / 2, 0.0])
    for _ in range(n):
        rvec = rng.uniform(-0.45, 0.45, 3)
        rvec[2] = rng.uniform(-0.3, 0.3)
        rot, _ = cv2.Rodrigues(rvec)
        t = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.02, 0.02),
                      rng.uniform(0.28, 0.36)]) - rot @ centre
        plane_to_img = k @ np.column_stack([rot[:, 0], rot[:, 1], t])
        pinhole = cv2.warpPerspective(img, plane_to_img @ px_to_plane, size,
                                      borderValue=255)
        views.append(cv2.remap(pinhole, und[..., 0], und[..., 1], cv2.INTER_LINEAR,
                               borderValue=255))
    return views
