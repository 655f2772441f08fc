"""The table-to-robot transform by touching the marker centres (``iida_lite.robot.cell``) and
its command, against fake ur_rtde modules."""

import argparse
import json
import math

import numpy as np
import pytest

from iida_lite.robot.catalogue import MARKER_CENTERS
from iida_lite.robot.cell import CellCalibration, fit_rigid, touch_points
from iida_lite.robot.contract import CalibrationError
from tests.robot_fakes import FakeWorld, install_fake_ur


def a_cell(yaw=0.3, t=(0.1, 0.75, -0.02)) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.eye(4)
    out[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    out[:3, 3] = t
    return out


TABLE = np.array([[x, y, 0.0] for x, y in MARKER_CENTERS])


def touched(cell, noise_m=0.0, seed=0):
    rng = np.random.default_rng(seed)
    return TABLE @ cell[:3, :3].T + cell[:3, 3] + rng.normal(0, noise_m, TABLE.shape)


def test_the_fit_recovers_a_known_cell_within_the_touch_error():
    cell = a_cell()
    t, res = fit_rigid(TABLE, touched(cell))
    assert np.allclose(t, cell, atol=1e-12) and res.max() < 1e-12
    t, res = fit_rigid(TABLE, touched(cell, noise_m=0.001))  # 1 mm touches (module docstring)
    centre = np.array([0.0, 0.0, 0.0, 1.0])
    assert np.linalg.norm((t - cell) @ centre) < 0.002  # about 1 mm at the table's centre
    assert np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3)) and np.linalg.det(t[:3, :3]) > 0


def test_bad_touches_are_refused_naming_the_point():
    base = touched(a_cell())
    base[2] += [0.0, 0.01, 0.0]  # point 2 touched 1 cm off
    with pytest.raises(CalibrationError, match="point 2 is off"):
        CellCalibration.fit(TABLE, base)
    with pytest.raises(CalibrationError, match="at least 3"):
        fit_rigid(TABLE[:2], base[:2])
    line = np.array([[0, 0, 0], [0.5, 0, 0], [1.0, 0.001, 0]], dtype=float)
    with pytest.raises(CalibrationError, match="collinear"):
        fit_rigid(line, line + 0.1)


def test_a_cell_file_round_trips_and_a_foreign_one_is_refused(tmp_path):
    cal = CellCalibration.fit(TABLE, touched(a_cell(), 0.0005))
    back = CellCalibration.load(cal.save(tmp_path / "cell.json"))
    assert back.base_from_table == cal.base_from_table and back.rms_m == cal.rms_m
    doc = json.loads((tmp_path / "cell.json").read_text())
    doc["base_from_table"][0] = 2.0  # a scaled axis: not rigid
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="not a rigid transform"):
        CellCalibration.load(tmp_path / "bad.json")
    doc = json.loads((tmp_path / "cell.json").read_text())
    doc["base_from_table"][0] = -doc["base_from_table"][0]  # a mirrored x axis
    doc["base_from_table"][4] = -doc["base_from_table"][4]
    doc["base_from_table"][8] = -doc["base_from_table"][8]
    (tmp_path / "mirror.json").write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="without reflection"):
        CellCalibration.load(tmp_path / "mirror.json")
    (tmp_path / "other.json").write_text('{"format": "something"}')
    with pytest.raises(CalibrationError, match="not an iida-lite cell calibration file"):
        CellCalibration.load(tmp_path / "other.json")


def test_the_touch_procedure_reads_poses_and_never_moves(monkeypatch):
    cell = a_cell()
    base = iter(touched(cell, 0.0005))
    current = {}
    table, measured = touch_points(lambda: [*current["p"], math.pi, 0, 0],
                                   ask=lambda q: current.update(p=next(base)))
    assert np.allclose(table, TABLE) and np.allclose(fit_rigid(table, measured)[0], cell,
                                                     atol=2e-3)


def test_the_calibrate_table_command_writes_a_cell_the_backend_loads(monkeypatch, tmp_path,
                                                                    capsys):
    """``robot calibrate-table --robot ur`` against the fakes (an operator answering each
    prompt by moving the fake arm's TCP), then ``--cell`` into the UR backend's config."""
    import iida_lite.robot.cli as cli

    world = install_fake_ur(monkeypatch, FakeWorld())
    cell = a_cell()
    targets = iter(touched(cell, 0.0005))
    monkeypatch.setattr("builtins.input", lambda q: setattr(
        world, "pose", [*next(targets), math.pi, 0.0, 0.0]) or "")
    out = tmp_path / "cell.json"
    args = argparse.Namespace(action="calibrate-table", robot="ur", host="10.0.0.7",
                              out=str(out))
    assert cli.main(args) == 0
    assert "RMS residual" in capsys.readouterr().out
    assert world.motion_calls() == [] and "RTDEControlInterface" not in world.names()
    made = cli._make(argparse.Namespace(robot="ur", host="10.0.0.7", calibration=None,
                                        cell=str(out), camera_index=0, camera_xyz=None,
                                        tcp_offset=[0, 0, 0.1, 0, 0, 0], payload_kg=0.4),
                     dry_run=True)
    assert made.config.tcp_offset == (0, 0, 0.1, 0, 0, 0) and made.config.payload_kg == 0.4
    assert np.allclose(np.reshape(made.config.base_from_table, (4, 4)), cell, atol=2e-3)
    assert made.describe()["config"]["base_from_table"] == made.config.base_from_table
    sim = argparse.Namespace(action="calibrate-table", robot="sim", host="x", out=None)
    with pytest.raises(ValueError, match="--robot ur"):
        cli._calibrate_table(sim)
