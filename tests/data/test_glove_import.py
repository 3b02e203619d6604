import json

import numpy as np
import pytest

from dextag.data.demo import FIELDS
from dextag.data.importers.wuji_glove import ImportConfig, import_recording
from dextag.data.recording import read_recording
from dextag.data.recording_gen import GenConfig, _true_motion, generate_streams, write_recording
from dextag.data.store import write_dataset
from dextag.data.validate import validate_file
from dextag.errors import DextagError

OFFSETS = {"glove": 0.0, "tracker": 0.25, "camera": -0.15}


@pytest.fixture(scope="module")
def streams():
    return generate_streams(3, GenConfig(duration=2.0, clock_offsets=OFFSETS))


def test_jsonl_and_mcap_import_to_the_same_demo(tmp_path, streams):
    cfg = ImportConfig(clock_offsets=OFFSETS)
    demos = {}
    for fmt in ("jsonl", "mcap"):
        path = write_recording(tmp_path / f"r.{fmt}", streams, fmt)
        demos[fmt] = import_recording(path, cfg)
    assert len(demos["jsonl"]) == len(demos["mcap"]) >= 1
    for a, b in zip(demos["jsonl"], demos["mcap"]):
        for name in FIELDS:
            x, y = getattr(a, name), getattr(b, name)
            assert (x is None and y is None) or x.tobytes() == y.tobytes(), name
        assert a.extras.keys() == b.extras.keys()
    out = write_dataset(tmp_path / "d.h5", demos["mcap"])
    assert validate_file(str(out)) == []


def test_recording_roundtrip_converts_quaternions(tmp_path, streams):
    back = read_recording(write_recording(tmp_path / "r.mcap", streams, "mcap"))
    assert np.array_equal(back.tracker_quat, streams.tracker_quat)  # wxyz in memory, xyzw on disk
    assert np.array_equal(back.tactile, streams.tactile, equal_nan=True)
    assert np.array_equal(back.object_lost, streams.object_lost)
    line = (tmp_path / "r.jsonl")
    write_recording(line, streams, "jsonl")
    first_tracker = next(ln for ln in line.read_text().splitlines() if "/tracker/pose" in ln)
    import json
    q = json.loads(first_tracker)["quat_xyzw"]
    assert q[3] == streams.tracker_quat[0, 0]


def test_clock_offsets_and_controller_to_wrist_recover_the_truth(tmp_path, streams):
    path = write_recording(tmp_path / "r.jsonl", streams, "jsonl")
    demo = max(import_recording(path, ImportConfig(clock_offsets=OFFSETS)), key=lambda d: d.num_frames)
    truth = _true_motion(np.linspace(0, 2.0, 2001), np.random.default_rng(np.random.default_rng(3).integers(2**31)))
    want = np.stack([np.interp(demo.t, np.linspace(0, 2.0, 2001), truth["wrist_pos"][:, k]) for k in range(3)], -1)
    assert np.abs(demo.wrist_pos - want).max() < 2e-3
    wrong = max(import_recording(path, ImportConfig()), key=lambda d: d.num_frames)  # offsets ignored
    want_w = np.stack([np.interp(wrong.t, np.linspace(0, 2.0, 2001), truth["wrist_pos"][:, k]) for k in range(3)], -1)
    assert np.abs(wrong.wrist_pos - want_w).max() > 5 * np.abs(demo.wrist_pos - want).max()


def test_short_gap_interpolated_and_flagged(tmp_path):
    s = generate_streams(1, GenConfig(duration=2.0, object_lost_bursts=0))
    s.object_lost[20:22] = True  # 3 camera periods = 0.1 s span: short
    demos = import_recording(write_recording(tmp_path / "r.jsonl", s), ImportConfig())
    assert len(demos) == 1
    assert demos[0].extras["filled_object"].any() and not demos[0].extras["filled_tactile"].any()


def test_long_gap_splits_or_errors(tmp_path):
    s = generate_streams(2, GenConfig(duration=3.0, object_lost_bursts=0, long_gap=(1.2, 1.6)))
    path = write_recording(tmp_path / "r.mcap", s, "mcap")
    report = []
    demos = import_recording(path, ImportConfig(), report=report)
    assert [d.demo_id for d in demos] == ["rec0002-0", "rec0002-1"]
    assert demos[0].t[-1] < 1.2 and demos[1].t[0] > 1.6
    assert any("gap longer than" in line and "object" in line for line in report)
    with pytest.raises(DextagError, match="gap longer than"):
        import_recording(path, ImportConfig(long_gaps="error"))


def test_bad_recording_messages(tmp_path, streams):
    path = write_recording(tmp_path / "r.jsonl", streams, "jsonl")
    lines = path.read_text().splitlines()
    lines[3] = lines[3].replace('"stamp"', '"stamp_"')
    path.write_text("\n".join(lines))
    with pytest.raises(DextagError, match=r"r.jsonl:line 4 .*stamp: expected a finite number"):
        import_recording(path)


def test_controller_to_wrist_rotation_and_config_file(tmp_path):
    from dextag.data.importers.wuji_glove import load_import_config

    c2w = {"controller_to_wrist_pos": [0.05, -0.01, 0.03], "controller_to_wrist_quat": [0.9238795325112867, 0.0, 0.3826834323650898, 0.0]}
    gen = GenConfig(duration=1.0, object_lost_bursts=0, controller_to_wrist_pos=tuple(c2w["controller_to_wrist_pos"]),
                    controller_to_wrist_quat=tuple(c2w["controller_to_wrist_quat"]))
    s = generate_streams(4, gen)
    cfg_path = tmp_path / "cfg.json"
    cfg_path.write_text(json.dumps(c2w))
    demo = import_recording(write_recording(tmp_path / "r.jsonl", s), load_import_config(str(cfg_path)))[0]
    grid = np.linspace(0, 1.0, 2001)
    truth = _true_motion(grid, np.random.default_rng(np.random.default_rng(4).integers(2**31)))
    want = np.stack([np.interp(demo.t, grid, truth["wrist_pos"][:, k]) for k in range(3)], -1)
    assert np.abs(demo.wrist_pos - want).max() < 2e-3
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"max_gapp": 1}))
    with pytest.raises(DextagError, match="max_gapp"):
        load_import_config(str(bad))


def test_writer_rejects_malformed_streams(tmp_path):
    s = generate_streams(0, GenConfig(duration=0.5))
    s.fingertip_conf = s.fingertip_conf[:, :4]
    with pytest.raises(DextagError, match="fingertip_conf: expected a numeric array of shape"):
        write_recording(tmp_path / "r.jsonl", s)
    assert not (tmp_path / "r.jsonl").exists()
