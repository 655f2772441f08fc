"""The table-to-robot transform of a real cell, measured by touching known table points.

**Method.** The task's table frame is fixed by its four ArUco markers (``catalogue.
MARKER_CENTERS``, z = 0 on the table top). The operator jogs the slider tip (the TCP,
``URConfig.tcp_offset``) in freedrive onto the centre of each marker, one after the other, and
the arm's TCP position in its base frame is read (``getActualTCPPose``). The rigid transform
``base_from_table`` (rotation and translation, no scale) that maps the table points onto the
touched base points in the least-squares sense is the Kabsch solution (``fit_rigid``: SVD of
the centred cross-covariance, with the reflection removed).

**Expected error.** A UR's pose repeatability is ±0.05 mm (e-Series data sheets); what limits
the fit is the touch itself: placing a tip on a marker centre by eye is good to about 1 mm
(assumed). With four points spread over 1.3 m x 1.0 m the transform's error at the table's
centre is then about 1 mm, well below the 5 cm success radius and comparable to the camera's
detection error. **Check.** The fit's RMS residual over the touched points is reported and a fit
is refused when it exceeds ``MAX_RMS_M`` (2 mm: a mistouched point or a table that is not flat),
when fewer than three points are given or when they are nearly collinear (the rotation about
their line is then undetermined); ``residuals`` names each point's error, so a bad touch is found.

The result is saved as a small JSON file (``CellCalibration.save``) that
``python -m iida_lite robot ... --cell FILE`` loads into ``URConfig.base_from_table``, which the
log header records with the rest of the robot's configuration. ``CellCalibration.load``
refuses another format, a transform that is not a rotation and a translation, and a fit whose
recorded RMS residual is over ``MAX_RMS_M``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.io import read_json_file, write_json
from iida_lite.robot.catalogue import MARKER_CENTERS
from iida_lite.robot.contract import CalibrationError

CELL_FORMAT = "iida-lite-ur-cell"
#: The largest RMS residual of an accepted fit, m (see the module docstring).
MAX_RMS_M = 0.002
#: The smallest singular value (m) of the centred touched points' spread beyond the first
#: direction: below it the points are nearly collinear.
MIN_SPREAD_M = 0.05


def fit_rigid(table_points: np.ndarray, base_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid transform (Kabsch) with ``base ≈ R @ table + t``.

    Args:
        table_points, base_points: ``(n, 3)`` the same n >= 3 points in the table frame and in
            the robot's base frame, m.

    Returns ``(T, residuals)``: ``T`` the ``(4, 4)`` ``base_from_table`` transform and
    ``residuals`` ``(n,)`` each point's distance (m) between its touched and its fitted base
    position. Raises ``CalibrationError`` for fewer than 3 points, non-finite values or nearly
    collinear points.
    """
    a = np.asarray(table_points, dtype=np.float64)
    b = np.asarray(base_points, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape != b.shape:
        raise CalibrationError(f"need two (n, 3) arrays of the same points; got shapes {a.shape} "
                               f"and {b.shape}")
    if a.shape[0] < 3:
        raise CalibrationError(f"need at least 3 touched points, got {a.shape[0]}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise CalibrationError("the points contain NaN or inf")
    ca, cb = a.mean(0), b.mean(0)
    spread = np.linalg.svd(a - ca, compute_uv=False)
    if spread[1] < MIN_SPREAD_M:
        raise CalibrationError(f"the table points are nearly collinear (spread {spread[1]:.3f} m "
                               f"across their line, need {MIN_SPREAD_M} m): touch points that "
                               "span the table")
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rot, cb - rot @ ca
    residuals = np.linalg.norm((a @ rot.T + t[:3, 3]) - b, axis=1)
    return t, residuals


@dataclass(frozen=True)
class CellCalibration:
    """A measured ``base_from_table`` and how it was measured.

    Attributes:
        base_from_table: 16 numbers, row-major 4x4 (``URConfig.base_from_table``).
        table_points, base_points: the touched points, m.
        residuals_m: per point, m; ``rms_m`` their RMS.
        method: how it was measured (text); created: when.
    """

    base_from_table: tuple[float, ...]
    table_points: tuple[tuple[float, float, float], ...]
    base_points: tuple[tuple[float, float, float], ...]
    residuals_m: tuple[float, ...]
    rms_m: float
    method: str = "touch the marker centres with the TCP (Kabsch fit)"
    created: str = ""

    @classmethod
    def fit(cls, table_points: Sequence[Sequence[float]], base_points: Sequence[Sequence[float]],
            max_rms_m: float = MAX_RMS_M) -> CellCalibration:
        """``fit_rigid`` of the points; ``CalibrationError`` when the RMS residual exceeds
        ``max_rms_m`` (naming the worst point)."""
        t, res = fit_rigid(np.asarray(table_points), np.asarray(base_points))
        rms = float(np.sqrt(np.mean(res ** 2)))
        if rms > max_rms_m:
            worst = int(np.argmax(res))
            raise CalibrationError(f"the fit's RMS residual is {1000 * rms:.1f} mm (allowed "
                                   f"{1000 * max_rms_m:.1f} mm); point {worst} is off by "
                                   f"{1000 * res[worst]:.1f} mm: touch it again")
        return cls(tuple(float(v) for v in t.reshape(-1)),
                   tuple(tuple(float(v) for v in p) for p in np.asarray(table_points)),
                   tuple(tuple(float(v) for v in p) for p in np.asarray(base_points)),
                   tuple(float(v) for v in res), rms,
                   created=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))

    def save(self, path: str | Path) -> Path:
        """Write it as JSON, atomically."""
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        return write_json(path, {"format": CELL_FORMAT, "version": 1, **self.__dict__})

    @classmethod
    def load(cls, path: str | Path) -> CellCalibration:
        """Read a file written by ``save``; refuses another format or a transform that is not
        rigid."""
        path = Path(path)
        try:
            doc = read_json_file(path, CELL_FORMAT, 1, "cell calibration")
        except (OSError, ValueError) as err:
            raise CalibrationError(str(err)) from None
        fields = {k: doc[k] for k in ("base_from_table", "table_points", "base_points",
                                      "residuals_m", "rms_m", "method", "created") if k in doc}
        try:
            cal = cls(**{k: tuple(map(tuple, v)) if k.endswith("points") else
                         (tuple(v) if isinstance(v, list) else v) for k, v in fields.items()})
        except TypeError as err:
            raise CalibrationError(f"{path} lacks a field of a cell calibration: {err}") from None
        if len(cal.base_from_table) != 16:
            raise CalibrationError(f"{path}: base_from_table needs 16 numbers (a row-major "
                                   f"4x4), got {len(cal.base_from_table)}")
        t = np.asarray(cal.base_from_table, dtype=float).reshape(4, 4)
        rot = t[:3, :3]
        if not (np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) and np.linalg.det(rot) > 0
                and np.allclose(t[3], [0, 0, 0, 1])):
            raise CalibrationError(f"{path}: base_from_table is not a rigid transform (a "
                                   "rotation without reflection, and a translation)")
        if not float(cal.rms_m) <= MAX_RMS_M:
            raise CalibrationError(f"{path}: its fit's RMS residual {cal.rms_m!r} m is over "
                                   f"{MAX_RMS_M} m: measure the cell again")
        return cal


def touch_points(read_tcp: Callable[[], Sequence[float]],
                 ask: Callable[[str], Any] | None = None,
                 points: Sequence[Sequence[float]] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The touch procedure: for every table point (default: the marker centres at z = 0), ask
    the operator to put the TCP on it (``ask(question)`` returns when done) and read the TCP's
    base-frame position (``read_tcp()``, the first three numbers of ``getActualTCPPose``).
    ``ask`` defaults to the terminal (``input``). Returns ``(table_points, base_points)``, each
    ``(n, 3)``. Nothing here moves the arm."""
    ask = ask or input
    pts = np.array([[x, y, 0.0] for x, y in MARKER_CENTERS] if points is None else points,
                   dtype=np.float64)
    base = []
    for i, p in enumerate(pts):
        ask(f"Point {i + 1}/{len(pts)}: in freedrive, put the slider tip on the table point "
            f"{np.round(p, 3).tolist()} m (marker centre), then press Enter ")
        pose = [float(v) for v in read_tcp()]
        base.append(pose[:3])
    return pts, np.asarray(base)


def load_base_from_table(path: str | Path) -> tuple[float, ...]:
    """``URConfig.base_from_table`` from a cell calibration file."""
    return CellCalibration.load(path).base_from_table
