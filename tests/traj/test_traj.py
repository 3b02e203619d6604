import dataclasses

import numpy as np
import pytest

from dextag.errors import DextagError
from dextag.paths.segments import ObjectTrajectory, rotate_np
from dextag.paths.writing import PenWritingConfig, text_tip_path
from dextag.traj.hammer import HammerGeometry, HammerSwingConfig, plan_hammer_swings
from dextag.traj.pen import PenGeometry, plan_pen_writing, tip_positions


def test_pen_tip_is_on_the_table_while_writing_and_lifted_between_strokes():
    geom = PenGeometry(tip_offset=0.06, radius=0.007)
    cfg = PenWritingConfig(text="HELLO", origin=(0.3, -0.1), letter_height=0.05, lift_height=0.02)
    tr = plan_pen_writing(cfg, geom)
    tip = tip_positions(tr, geom)
    assert tr.pen_down.any()
    # the tip is the end disc's centre: tilted 15 deg, its lowest rim point is r sin 15 deg = 1.81 mm below it
    contact = 0.007 * np.sin(np.radians(15.0)) + 0.0005
    np.testing.assert_allclose(tip[tr.pen_down, 2], contact, atol=1e-9)
    # every change from pen-down to pen-up rises to the lift height before moving on
    ups = np.flatnonzero(tr.pen_down[:-1] & ~tr.pen_down[1:])
    for i in ups[:-1]:
        nxt = np.flatnonzero(tr.pen_down[i + 1:])[0] + i + 1
        assert tip[i + 1:nxt, 2].max() == pytest.approx(contact + cfg.lift_height, abs=1e-6)
    # nowhere below the table; pen lies at rest (radius) at start and end
    assert tip[:, 2].min() >= -1e-9
    assert tr.object_pos[0, 2] == pytest.approx(geom.radius) and tr.object_pos[-1, 2] == pytest.approx(geom.radius)
    np.testing.assert_allclose(tr.object_pos[0], tr.object_pos[-1], atol=1e-9)
    # continuous: no jump larger than 1 cm between frames at 50 Hz
    assert np.linalg.norm(np.diff(tr.object_pos, axis=0), axis=1).max() < 0.01
    assert (np.abs(np.linalg.norm(tr.object_quat, axis=1) - 1) < 1e-9).all()
    assert tr.phase[0] == ObjectTrajectory.PHASES.index("approach")
    assert tr.phase[-1] == ObjectTrajectory.PHASES.index("release")


def test_pen_text_is_scaled_and_placed_by_arguments():
    cfg = PenWritingConfig(text="L", origin=(0.2, 0.1), letter_height=0.1, yaw=np.pi / 2)
    (stroke,) = text_tip_path(cfg)
    # L = (0,1) -> (0,0) -> (0.5,0); yaw 90 deg maps glyph x to world +y and glyph y to world -x
    np.testing.assert_allclose(stroke, [[0.1, 0.1, 0], [0.2, 0.1, 0], [0.2, 0.15, 0]], atol=1e-12)
    geom = PenGeometry()
    tr = plan_pen_writing(cfg, geom)
    tip = tip_positions(tr, geom)[tr.pen_down]
    assert tip[:, 0].min() == pytest.approx(0.1) and tip[:, 1].max() == pytest.approx(0.15)


def test_pen_writing_pose_tilts_the_tip_forward():
    geom = PenGeometry(pen_axis=(0.0, 0.0, 1.0))
    tr = plan_pen_writing(PenWritingConfig(text="I", tilt_deg=20.0), geom)
    i = np.flatnonzero(tr.pen_down)[0]
    axis_world = rotate_np(tr.object_quat[i], np.array([0.0, 0, 1]))
    # pen axis points down, 20 deg from vertical, tip leaning toward +x (the writing direction)
    assert np.degrees(np.arccos(-axis_world[2])) == pytest.approx(20.0, abs=1e-6)
    assert axis_world[0] > 0 and abs(axis_world[1]) < 1e-9


def test_pen_reorientation_turns_about_the_centre_without_twist():
    # resting along +y, writing with the tip down and forward along +x, 30 deg from vertical: the pen axis
    # turns by acos((0, 1, 0) . (sin 30, 0, -cos 30)) = 90 deg, and the whole rotation is that swing (no twist)
    geom = PenGeometry(pen_axis=(1.0, 0.0, 0.0))
    cfg = PenWritingConfig(text="I", start_yaw=np.pi / 2, yaw=0.0, tilt_deg=30.0)
    tr = plan_pen_writing(cfg, geom)
    i = np.flatnonzero(tr.pen_down)[0]
    w, v = tr.object_quat[i, 0], tr.object_quat[i, 1:]
    q_rest = tr.object_quat[0]
    rel = np.degrees(2 * np.arccos(np.clip(abs(np.dot(tr.object_quat[i], q_rest)), 0, 1)))
    assert rel == pytest.approx(90.0, abs=1e-4), (w, v)
    axis_world = rotate_np(tr.object_quat[i], np.array([1.0, 0, 0]))
    np.testing.assert_allclose(axis_world, [0.5, 0.0, -np.cos(np.radians(30))], atol=1e-9)
    # the centre (object origin) does not rise above the pickup height while the pen turns
    reorient = tr.phase == tr.PHASES.index("reorient")
    assert tr.object_pos[reorient, 2].max() <= geom.radius + cfg.pickup_height + 1e-9


def test_bad_pen_config_is_a_one_line_error():
    with pytest.raises(DextagError, match="letter_height"):
        PenWritingConfig(letter_height=0)


def test_hammer_swings_raise_the_head_about_the_grip():
    geom = HammerGeometry(handle_axis=(1.0, 0, 0), grip_offset=(0.08, 0, 0), rest_height=0.015)
    cfg = HammerSwingConfig(n_swings=2, raise_deg=30.0, strike_deg=10.0, lift_height=0.1)
    tr = plan_hammer_swings(cfg, geom)
    grip = tr.object_pos + rotate_np(tr.object_quat, np.broadcast_to(np.array(geom.grip_offset), tr.object_pos.shape))
    func = tr.phase == ObjectTrajectory.PHASES.index("functional")
    # the grip point stays fixed while swinging
    np.testing.assert_allclose(grip[func], np.broadcast_to(grip[func][0], grip[func].shape), atol=1e-9)
    # the head (origin, -x of the grip) rises by 0.08 sin(30 deg) at the top of the swing
    head_rise = tr.object_pos[func, 2].max() - (cfg.lift_height + geom.rest_height)
    assert head_rise == pytest.approx(0.08 * np.sin(np.radians(30.0)), abs=1e-6)
    head_drop = (cfg.lift_height + geom.rest_height) - tr.object_pos[func, 2].min()
    assert head_drop == pytest.approx(0.08 * np.sin(np.radians(10.0)), abs=1e-6)
    np.testing.assert_allclose(tr.object_pos[-1], [0.0, 0.0, 0.015], atol=1e-9)


def test_cli_writes_a_valid_demo_file_and_png(tmp_path, capsys):
    from dextag.cli import main
    from dextag.data.store import open_dataset
    from dextag.data.validate import validate_file
    from dextag.traj.io import is_rule_based, traj_params

    out = tmp_path / "hello.h5"
    assert main(["traj", "pen", "--out", str(out), "--plan.text", "HI", "--plan.letter-height", "0.03"]) == 0
    assert validate_file(str(out)) == []
    assert (tmp_path / "hello.png").stat().st_size > 1000
    ds = open_dataset(out)
    demo = ds.load(ds.demo_ids[0])
    assert is_rule_based(demo) and not demo.is_reference and demo.object == "pen"
    assert traj_params(demo)["config"]["text"] == "HI"
    assert demo.extras["pen_down"].any()
    assert np.isfinite(demo.fingertip_pos).all() and np.isfinite(demo.wrist_pos).all()
    # bad input: one line, exit 2, nothing written
    bad = tmp_path / "bad.h5"
    assert main(["traj", "pen", "--out", str(bad), "--plan.text", "HI?"]) == 2
    assert "expected characters A-Z" in capsys.readouterr().err and not bad.exists()


def test_pen_geometry_from_the_catalogue_pen():
    from dextag.assets.objects import get_object
    from dextag.traj.io import hammer_geometry, pen_geometry

    g = pen_geometry(get_object("pen"))  # cylinder r 7 mm, half-length 70 mm along object x
    assert g.pen_axis == (1.0, 0.0, 0.0) and g.tip_offset == pytest.approx(0.07) and g.radius == pytest.approx(0.007)
    h = hammer_geometry(get_object("hammer"))  # head box at +x 0.125 m -> the handle points to -x
    np.testing.assert_allclose(h.handle_axis, [-1, 0, 0])
    np.testing.assert_allclose(h.grip_offset, [-0.06, 0, 0])


def test_placed_like_recovers_the_placement_of_a_planned_demo(tmp_path, capsys):
    """`--like`: a plan placed like a demo gets that demo's pen rest pose, lift, tilt, tip direction and first
    pen-down point; here the demo is itself a plan, so the fields come back (timings to the 2 mm lift threshold)."""
    from dextag.cli import main
    from dextag.traj.io import to_demo
    from dextag.traj.pen import placed_like

    geom = PenGeometry(pen_axis=(1.0, 0.0, 0.0), tip_offset=0.07, radius=0.007)
    src = PenWritingConfig(text="HELLO", origin=(-0.15, 0.02), yaw=0.3, tilt_deg=25.0, start_xy=(0.02, -0.03),
                           start_yaw=1.4, pickup_height=0.12, hold_time=1.5, transfer_time=0.8)
    demo = to_demo(plan_pen_writing(src, geom), "src", "pen")
    got = placed_like(PenWritingConfig(), geom, demo.object_pos, demo.object_quat, demo.phase, demo.fps)
    assert got.text == "HELLO" and got.letter_height == src.letter_height  # what is written is not copied
    assert got.start_xy == pytest.approx(src.start_xy, abs=1e-9) and got.start_yaw == pytest.approx(1.4, abs=1e-9)
    assert got.tilt_deg == pytest.approx(25.0, abs=1e-6) and got.yaw == pytest.approx(0.3, abs=1e-6)
    assert got.origin == pytest.approx(src.origin, abs=1e-6)  # the first pen-down point, same text
    assert got.pickup_height == pytest.approx(0.12, abs=1e-9)
    assert got.hold_time == pytest.approx(1.5, abs=0.2) and got.transfer_time == pytest.approx(0.8, abs=0.2)
    assert got.write_height == pytest.approx(0.0, abs=1e-9)  # the source writes on the table
    high = to_demo(plan_pen_writing(dataclasses.replace(src, write_height=0.03), geom), "high", "pen")
    got = placed_like(PenWritingConfig(), geom, high.object_pos, high.object_quat, high.phase, high.fps)
    assert got.write_height == pytest.approx(0.03, abs=1e-6)
    assert placed_like(PenWritingConfig(), geom, high.object_pos, high.object_quat, high.phase, high.fps,
                       keep_height=False).write_height == 0.0
    # the CLI: --like FILE --like-id ID; an unknown id is a one-line error, exit 2, nothing written
    from dextag.data.store import write_dataset

    refs = tmp_path / "refs.h5"
    write_dataset(refs, [demo])
    out = tmp_path / "hi.h5"
    assert main(["traj", "pen", "--out", str(out), "--plan.text", "HI", "--like", str(refs), "--like-id", "src"]) == 0
    assert "placed like src" in capsys.readouterr().out
    assert main(["traj", "pen", "--out", str(tmp_path / "bad.h5"), "--like", str(refs), "--like-id", "nope"]) == 2
    assert "expected a demo id" in capsys.readouterr().err and not (tmp_path / "bad.h5").exists()
    assert main(["traj", "pen", "--out", str(tmp_path / "p.h5"), "--like", str(refs), "--like-until", "reorient"]) == 0
    assert "poses through its reorient" in capsys.readouterr().out


def test_a_prefix_of_a_demo_runs_first_and_the_plan_goes_on_from_it():
    """`prefix` (`--like-until`): the given poses come first, frame for frame; after a prefix that ends in the
    reorientation the pen writes in the orientation it ends in; the whole path has no jump."""
    geom = PenGeometry(pen_axis=(1.0, 0.0, 0.0), tip_offset=0.07, radius=0.007)
    src = plan_pen_writing(PenWritingConfig(text="IO", tilt_deg=25.0), geom)
    turn = ObjectTrajectory.PHASES.index("reorient")
    for until in ("pickup", "reorient"):
        end = int(np.flatnonzero(src.phase == ObjectTrajectory.PHASES.index(until))[-1]) + 1
        prefix = (src.object_pos[:end], src.object_quat[:end], src.phase[:end])
        tr = plan_pen_writing(PenWritingConfig(text="HI", tilt_deg=25.0), geom, prefix)
        np.testing.assert_allclose(tr.object_pos[:end - 1], src.object_pos[:end - 1])
        assert np.linalg.norm(np.diff(tr.object_pos, axis=0), axis=1).max() < 0.01
        assert tr.pen_down.any() and not tr.pen_down[:end].any()
        if until == "reorient":
            first = np.flatnonzero(tr.pen_down)[0]
            q_end, q_write = src.object_quat[end - 1], tr.object_quat[first]
            assert abs(abs(np.dot(q_end, q_write)) - 1) < 1e-9 and src.phase[end - 1] == turn
