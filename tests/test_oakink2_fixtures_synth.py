"""OakInk2-format trees from the synthetic demonstration generator read back through the real OakInk2 importer: the
imported demos are the generated primitives (object path, wrist, fingertips in the world), up to the importer's
documented placement (object start at the origin, lowest point on the table) and its palm-frame convention."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from dextag.data.demo import PHASES
from dextag.data.importers.oakink2 import OakInk2Config, import_oakink2
from dextag.errors import DextagError
from dextag.geometry import quat_angle, quat_apply, quat_conj, quat_mul
from dextag.synth.config import SynthConfig
from dextag.synth.generate import _Context
from dextag.synth.oakink2 import CATEGORY_PHASES, cut, draw_primitive, generate_tree, main

KINEMATIC = dataclasses.replace(SynthConfig(), max_attempts=0)  # no physics attempt: the kinematic plans (fast)


def _world_tips(wrist_pos, wrist_quat, tips_local):
    q = torch.as_tensor(wrist_quat)[:, None].expand(-1, 5, 4)
    return np.asarray(wrist_pos)[:, None] + quat_apply(q, torch.as_tensor(tips_local)).numpy()


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("oak_synth")
    summary = generate_tree(root, {"spoon": 1, "stick": 1}, seed=0, cfg=KINEMATIC, fallback="kinematic", progress=False)
    return root, summary


def test_the_tree_reads_back_through_the_importer_as_the_generated_primitives(tree, tmp_path):
    root, summary = tree
    assert (root / "SYNTHETIC_FIXTURE.txt").exists()
    assert json.loads((root / "fixture_summary.json").read_text()) == summary
    assert [s["category"] for s in summary["sequences"]] == ["spoon", "stick"]
    assert all(not s["physics_checked"] for s in summary["sequences"])  # max_attempts 0: kinematic, and it says so
    report = import_oakink2(OakInk2Config(root=root, objects="builtin", categories=("spoon", "stick")), progress=False)
    assert report.skipped == [] and [d.object for d in report.demos] == ["spoon", "stick"]
    for demo, seq in zip(report.demos, summary["sequences"]):
        ctx = _Context.build(seq["category"], "clean", 0, tmp_path, KINEMATIC)
        truth = draw_primitive(ctx, seq["demo_index"], CATEGORY_PHASES[seq["category"]], "kinematic").truth
        m = truth.motion
        assert demo.fps == m.fps and abs(demo.t[-1] - m.t[-1]) < 1.0 / m.fps + 1e-9
        assert 2.0 < demo.t[-1] < 8.0  # a primitive of several seconds (grasp and lift; stick: and turn)
        n = min(len(demo.t), len(m.t))
        shift = demo.object_pos[0] - m.object_pos[0]  # the importer's placement: start xy at 0, lowest point z = 0
        # (z: the object rests on the table, its lowest point 0.5 mm above it, never below: `object_in_table`)
        assert np.abs(shift[:2] + m.object_pos[0, :2]).max() < 1e-6 and abs(shift[2]) < 1e-3
        np.testing.assert_allclose(demo.object_pos[:n], m.object_pos[:n] + shift, atol=1e-3)
        assert quat_angle(torch.as_tensor(demo.object_quat[:n]), torch.as_tensor(truth.object_quat[:n])).max() < 1e-2
        np.testing.assert_allclose(demo.wrist_pos[:n], m.wrist_pos[:n] + shift, atol=1e-3)
        tips = _world_tips(demo.wrist_pos[:n], demo.wrist_quat[:n], demo.fingertip_pos[:n])
        want = _world_tips(m.wrist_pos[:n], truth.wrist_quat[:n], truth.tip_pos[:n]) + shift
        # the 50 -> 120 -> 50 Hz resampling (joint angles interpolated at 120 Hz, then the importer's linear
        # resampling of world keypoints) smooths the kinematic plan's fastest finger steps: up to 1 cm on the ~1 % of
        # frames where a finger jumps within one 20 ms frame; elsewhere the tips are the same points
        err = np.linalg.norm(tips - want, axis=-1)
        assert np.quantile(err, 0.98) < 0.01 and err.mean() < 1e-3 and err.max() < 0.03  # measured 5.7 mm (98 %), 21.4 mm max
        # the palm frame rebuilt from the MANO-ordered joints is the generator's up to a near-constant rotation (the
        # MCP joints move a little with finger abduction, as MANO's do: measured <= 0.024 rad over a grasp)
        rel = quat_mul(quat_conj(torch.as_tensor(truth.wrist_quat[:n])), torch.as_tensor(demo.wrist_quat[:n]))
        angle = quat_angle(rel, rel[:1].expand_as(rel))
        assert angle.max() < 0.05 and 0.0 < quat_angle(rel[:1], torch.tensor([[1.0, 0, 0, 0]])).item() < 0.3
        # the human fingertip-object distance of ManipTrans' contact weight: the grasping tips reach the object
        dist = demo.extras["fingertip_object_dist"]
        assert dist.shape == (len(demo.t), 5) and dist[:, :2].min() < 0.01


def test_cut_keeps_the_leading_phases_and_refuses_others(tmp_path):
    ctx = _Context.build("stick", "clean", 0, tmp_path, KINEMATIC)
    from dextag.synth.generate import plan_rng
    from dextag.synth.script import DemoScripter

    plan = DemoScripter(ctx.hands[0], ctx.obj, ctx.cfg.fps, plan_rng(0, 0, 0)).build()
    short = cut(plan, ("approach", "pickup"))
    assert set(short.phase.tolist()) == {PHASES.index("approach"), PHASES.index("pickup")}
    assert len(short.t) == int(np.isin(plan.phase, [1, 2]).sum()) and len(short.t) < len(plan.t)
    with pytest.raises(DextagError, match="expected a plan that starts with one of"):
        cut(plan, ("place",))


def test_cli_rejects_no_categories_and_unknown_ones(tmp_path):
    with pytest.raises(DextagError, match="expected at least one positive count"):
        main([str(tmp_path / "t"), "--cup", "0", "--spoon", "0", "--stick", "0"])
    with pytest.raises(DextagError, match="expected some of cup, spoon, stick"):
        generate_tree(tmp_path / "u", {"pen": 1}, cfg=KINEMATIC)


@pytest.mark.slow
def test_physics_checked_draw_records_why_plans_fail(tmp_path):
    """One plan per index simulated in physics, then (where it failed) the kinematic fallback, listed as such."""
    cfg = dataclasses.replace(SynthConfig(), max_attempts=1)
    summary = generate_tree(tmp_path / "p", {"stick": 1}, cfg=cfg, fallback="kinematic", progress=False)
    cat = summary["categories"]["stick"]
    assert cat["plans_simulated"] >= 1 and cat["kept"] == 1
    assert cat["kept_physics_checked"] + cat["kept_kinematic"] == 1
    assert sum(cat["rejections"].values()) >= cat["kept_kinematic"]


@pytest.mark.parametrize("category", ["stick", "cup"])
def test_a_generated_primitive_holds_in_physics(category, tmp_path):
    """One plan of the generator on the stick / cup (demo 0, attempt 0) simulated in MuJoCo with the human hand, the
    object free: it follows the plan through the grasp, the lift and the turn, and passes the pen / hammer demos'
    rules and the consistency replay (these objects' grasp config: `synth.motion.PLANS`)."""
    cfg = dataclasses.replace(SynthConfig(), max_attempts=1)
    ctx = _Context.build(category, "clean", 0, tmp_path, cfg)
    d = draw_primitive(ctx, 0, CATEGORY_PHASES[category])
    assert d.truth is not None and d.physics and d.rejections == []
    m = d.truth.motion
    assert d.truth.object_clearance.max() > 0.08  # lifted by the hand in physics, not by a script
    assert d.truth.object_clearance.min() > -cfg.max_penetration
    assert 4.0 < m.t[-1] < 8.0 and {PHASES[p] for p in np.unique(m.phase)} == set(CATEGORY_PHASES[category])


def test_the_spoon_plan_stays_above_the_table(tmp_path):
    """The spoon's scooping start tilts it tip down; its bowl reaches past the handle's end, which alone used to be
    kept on the table: the plans pushed the bowl 10-12 mm into it from the reorientation on."""
    ctx = _Context.build("spoon", "clean", 0, tmp_path, KINEMATIC)
    from dextag.synth.generate import plan_rng
    from dextag.synth.script import DemoScripter
    from dextag.synth.truth import object_clearance

    plan = DemoScripter(ctx.hands[0], ctx.obj, ctx.cfg.fps, plan_rng(0, 0, 0)).build()
    functional = plan.phase == PHASES.index("functional")
    clearance = object_clearance(ctx.obj, plan)
    assert clearance.min() > -0.0005 and clearance[functional].min() < 0.01  # above it, and down near it to scoop
