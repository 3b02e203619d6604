"""FoundationPose-style `ob_in_cam` pose directories + camera extrinsics -> the same object trajectory."""

import json

import numpy as np
import pytest
import torch

from dextag import geometry
from dextag.data.camera_calibration import CameraCalibration, load_camera_calibration
from dextag.data.importers.foundationpose import (object_in_world, pose_to_matrix, read_pose_dir, write_pose_dir)
from dextag.data.importers.wuji_glove import ImportConfig
from dextag.data.recording_gen import generate_streams, write_recording
from dextag.data.store import open_dataset
from dextag.errors import DextagError


def _camera_in_world(seed: int = 3) -> np.ndarray:
    """An overhead camera 0.8 m above the table looking down (optical z along -z world), yawed and tilted."""
    rng = np.random.default_rng(seed)
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # x right, y down (=-y world), z forward (=-z)
    tilt = geometry.quat_to_mat(geometry.axis_angle_to_quat(torch.tensor(rng.normal(0, 0.3, 3)))).numpy()
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = tilt @ down, [0.1, -0.2, 0.8]
    return T


def _write_calibration(path, T, parent="world"):
    path.write_text(CameraCalibration(parent, T).to_json())
    return path


def test_pose_directory_plus_extrinsics_imports_the_same_object_trajectory(tmp_path):
    from dextag.cli import main

    streams = generate_streams(7)
    cfg = ImportConfig()
    # the poses the normal import uses (valid, confident), seen by the camera
    ok = ~streams.object_lost & (streams.object_conf >= cfg.min_object_confidence)
    T_world_cam = _camera_in_world()
    ob_in_cam = np.linalg.inv(T_world_cam) @ pose_to_matrix(streams.object_pos[ok], streams.object_quat[ok])
    poses = write_pose_dir(tmp_path / "ob_in_cam", streams.object_t[ok], ob_in_cam)
    calib = _write_calibration(tmp_path / "camera.json", T_world_cam)
    rec_ref = write_recording(tmp_path / "ref.mcap", streams, "mcap")
    # the second recording's own object stream is wrong by 1 m: the pose files must replace it
    streams.object_pos = streams.object_pos + 1.0
    rec_cam = write_recording(tmp_path / "cam.mcap", streams, "mcap")
    assert main(["data", "import", str(rec_ref), "--out", str(tmp_path / "ref.h5")]) == 0
    assert main(["data", "import", str(rec_cam), "--object-poses", str(poses), "--camera-calibration", str(calib),
                 "--out", str(tmp_path / "cam.h5")]) == 0
    ref, cam = open_dataset(tmp_path / "ref.h5").load("rec0007"), open_dataset(tmp_path / "cam.h5").load("rec0007")
    np.testing.assert_array_equal(ref.t, cam.t)  # the time stamps came through
    assert np.abs(ref.object_pos - cam.object_pos).max() < 1e-6
    angle = geometry.quat_angle(torch.from_numpy(ref.object_quat), torch.from_numpy(cam.object_quat))
    assert float(angle.max()) < 1e-6
    np.testing.assert_array_equal(ref.wrist_pos, cam.wrist_pos)


def test_nanosecond_stems_and_the_table_frame_mapping(tmp_path):
    T_world_cam = _camera_in_world(1)
    obj = pose_to_matrix(np.array([[0.05, 0.02, 0.007]]), np.array([[np.cos(0.2), 0, 0, np.sin(0.2)]]))
    d = tmp_path / "fp"
    d.mkdir()
    np.savetxt(d / "1581120424100262102.txt", (np.linalg.inv(T_world_cam) @ obj)[0])  # FoundationPose's default %.18e
    t, T = read_pose_dir(d)
    assert t[0] == pytest.approx(1581120424.100262102) and T.shape == (1, 4, 4)
    pos, quat = object_in_world(CameraCalibration("world", T_world_cam), T)
    np.testing.assert_allclose(pos[0], [0.05, 0.02, 0.007], atol=1e-12)
    np.testing.assert_allclose(quat[0], [np.cos(0.2), 0, 0, np.sin(0.2)], atol=1e-12)


@pytest.mark.parametrize("edit, field", [
    (lambda d: d.update(parent="camera_link"), "parent"),
    (lambda d: d.update(camera_in_parent=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]), "camera_in_parent"),
    (lambda d: d["camera_in_parent"][0].__setitem__(0, 2.0), "camera_in_parent"),  # scaled: not a rotation
    (lambda d: d["camera_in_parent"][0].__setitem__(3, 800.0), "camera_in_parent"),  # millimetres
    (lambda d: d.update(schema_version=7), "schema_version"),
    (lambda d: d.update(extra=1), "expected keys"),
])
def test_a_bad_calibration_file_is_one_line_naming_the_field(tmp_path, edit, field):
    doc = json.loads(CameraCalibration("world", _camera_in_world()).to_json())
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(DextagError) as err:
        load_camera_calibration(path)
    assert str(path) in str(err.value) and field in str(err.value) and "\n" not in str(err.value)


def test_bad_pose_files_and_a_wrist_calibration_are_refused_by_the_cli(tmp_path, capsys):
    from dextag.cli import main

    streams = generate_streams(1)
    rec = write_recording(tmp_path / "r.mcap", streams, "mcap")
    poses = tmp_path / "poses"
    poses.mkdir()
    (poses / "000001.txt").write_text("1 0 0\n0 1 0\n")
    (poses / "timestamps.txt").write_text("000001 0.5\n")
    calib = _write_calibration(tmp_path / "c.json", _camera_in_world())
    argv = ["data", "import", str(rec), "--out", str(tmp_path / "o.h5"), "--object-poses", str(poses),
            "--camera-calibration", str(calib)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "000001.txt" in err and "16 numbers" in err
    np.savetxt(poses / "000001.txt", np.eye(4))
    wrist = _write_calibration(tmp_path / "w.json", np.eye(4), parent="palm")
    assert main(argv[:-1] + [str(wrist)]) == 2
    assert "parent" in capsys.readouterr().err and not (tmp_path / "o.h5").exists()
    bad = tmp_path / "nan.json"
    bad.write_text('{"schema": "dextag.camera_calibration", "schema_version": 1, "parent": "world", '
                   '"camera_in_parent": [[NaN, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}')
    assert main(argv[:-1] + [str(bad)]) == 2
    assert "finite" in capsys.readouterr().err
