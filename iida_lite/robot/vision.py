"""Camera pipeline: ArUco calibration (pixel -> table homography) and blob detection.

The same code runs on rendered frames of the simulated arm and on a real camera's frames:

1. ``calibrate(frame, layout)``: detect the ``DICT_4X4_50`` markers at the workspace corners
   (``cv2.aruco.ArucoDetector``, sub-pixel corners), fit the table-plane homography to all 16
   marker corners (``cv2.findHomography``), and, given the camera matrix, the camera's position
   above the table (``cv2.solvePnP``) for the parallax correction. Missing markers raise
   ``DetectionError``; a reprojection RMS above the bound raises ``CalibrationError``.
2. ``detect_object(frame, calibration, height)``: HSV ``inRange`` mask of the sticker colour,
   ``connectedComponentsWithStats`` with area bounds, the centroid mapped to the table plane and
   corrected for the object's height: a point ``h`` above the table seen by a camera at height
   ``H`` above its nadir ``n`` maps onto the table plane at ``n + (p - n) H / (H - h)``, so
   ``p = n + (1 - h / H) (p_detected - n)``. None or several candidates raise ``DetectionError``.

Frames are RGB uint8 ``(H, W, 3)``; table coordinates are metres in the table frame.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np

from iida_lite.robot import catalogue as cat
from iida_lite.robot.contract import CalibrationError, DetectionError

ARUCO_DICT = cv2.aruco.DICT_4X4_50
MAX_RMS_M = 0.003
"""Calibrations whose homography reprojects the marker corners worse than this (m) are refused."""


@dataclass(frozen=True)
class MarkerLayout:
    """Where the ArUco markers lie on the table.

    Attributes:
        ids: marker ids (DICT_4X4_50).
        centers: ``(x, y)`` centre of each marker, m.
        side: side of the black square (border included), m. Markers are axis-aligned, their
            top edge towards +y.
    """

    ids: tuple[int, ...]
    centers: tuple[tuple[float, float], ...]
    side: float

    def corners(self, marker_id: int) -> np.ndarray:
        """``(4, 2)`` table xy of a marker's corners in ArUco order (top-left, top-right,
        bottom-right, bottom-left of the marker image; image top = +y)."""
        cx, cy = self.centers[self.ids.index(marker_id)]
        h = 0.5 * self.side
        return np.array([[cx - h, cy + h], [cx + h, cy + h], [cx + h, cy - h], [cx - h, cy - h]])


def task_layout() -> MarkerLayout:
    """The task's marker layout (``catalogue.MARKER_IDS``, ``MARKER_CENTERS``, ``MARKER_SIDE``)."""
    return MarkerLayout(cat.MARKER_IDS, cat.MARKER_CENTERS, cat.MARKER_SIDE)


def marker_image(marker_id: int, cell_px: int = 16, quiet_cells: int = 1) -> np.ndarray:
    """Grey uint8 image of a DICT_4X4_50 marker with a white quiet zone of ``quiet_cells``:
    ``((6 + 2 q) cell_px, (6 + 2 q) cell_px)`` (6 cells = 4 data + 2 border)."""
    d = cv2.aruco.getPredefinedDictionary(ARUCO_DICT)
    img = cv2.aruco.generateImageMarker(d, int(marker_id), 6 * cell_px)
    q = quiet_cells * cell_px
    return cv2.copyMakeBorder(img, q, q, q, q, cv2.BORDER_CONSTANT, value=255)


def _detector() -> Any:
    d = cv2.aruco.getPredefinedDictionary(ARUCO_DICT)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return cv2.aruco.ArucoDetector(d, params)


def detect_markers(frame: np.ndarray) -> dict[int, np.ndarray]:
    """``{id: (4, 2) pixel corners}`` of the markers found in an RGB frame ``(H, W, 3)``."""
    img = _check_frame(frame)
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    corners, ids, _ = _detector().detectMarkers(gray)
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2).astype(np.float64) for i, c in zip(ids.ravel(), corners,
                                                                       strict=True)}


def _check_frame(frame: Any) -> np.ndarray:
    img = np.asarray(frame)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise DetectionError(f"a frame must be RGB uint8 of shape (H, W, 3); got {img.dtype} "
                             f"{img.shape}")
    return img


@dataclass(frozen=True)
class Calibration:
    """Pixel -> table mapping of one camera.

    Attributes:
        homography: ``(3, 3)`` pixel -> table-plane (m) homography.
        rms_m: reprojection RMS of the marker corners through the homography, m.
        image_size: ``(width, height)`` px of the frames it was made from.
        camera_xyz: ``(3,)`` camera centre in the table frame (m), or ``None`` when unknown
            (then only objects of height 0 can be located).
        layout: the marker layout.
    """

    homography: np.ndarray
    rms_m: float
    image_size: tuple[int, int]
    camera_xyz: np.ndarray | None
    layout: MarkerLayout

    def pixel_to_table(self, px: np.ndarray) -> np.ndarray:
        """Table-plane xy (m) ``(n, 2)`` of pixel points ``(n, 2)`` (x right, y down)."""
        pts = np.asarray(px, dtype=np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(pts, self.homography).reshape(-1, 2)

    def correct_parallax(self, xy_plane: np.ndarray, height: float) -> np.ndarray:
        """Table xy (m) of a point ``height`` m above the table that the homography mapped to
        ``xy_plane`` ``(2,)``: ``n + (1 - h / H) (xy_plane - n)``."""
        if height == 0:
            return np.asarray(xy_plane, dtype=np.float64)
        if self.camera_xyz is None:
            raise CalibrationError("the parallax correction for an object of height "
                                   f"{height} m needs the camera position: calibrate with the "
                                   "camera matrix (or give camera_xyz)")
        n, cam_h = self.camera_xyz[:2], float(self.camera_xyz[2])
        if not 0 <= height < cam_h:
            raise CalibrationError(f"object height {height} m must lie in [0, camera height "
                                   f"{cam_h:.3f} m)")
        return n + (1.0 - height / cam_h) * (np.asarray(xy_plane, dtype=np.float64) - n)

    # ------------------------------------------------------------------ JSON file
    def to_dict(self) -> dict[str, Any]:
        return {"homography": self.homography.tolist(), "rms_m": self.rms_m,
                "image_size": list(self.image_size),
                "camera_xyz": None if self.camera_xyz is None else self.camera_xyz.tolist(),
                "layout": {"ids": list(self.layout.ids),
                           "centers": [list(c) for c in self.layout.centers],
                           "side": self.layout.side}}

    def save(self, path: str | Path) -> None:
        """Write the calibration as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))

    @classmethod
    def load(cls, path: str | Path, max_rms_m: float = MAX_RMS_M) -> Calibration:
        """Read a calibration JSON; ``CalibrationError`` if unreadable or too inaccurate."""
        try:
            d = json.loads(Path(path).read_text())
            lay = d["layout"]
            layout = MarkerLayout(tuple(lay["ids"]), tuple(tuple(c) for c in lay["centers"]),
                                  float(lay["side"]))
            cal = cls(np.array(d["homography"], float), float(d["rms_m"]),
                      tuple(d["image_size"]),
                      None if d["camera_xyz"] is None else np.array(d["camera_xyz"], float),
                      layout)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise CalibrationError(f"cannot read calibration {path}: {exc}") from None
        if cal.rms_m > max_rms_m:
            raise CalibrationError(f"calibration {path} has reprojection RMS {cal.rms_m:.4f} m > "
                                   f"{max_rms_m} m: recalibrate")
        return cal


def calibrate(frame: np.ndarray, layout: MarkerLayout, camera_matrix: np.ndarray | None = None,
              camera_xyz: Sequence[float] | None = None,
              max_rms_m: float = MAX_RMS_M) -> Calibration:
    """Calibrate from one RGB frame ``(H, W, 3)`` showing all markers of ``layout``.

    Args:
        camera_matrix: ``(3, 3)`` intrinsics (pinhole, no distortion: undistort first); used to
            find the camera centre with ``cv2.solvePnP`` for the parallax correction.
        camera_xyz: the camera centre (m), when measured instead.
        max_rms_m: refuse a homography that reprojects the corners worse than this.

    Raises ``DetectionError`` naming the missing markers, ``CalibrationError`` on a poor fit.
    """
    found = detect_markers(frame)
    missing = [i for i in layout.ids if i not in found]
    if missing:
        raise DetectionError(f"markers {missing} of {list(layout.ids)} not found (found "
                             f"{sorted(found)}): check that all four corners are in view, lit "
                             "and unobstructed")
    px = np.concatenate([found[i] for i in layout.ids])
    xy = np.concatenate([layout.corners(i) for i in layout.ids])
    hom, _ = cv2.findHomography(px, xy, 0)
    if hom is None:
        raise CalibrationError("the marker corners are degenerate: no homography")
    rep = cv2.perspectiveTransform(px.reshape(-1, 1, 2), hom).reshape(-1, 2)
    rms = float(np.sqrt(np.mean(np.sum((rep - xy) ** 2, axis=1))))
    if rms > max_rms_m:
        raise CalibrationError(f"homography reprojection RMS {rms:.4f} m > {max_rms_m} m: markers "
                               "misplaced, layout wrong, or the lens needs undistorting")
    cam = None
    if camera_xyz is not None:
        cam = np.asarray(camera_xyz, dtype=np.float64).reshape(3)
    elif camera_matrix is not None:
        obj = np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)
        ok, rvec, tvec = cv2.solvePnP(obj, px, np.asarray(camera_matrix, float), None,
                                      flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            raise CalibrationError("solvePnP failed: cannot locate the camera")
        rot, _ = cv2.Rodrigues(rvec)
        cam = (-rot.T @ tvec).ravel()
        if cam[2] <= 0:  # the planar solution behind the table: flip through the plane
            cam[2] = -cam[2]
    h, w = np.asarray(frame).shape[:2]
    return Calibration(hom, rms, (int(w), int(h)), cam, layout)


def camera_matrix_from_fovy(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """``(3, 3)`` intrinsics of a pinhole camera with vertical field of view ``fovy_deg``
    (MuJoCo's camera model: square pixels, principal point at the image centre)."""
    f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
    return np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])


@dataclass(frozen=True)
class BlobSpec:
    """What the object's sticker looks like.

    Attributes:
        hsv_low, hsv_high: OpenCV HSV bounds (H in 0..180); a second band (``hsv_low2``,
            ``hsv_high2``) for colours that wrap (red).
        min_area, max_area: accepted blob areas, px.
    """

    hsv_low: tuple[int, int, int] = (40, 90, 50)
    hsv_high: tuple[int, int, int] = (85, 255, 255)
    hsv_low2: tuple[int, int, int] | None = None
    hsv_high2: tuple[int, int, int] | None = None
    min_area: int = 20
    max_area: int = 5000


def find_blob(frame: np.ndarray, blob: BlobSpec = BlobSpec()) -> np.ndarray:
    """Pixel centroid ``(2,)`` (x right, y down) of the one blob of the sticker colour.

    Raises ``DetectionError`` for no blob or several (never a guessed position)."""
    img = _check_frame(frame)
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, np.array(blob.hsv_low, np.uint8), np.array(blob.hsv_high, np.uint8))
    if blob.hsv_low2 is not None and blob.hsv_high2 is not None:
        mask |= cv2.inRange(hsv, np.array(blob.hsv_low2, np.uint8),
                            np.array(blob.hsv_high2, np.uint8))
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.flatnonzero((areas >= blob.min_area) & (areas <= blob.max_area)) + 1
    if len(keep) == 0:
        raise DetectionError(f"object not found: no blob of {blob.min_area}..{blob.max_area} px "
                             f"in the sticker colour (largest candidate "
                             f"{int(areas.max()) if len(areas) else 0} px); the object may have "
                             "left the table or the camera's view")
    if len(keep) > 1:
        raise DetectionError(f"{len(keep)} candidate blobs at px "
                             f"{np.round(centroids[keep], 1).tolist()}: exactly one object with "
                             "the sticker colour may be in view")
    return centroids[keep[0]].astype(np.float64)


def detect_object(frame: np.ndarray, calibration: Calibration, height: float,
                  blob: BlobSpec = BlobSpec()) -> np.ndarray:
    """Table xy ``(2,)`` (m) of the object whose sticker sits ``height`` m above the table."""
    img = _check_frame(frame)
    if tuple(img.shape[1::-1]) != tuple(calibration.image_size):
        raise CalibrationError(f"frame size {img.shape[1::-1]} != calibrated size "
                               f"{calibration.image_size}")
    px = find_blob(img, blob)
    return calibration.correct_parallax(calibration.pixel_to_table(px)[0], float(height))


# ====================================================================================== cameras
class Camera(Protocol):
    """Anything that grabs RGB uint8 frames ``(H, W, 3)``."""

    def grab(self) -> np.ndarray: ...

    def close(self) -> None: ...


class OpenCVCamera:
    """A real camera through ``cv2.VideoCapture(index)`` (frames converted BGR -> RGB)."""

    def __init__(self, index: int | str = 0, size: tuple[int, int] = (640, 480),
                 warmup_frames: int = 5) -> None:
        self.cap = cv2.VideoCapture(index)
        if not self.cap.isOpened():
            raise DetectionError(f"cannot open camera {index!r}: check the cable and the index "
                                 "(`ls /dev/video*`)")
        self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, size[0])
        self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, size[1])
        for _ in range(int(warmup_frames)):  # auto exposure settles
            self.cap.read()

    def grab(self) -> np.ndarray:
        ok, bgr = self.cap.read()
        if not ok or bgr is None:
            raise DetectionError("the camera returned no frame")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        self.cap.release()


class FileCamera:
    """Frames from image files (or arrays), in order, for tests and replays."""

    def __init__(self, frames: Sequence[str | Path | np.ndarray]) -> None:
        self.frames = list(frames)
        self.i = 0

    def grab(self) -> np.ndarray:
        if self.i >= len(self.frames):
            raise DetectionError("FileCamera has no more frames")
        f = self.frames[self.i]
        self.i += 1
        if isinstance(f, np.ndarray):
            return f
        bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DetectionError(f"cannot read frame {f}")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        return None


def synthetic_frame(layout: MarkerLayout, object_xy: Sequence[float] | None,
                    size: tuple[int, int] = (640, 480), px_per_m: float = 390.0,
                    sticker_radius: float = 0.02,
                    sticker_rgb: tuple[int, int, int] = (25, 190, 50)) -> np.ndarray:
    """A drawn top view (an ideal camera straight above the table centre, no perspective): grey
    table, the layout's markers and, unless ``object_xy`` is None, a sticker disc at
    ``object_xy`` (m). RGB uint8 ``(H, W, 3)``; pixel = centre + px_per_m (x, -y)."""
    w, h = size
    img = np.full((h, w, 3), 150, np.uint8)

    def to_px(xy: np.ndarray) -> np.ndarray:
        return np.array([w / 2 + px_per_m * xy[0], h / 2 - px_per_m * xy[1]])

    for mid, c in zip(layout.ids, layout.centers, strict=True):
        side_px = int(round(layout.side * px_per_m))
        cell = max(side_px // 6, 1)
        mk = marker_image(mid, cell_px=cell)
        mk = cv2.resize(mk, (side_px * 8 // 6,) * 2, interpolation=cv2.INTER_NEAREST)
        tl = np.round(to_px(np.asarray(c)) - mk.shape[0] / 2).astype(int)
        img[tl[1]:tl[1] + mk.shape[0], tl[0]:tl[0] + mk.shape[1]] = mk[:, :, None]
    if object_xy is not None:
        ctr = to_px(np.asarray(object_xy, float))
        shift = 4  # sub-pixel drawing precision
        cv2.circle(img, tuple(int(round(v * (1 << shift))) for v in ctr),
                   int(round(sticker_radius * px_per_m * (1 << shift))), sticker_rgb, -1,
                   cv2.LINE_AA, shift)
    return img
