"""Retargeting clean synthetic demos: fingertips within 10 mm (mean), a full 27-D reference, the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from dextag.cli import main as dextag
from dextag.data.store import open_dataset


@pytest.fixture(scope="module")
def clean_pair(tmp_path_factory):
    from dextag.synth.generate import SynthConfig, synthesize_dataset

    root = tmp_path_factory.mktemp("retarget")
    src = root / "pen.h5"
    synthesize_dataset("pen", 1, "clean", 21, src, root / "raw", SynthConfig(demonstrators=1), progress=False)
    return root, src


def test_retarget_clean_demo(clean_pair):
    root, src = clean_pair
    out = root / "pen_ref.h5"
    assert dextag(["retarget", str(src), "--out", str(out)]) == 0
    assert dextag(["data", "validate", str(out)]) == 0
    for demo in open_dataset(out):
        assert demo.is_reference
        assert demo.hand_qpos.shape == (demo.num_frames, 20) and demo.arm_qpos.shape == (demo.num_frames, 7)
        res = demo.extras["retarget_tip_residual"]
        assert res.mean() < 0.010  # acceptance: retargeted fingertips within 10 mm (mean) of the targets
        # unreachable frames are the ones whose palm misses the wrist pose beyond the tolerances (reported, not
        # hidden); elsewhere the palm is on the wrist pose and the joints move continuously
        from dextag.kinematics.ik import ArmIKConfig

        tol = ArmIKConfig()
        bad = demo.extras["arm_unreachable"].astype(bool)
        off = (demo.extras["arm_palm_pos_error"] > tol.reach_pos_tol) | (demo.extras["arm_palm_rot_error"] > tol.reach_rot_tol)
        np.testing.assert_array_equal(bad, off)
        assert bad.mean() < 0.5
        ok = ~bad[1:] & ~bad[:-1]
        assert np.abs(np.diff(demo.arm_qpos, axis=0))[ok].max() < 0.5  # continuity: no branch jumps


def test_retarget_cli_bad_input(tmp_path, capsys):
    assert dextag(["retarget", str(tmp_path / "none.h5"), "--out", str(tmp_path / "o.h5")]) == 2
    assert "expected a dataset file" in capsys.readouterr().err


def test_arm_tracking_recovers_a_reachable_path_from_a_far_start():
    """Palm targets from FK of a smooth joint path that starts far from home (another IK branch): every frame
    is reached, the path stays continuous, and two demos of different length batch together."""
    import torch

    from dextag.geometry import mat_to_quat
    from dextag.kinematics.chain import XARM_HOME
    from dextag.retarget.reference import RetargetConfig, default_chains, retarget_arm_batch

    _, arm = default_chains()
    cfg = RetargetConfig()
    t = torch.linspace(0, 1, 90, dtype=torch.float64)[:, None]
    home = torch.tensor(XARM_HOME, dtype=torch.float64)
    start = home + torch.tensor([0.6, 0.4, -0.8, 0.5, 1.0, -0.3, 0.9], dtype=torch.float64)
    paths = [start + 0.4 * torch.sin(2 * torch.pi * t) * torch.tensor([1, 0.5, 0, 0.5, 0, 0.5, 1.0]), home + 0.3 * t[:60]]
    poses = [arm.fk(q)[:2] for q in paths]
    out = retarget_arm_batch([p.numpy() for p, _ in poses], [mat_to_quat(r).numpy() for _, r in poses], arm, cfg)
    for (q, pe, re, bad), path in zip(out, paths):
        assert q.shape == (len(path), 7)
        assert not bad.any()
        assert float(pe.max()) < cfg.arm_ik.reach_pos_tol and float(re.max()) < cfg.arm_ik.reach_rot_tol
        assert float((q[1:] - q[:-1]).abs().max()) <= cfg.max_joint_jump + 1e-9


def test_branch_choice_fewest_bad_then_travel_tolerance_then_home():
    import torch

    from dextag.retarget.reference import _choose_branch

    n_bad = torch.tensor([[0.0, 0.0, 0.0, 2.0], [1.0, 3.0, 1.0, 1.0]])
    travel = torch.tensor([[10.0, 10.5, 12.0, 1.0], [5.0, 1.0, 5.4, 9.0]])
    home = torch.tensor([[3.0, 1.0, 0.5, 0.0], [2.0, 0.0, 1.0, 0.1]])
    # demo 0: branch 3 has bad frames; 0 and 1 are within 10 % of the least travel (10), 2 is not: 1 is nearer home
    # demo 1: branches 0, 2, 3 have the fewest bad frames; 0 and 2 within 10 % of 5 (3 is not): 2 is nearer home
    assert _choose_branch(n_bad, travel, home, 0.1).tolist() == [1, 2]
    assert _choose_branch(n_bad, travel, home, 0.0).tolist() == [0, 0]  # no tolerance: least travel


def test_variants_with_the_same_start_share_an_arm_branch():
    """Two palm paths with the same first half (the same start) and different endings retarget to the same
    frame-0 arm posture."""
    import torch

    from dextag.geometry import mat_to_quat
    from dextag.kinematics.chain import XARM_HOME
    from dextag.retarget.reference import RetargetConfig, default_chains, retarget_arm_batch

    _, arm = default_chains()
    t = torch.linspace(0, 1, 40, dtype=torch.float64)[:, None]
    home = torch.tensor(XARM_HOME, dtype=torch.float64)
    common = home + 0.3 * t[:20] * torch.tensor([1.0, 0.5, 0, 0.5, 0, 0.5, 1.0], dtype=torch.float64)
    ends = [common[-1] + 0.2 * t[:20] * torch.tensor(d, dtype=torch.float64)
            for d in ([0, 0.3, 0, 0.2, 0, 0, 0.5], [0.4, 0, 0, 0, 0, 0.3, 0])]
    poses = [arm.fk(torch.cat([common, e]))[:2] for e in ends]
    out = retarget_arm_batch([p.numpy() for p, _ in poses], [mat_to_quat(r).numpy() for _, r in poses], arm,
                             RetargetConfig())
    torch.testing.assert_close(out[0][0][:10], out[1][0][:10], atol=0.02, rtol=0)
