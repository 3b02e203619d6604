"""Synthetic demos: issue-4 rules on clean demos, calibration, determinism, the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from dextag.cli import main as dextag
from dextag.data.store import open_dataset
from dextag.data.demo import PHASES


@pytest.mark.parametrize("fixture", ["clean_pen", "clean_hammer"])
def test_clean_demos_meet_penetration_and_support_rules(fixture, request):
    path, summary = request.getfixturevalue(fixture)
    assert summary["n_demos"] == 2
    # a demo for which no plan held in physics within max_attempts is kept as a flagged failure, not a clean demo
    demos = [d for d in open_dataset(path) if d.demo_id not in summary["physics_failed_demos"]]
    assert demos
    for demo in demos:
        ex = demo.extras
        assert np.max(ex["true_penetration"]) <= 0.003  # never deeper than 3 mm into the object
        lifted = ex["true_object_clearance"] > 0.002  # the object's lowest point 2 mm above the table
        assert lifted.sum() > 0.3 * demo.num_frames  # the object really is picked up and moved
        touching = ex["true_finger_contact"].sum(1) + ex["true_palm_contact"]
        assert (touching[lifted] >= 2).all()  # off the table: >= 2 fingers, or a finger and the palm
        assert 5.0 <= demo.duration <= 15.0
        assert set(np.unique(demo.phase)) == {1, 2, 3, 4, 5}  # every phase, labelled
        assert PHASES[demo.phase[0]] == "approach" and PHASES[demo.phase[-1]] == "place"


@pytest.mark.parametrize("fixture", ["clean_pen", "clean_hammer"])
def test_physics_in_the_loop_reports_its_draws(fixture, request):
    _, summary = request.getfixturevalue(fixture)
    assert summary["physics"] is True
    from dextag.synth.generate import SynthConfig

    assert 1 <= summary["attempts_per_demo"] <= summary["max_attempts_used"] <= SynthConfig().max_attempts
    assert 0.0 < summary["plan_acceptance_rate"] <= 1.0
    assert len(summary["physics_failed_demos"]) < summary["n_demos"]  # most plans find one that holds in physics
    from dextag.assets.objects import get_object
    from dextag.data.qa import demo_stats, flags

    path, _ = request.getfixturevalue(fixture)
    for demo in open_dataset(path):  # a kept failed demonstration carries its share and QA flags it
        share = float(demo.extras["plan_share"][0])
        failed = demo.demo_id in summary["physics_failed_demos"]
        assert (share < 0.8) <= failed
        if not failed:  # an accepted demonstration picks the object up
            assert float(np.max(demo.extras["true_object_clearance"])) >= 0.02
        assert any("failed demonstration" in f for f in flags(demo_stats(demo, get_object(demo.object).parts), None)) == (share < 0.8)


def test_simulate_leaves_an_untouched_object_at_rest_and_the_palm_on_its_path():
    import torch

    from dextag.assets.objects import get_object
    from dextag.geometry import mat_to_quat
    from dextag.synth.human_hand import HumanHandParams
    from dextag.synth.object_geom import ObjectGeom
    from dextag.synth.replay import HandMotion, simulate
    from dextag.synth.script import DemoScripter

    torch.set_num_threads(1)
    obj = ObjectGeom.from_spec("pen", get_object("pen"))
    from dextag.synth.human_hand import HumanHand

    s = DemoScripter(HumanHand.build(HumanHandParams()), obj, 50.0, np.random.default_rng(0))
    o_pos, o_rot = s._rest_pose(np.zeros(2), np.pi / 2)
    T = 50
    wrist = np.array([-0.2, 0.0, 0.15]) + np.linspace(0, 1, T)[:, None] * np.array([0.0, 0.05, 0.0])
    motion = HandMotion(50.0, np.zeros((T, 20)), wrist, np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)),
                        np.tile(o_pos.numpy(), (T, 1)), np.tile(mat_to_quat(o_rot).numpy(), (T, 1)),
                        np.zeros((T, 5), bool), np.zeros((T, 5), bool))
    trace = simulate(motion, HumanHandParams(), "pen")
    assert np.abs(trace.object_pos - o_pos.numpy()).max() < 1e-3  # resting, nothing touches it
    assert np.linalg.norm(trace.palm_pos - wrist, axis=1).max() < 2e-3  # the palm weld follows the wrist path
    assert np.abs(trace.hand_q).max() < 0.05  # the finger servos hold the commanded (zero) joints


def _resting_pen_motion(T: int, lift: float):
    """A pen resting on the table, an open hand passing above it, and a plan that lifts the pen by `lift` m."""
    import torch

    from dextag.assets.objects import get_object
    from dextag.geometry import mat_to_quat
    from dextag.synth.human_hand import HumanHand, HumanHandParams
    from dextag.synth.object_geom import ObjectGeom
    from dextag.synth.replay import HandMotion
    from dextag.synth.script import DemoScripter

    torch.set_num_threads(1)
    obj = ObjectGeom.from_spec("pen", get_object("pen"))
    s = DemoScripter(HumanHand.build(HumanHandParams()), obj, 50.0, np.random.default_rng(0))
    o_pos, o_rot = s._rest_pose(np.zeros(2), np.pi / 2)
    ramp = np.linspace(0, 1, T)[:, None]
    wrist = np.array([-0.2, 0.0, 0.15]) + ramp * np.array([0.0, 0.05, 0.0])
    return HandMotion(50.0, np.zeros((T, 20)), wrist, np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)),
                      o_pos.numpy() + ramp * np.array([0.0, 0.0, lift]), np.tile(mat_to_quat(o_rot).numpy(), (T, 1)),
                      np.zeros((T, 5), bool), np.zeros((T, 5), bool))


def test_max_off_frames_hand_computed():
    from dextag.synth.truth import max_off_frames

    assert max_off_frames(10, 0.8) == 2  # 8 of 10 within still passes
    assert max_off_frames(11, 0.8) == 2  # 8.8 -> 9 within needed
    assert max_off_frames(5, 0.8) == 1
    assert max_off_frames(100, 1.0) == 0


def test_simulate_stops_early_once_the_plan_cannot_pass():
    from dextag.synth.human_hand import HumanHandParams
    from dextag.synth.replay import object_errors, simulate

    T = 60
    motion = _resting_pen_motion(T, lift=0.3)  # the plan lifts the pen 30 cm; nothing touches it: off plan
    full = simulate(motion, HumanHandParams(), "pen")
    early = simulate(motion, HumanHandParams(), "pen", max_off_frames=5, check_every=10)
    assert full.stopped_at is None and early.stopped_at is not None and early.stopped_at < T
    k = early.stopped_at
    np.testing.assert_array_equal(early.object_pos[:k], full.object_pos[:k])  # the same physics up to the stop
    for trace in (full, early):
        res = object_errors(trace.object_pos, trace.object_quat, motion.object_pos, motion.object_quat, "pen", 0.8)
        assert not res.passed and int((~res.within).sum()) > 5
    # a plan that holds is simulated to its end and unchanged by the limit
    still = _resting_pen_motion(T, lift=0.0)
    a = simulate(still, HumanHandParams(), "pen")
    b = simulate(still, HumanHandParams(), "pen", max_off_frames=0, check_every=10)
    assert b.stopped_at is None
    np.testing.assert_array_equal(a.object_pos, b.object_pos)


def test_clean_dataset_validates_and_has_no_measurement_noise(clean_pen):
    path, _ = clean_pen
    assert dextag(["data", "validate", str(path)]) == 0
    demo = next(iter(open_dataset(path)))
    # clean: measured = true up to resampling (device rates -> 50 Hz; fast finger closing frames differ most)
    tip_err = np.linalg.norm(demo.fingertip_pos - demo.extras["true_fingertip_pos"], axis=-1)
    assert tip_err.mean() < 1e-3
    assert np.linalg.norm(demo.object_pos - demo.extras["true_object_pos"], axis=-1).mean() < 1e-3


def test_background_calibration_removes_non_contact_energy(paper_pen):
    path, _ = paper_pen
    ds = open_dataset(path)
    assert ds.background is not None
    raw_e = cor_e = 0.0
    for demo in ds:
        ex = demo.extras
        none = ~ex["true_finger_contact"].astype(bool).any(1) & ~ex["true_palm_contact"].astype(bool)
        assert none.sum() > 20
        raw = np.nan_to_num(demo.tactile_raw[none]).clip(0, None)
        raw_e += float((raw.astype(np.float64) ** 2).sum())
        cor_e += float((demo.tactile[none].astype(np.float64) ** 2).sum())
    assert raw_e > 0
    assert 1.0 - cor_e / raw_e > 0.9


def test_paper_noise_is_present(paper_pen):
    path, _ = paper_pen
    demo = next(iter(open_dataset(path)))
    err = np.linalg.norm(demo.fingertip_pos - demo.extras["true_fingertip_pos"], axis=-1)
    assert 0.005 < err.mean() < 0.03  # EMF white noise + drift of the order of the 20 mm gate


def test_same_seed_same_data(tmp_path):
    from dextag.synth.generate import SynthConfig, synthesize_dataset

    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    cfg = SynthConfig(demonstrators=1)
    synthesize_dataset("pen", 1, "paper", 3, a, tmp_path / "ra", cfg, progress=False)
    synthesize_dataset("pen", 1, "paper", 3, b, tmp_path / "rb", cfg, progress=False)
    da, db = next(iter(open_dataset(a))), next(iter(open_dataset(b)))
    for name in ("wrist_pos", "fingertip_pos", "object_pos", "tactile_raw", "phase"):
        np.testing.assert_array_equal(getattr(da, name), getattr(db, name))


def test_workers_do_not_change_the_data(tmp_path):
    from dextag.synth.generate import SynthConfig, generate

    cfg = SynthConfig(demonstrators=2, physics=False)  # the kinematic plan: the same code path, seconds per demo
    one = generate("pen", 3, "paper", 5, tmp_path / "one", cfg, progress=False)
    two = generate("pen", 3, "paper", 5, tmp_path / "two", cfg, progress=False, workers=2)
    assert [p.name for p in one.demos] == [p.name for p in two.demos]
    for a, b in zip(one.demos + one.calibration, two.demos + two.calibration):
        assert a.read_bytes() == b.read_bytes()
    assert one.attempts == two.attempts and one.share_on_plan == two.share_on_plan
    # an interrupted run resumes: kept demos are not drawn again, a lost one is, other settings redraw all
    stamp = {p: p.stat().st_mtime_ns for p in one.demos}
    one.demos[1].unlink()
    again = generate("pen", 3, "paper", 5, tmp_path / "one", cfg, progress=False)
    assert again.demos[0].stat().st_mtime_ns == stamp[one.demos[0]]
    assert again.demos[1].read_bytes() == two.demos[1].read_bytes()
    assert again.attempts == one.attempts
    other = generate("pen", 3, "low", 5, tmp_path / "one", cfg, progress=False)
    assert other.demos[0].stat().st_mtime_ns != stamp[one.demos[0]]


def test_synth_cli_rejects_bad_input(tmp_path, capsys):
    assert dextag(["data", "synth", "--object", "pen", "--n", "0", "--out", str(tmp_path / "x.h5")]) == 2
    assert "expected a positive number" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()
    assert dextag(["data", "synth", "--n", "2", "--workers", "0", "--out", str(tmp_path / "x.h5")]) == 2
    assert "--workers: expected >= 1" in capsys.readouterr().err
    assert dextag(["data", "synth", "--object", "hammer", "--write-letters", "3", "--out", str(tmp_path / "x.h5")]) == 2
    assert "--write-letters: expected 0, or a positive count for --object pen" in capsys.readouterr().err
    assert dextag(["data", "synth", "--same-plan", "1", "0", "--out", str(tmp_path / "x.h5")]) == 2
    assert "--same-plan: expected a demo index and attempt >= 0 with --write-letters" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def test_pickup_grasp_on_the_table_keeps_the_pads_above_it():
    # synthesize_grasp(table=...): the hammer resting on the table, palm down; every pad centre clears the table
    import torch

    from dextag.assets.objects import get_object
    from dextag.synth.grasp import HandGeometry, synthesize_grasp
    from dextag.synth.human_hand import HumanHand, HumanHandParams
    from dextag.synth.object_geom import ObjectGeom
    from dextag.synth.motion import PLANS, _palm_down_rot
    from dextag.synth.script import DemoScripter

    torch.set_num_threads(1)
    hand = HumanHand.build(HumanHandParams())
    obj = ObjectGeom.from_spec("hammer", get_object("hammer"))
    s = DemoScripter(hand, obj, 50.0, np.random.default_rng(0))
    o_pos, o_rot = s._rest_pose(np.zeros(2), np.pi / 2)
    w_rot = _palm_down_rot(o_rot @ obj.handle_axis, torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64))
    template = PLANS["hammer"].pickup
    for table in (None, (o_rot[2], float(o_pos[2]))):
        g = synthesize_grasp(hand, HandGeometry.of(hand), obj, template, w_rot.T @ o_rot, np.random.default_rng(0),
                             n_candidates=10, table=table)
        w_r = o_rot @ g.obj_rot.T
        w_p = o_pos - w_r @ g.obj_pos
        pad_z = (w_p + hand.pad_chain.fk(g.q[None]).tip_pos[0] @ w_r.T)[list(template.contact_fingers), 2]
        if table is None:
            assert float(pad_z.min()) < hand.pad_radius  # the table-free grasp puts a pad centre under the table
        else:
            assert float(pad_z.min()) >= hand.pad_radius - 0.0005 and g.penetration <= 0.003


def test_word_tip_path_writes_the_font_letters():
    """`write_letters`: the pen-down tip path of a synthetic writing demo is the stroke font's word, scaled and
    placed (every pen-down point lies on a glyph stroke, and the strokes are drawn end to end)."""
    import torch

    from dextag.assets.objects import get_object
    from dextag.synth.human_hand import HumanHand, HumanHandParams
    from dextag.synth.object_geom import ObjectGeom
    from dextag.synth.script import DemoScripter
    from dextag.paths.font import layout_text

    torch.set_num_threads(1)
    obj = ObjectGeom.from_spec("pen", get_object("pen"))
    s = DemoScripter(HumanHand.build(HumanHandParams()), obj, 50.0, np.random.default_rng(3), write_letters=3)
    direction = 0.3
    tip = s._word_tip_path(torch.tensor([-0.1, 0.0, 0.12], dtype=torch.float64), direction)
    down = tip[:, 2] < 1e-9
    assert 0.3 < down.mean() < 0.9 and tip[:, 2].max() == pytest.approx(0.015)  # PenWritingConfig.lift_height
    # back into the glyph box: the first pen-down point is the first stroke's start
    strokes, _ = layout_text("".join(np.random.default_rng(3).choice(list("ABCDEFGHIJKLMNOPQRSTUVWXYZ"), 3)))
    c, s_ = np.cos(direction), np.sin(direction)
    first = tip[np.argmax(down), :2]
    local = (tip[down, :2] - first) @ np.array([[c, -s_], [s_, c]])  # rotate by -direction
    seg = np.concatenate([np.stack([a[:-1], a[1:]], 1) for a in strokes]) - strokes[0][0]
    height = np.linalg.norm(local, axis=1).max() / np.linalg.norm(np.concatenate(strokes) - strokes[0][0], axis=1).max()
    assert 0.03 <= height <= 0.04  # the drawn letter height
    p = local[:, None] / height
    a, b = seg[None, :, 0], seg[None, :, 1]
    u = np.clip(((p - a) * (b - a)).sum(-1) / np.maximum(((b - a) ** 2).sum(-1), 1e-12), 0, 1)
    dist = np.linalg.norm(p - (a + u[..., None] * (b - a)), axis=-1).min(1)
    assert dist.max() < 1e-6


def test_same_plan_variants_share_the_demo_up_to_what_they_write(tmp_path):
    """`same_plan`: two demos replay one plan (same demonstrator, pen placement, pickup, grasps) and write
    different words; approach and pickup are the same (to the device clocks' jitter, whose draws shift
    with the demo's length: < 1 mm where the pen moves fast)."""
    from dextag.data.store import open_dataset
    from dextag.synth.generate import SynthConfig, synthesize_dataset

    cfg = SynthConfig(physics=False, write_letters=2, same_plan=(3, 0))
    synthesize_dataset("pen", 2, "clean", 5, tmp_path / "v.h5", tmp_path / "raw", cfg, progress=False)
    a, b = open_dataset(tmp_path / "v.h5")
    first_write = int(np.flatnonzero(a.phase == 4)[0])
    assert first_write == int(np.flatnonzero(b.phase == 4)[0])
    lifted = int(np.flatnonzero(a.phase == 2)[-1])  # the end of the pickup (the reorientation heads for the word)
    assert lifted == int(np.flatnonzero(b.phase == 2)[-1])
    np.testing.assert_allclose(a.object_pos[:lifted], b.object_pos[:lifted], atol=1e-3)
    np.testing.assert_allclose(a.wrist_pos[:lifted], b.wrist_pos[:lifted], atol=1e-3)
    wa, wb = a.object_pos[a.phase == 4], b.object_pos[b.phase == 4]
    n = min(len(wa), len(wb))
    assert np.abs(wa[:n] - wb[:n]).max() > 0.01  # different words
