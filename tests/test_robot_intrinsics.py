"""Camera intrinsics and lens distortion from ChArUco views, and undistorted frames for the UR
backend (``iida_lite.robot.intrinsics``)."""

import numpy as np
import pytest

from iida_lite.robot.contract import CalibrationError
from iida_lite.robot.intrinsics import (
    Intrinsics,
    UndistortedCamera,
    calibrate_intrinsics,
    synthetic_views,
)
from tests.robot_fakes import FakeWorld, fake_ur_robot, install_fake_ur

K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
LENS = np.array([-0.25, 0.08, 0.0, 0.0, 0.0])  # a webcam's barrel distortion


def undistorted(points, k, dist):
    import cv2

    return cv2.undistortPoints(points[:, None, :].astype(np.float32), k, dist, P=K)[:, 0]


def test_a_known_lens_is_recovered_from_simulated_views():
    found = calibrate_intrinsics(synthetic_views(K, LENS, n=10))
    assert found.n_views == 10 and found.rms_px < 0.5
    assert np.allclose(found.k[[0, 1], [0, 1]], 600.0, rtol=0.01)  # focal lengths within 1%
    assert np.allclose(found.k[:2, 2], [320, 240], atol=5.0)
    # What detection needs is a pinhole image: any K is absorbed by the table's homography, so
    # compare the undistorted points up to a homography, where the board was seen (the
    # central 400 x 300 px). Without undistortion the lens leaves 5 px there.
    import cv2

    ys, xs = np.mgrid[90:391:25, 120:521:25]
    grid = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(float)
    truth = undistorted(grid, K, LENS)

    def non_pinhole(points):
        h, _ = cv2.findHomography(points.astype(np.float32), truth.astype(np.float32), 0)
        mapped = cv2.perspectiveTransform(points[:, None, :].astype(np.float32), h)[:, 0]
        return np.linalg.norm(mapped - truth, axis=1).max()

    assert non_pinhole(undistorted(grid, found.k, found.dist)) < 0.5
    assert non_pinhole(grid) > 3.0  # the lens really bends: the check above is not vacuous


def test_too_few_views_or_no_board_are_refused():
    views = synthetic_views(K, LENS, n=3)
    with pytest.raises(CalibrationError, match="found in 3 of 3 frames"):
        calibrate_intrinsics(views)
    with pytest.raises(CalibrationError, match="found in 0 of 4"):
        calibrate_intrinsics([np.full((480, 640), 255, np.uint8)] * 4)


def test_intrinsics_round_trip_and_refuse_another_frame_size(tmp_path):
    found = calibrate_intrinsics(synthetic_views(K, LENS, n=6))
    back = Intrinsics.load(found.save(tmp_path / "i.json"))
    assert back == found
    with pytest.raises(CalibrationError, match="measured at 640x480"):
        back.undistort(np.zeros((240, 320, 3), np.uint8))
    (tmp_path / "x.json").write_text('{"format": "other"}')
    with pytest.raises(CalibrationError, match="not an iida-lite camera-intrinsics file"):
        Intrinsics.load(tmp_path / "x.json")


def test_the_ur_backend_undistorts_every_frame_and_records_the_lens(monkeypatch):
    import cv2

    from tests.robot_fakes import FakeTableCamera

    world = install_fake_ur(monkeypatch, FakeWorld())
    mild = (-0.005, 0.0, 0.0, 0.0, 0.0)  # the drawn table's markers stay in view
    lens = Intrinsics(tuple(K.reshape(-1)), mild, (640, 480), 0.1, 8)
    with fake_ur_robot(world, intrinsics=lens) as robot:
        assert isinstance(robot.camera, UndistortedCamera)
        assert robot.describe()["intrinsics"]["dist_coeffs"] == lens.dist_coeffs
        assert np.array_equal(robot.camera_matrix, K)
        raw = FakeTableCamera(world).grab()
        seen = robot.camera.grab()
    assert np.array_equal(seen, cv2.undistort(raw, K, np.array(mild)))
    assert not np.array_equal(seen, raw)
