"""Camera pipeline: calibration and blob detection on drawn and on rendered frames."""

import numpy as np
import pytest

from iida_lite.robot import vision
from iida_lite.robot.contract import CalibrationError, DetectionError

LAYOUT = vision.task_layout()


def drawn_calibration():
    return vision.calibrate(vision.synthetic_frame(LAYOUT, None), LAYOUT)


def test_homography_from_drawn_markers_locates_objects_within_5_mm():
    cal = drawn_calibration()
    assert cal.rms_m < 0.002
    rng = np.random.default_rng(0)
    for xy in rng.uniform([-0.55, -0.4], [0.55, 0.4], size=(10, 2)):
        found = vision.detect_object(vision.synthetic_frame(LAYOUT, xy), cal, height=0.0)
        assert np.linalg.norm(found - xy) < 0.005


def test_missing_marker_raises_detection_error_naming_it():
    frame = vision.synthetic_frame(LAYOUT, None)
    frame[:120, 500:] = 150  # paint over the +x+y marker (id 2)
    with pytest.raises(DetectionError, match=r"markers \[2\]"):
        vision.calibrate(frame, LAYOUT)


def test_two_blobs_or_none_raise_detection_error():
    cal = drawn_calibration()
    a = vision.synthetic_frame(LAYOUT, (0.2, 0.1))
    b = vision.synthetic_frame(LAYOUT, (-0.2, -0.1))
    two = np.where((b != 150).any(axis=2, keepdims=True) & (a == 150).all(axis=2, keepdims=True),
                   b, a)
    with pytest.raises(DetectionError, match="2 candidate blobs"):
        vision.detect_object(two, cal, 0.0)
    with pytest.raises(DetectionError, match="object not found"):
        vision.detect_object(vision.synthetic_frame(LAYOUT, None), cal, 0.0)


def test_parallax_correction_moves_points_towards_the_nadir():
    cal = vision.Calibration(np.eye(3), 0.0, (640, 480), np.array([0.0, 0.0, 1.6]), LAYOUT)
    assert cal.correct_parallax(np.array([0.8, -0.4]), 0.16) == pytest.approx([0.72, -0.36])
    no_cam = vision.Calibration(np.eye(3), 0.0, (640, 480), None, LAYOUT)
    with pytest.raises(CalibrationError, match="camera position"):
        no_cam.correct_parallax(np.array([0.1, 0.1]), 0.05)


def test_calibration_file_round_trip_and_refusal(tmp_path):
    cal = drawn_calibration()
    cal.save(tmp_path / "cal.json")
    back = vision.Calibration.load(tmp_path / "cal.json")
    assert np.allclose(back.homography, cal.homography) and back.layout == cal.layout
    with pytest.raises(CalibrationError, match="RMS"):
        vision.Calibration.load(tmp_path / "cal.json", max_rms_m=1e-9)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(CalibrationError):
        vision.Calibration.load(tmp_path / "bad.json")


def test_wrong_frames_are_refused():
    cal = drawn_calibration()
    with pytest.raises(DetectionError):
        vision.detect_object(np.zeros((480, 640), np.uint8), cal, 0.0)
    with pytest.raises(CalibrationError, match="frame size"):
        vision.detect_object(np.zeros((240, 320, 3), np.uint8), cal, 0.0)
