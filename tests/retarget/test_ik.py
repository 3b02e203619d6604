"""Batched IK: exact targets are reached, pinch distances kept, limits respected, unreachable flagged."""

from __future__ import annotations

import torch

from dextag.retarget.ik import ArmIKConfig, HandIKConfig, solve_arm, solve_hand
from dextag.retarget.kinematics import XARM_HOME, ArmChain, HandChain
from dextag.retarget.reference import moving_average


def test_hand_ik_reaches_fk_targets_within_limits():
    hand = HandChain.wuji()
    g = torch.Generator().manual_seed(0)
    q_true = hand.lower + (hand.upper - hand.lower) * (0.1 + 0.8 * torch.rand(200, 20, generator=g, dtype=torch.float64))
    targets = hand.fk(q_true).tip_pos
    q, res = solve_hand(hand, targets, hand.mid().expand(200, 20).clone(), cfg=HandIKConfig(iters=20))
    assert res.mean() < 1e-3
    assert (q >= hand.lower - 1e-9).all() and (q <= hand.upper + 1e-9).all()


def test_pinch_term_keeps_thumb_index_vector():
    hand = HandChain.wuji()
    q = hand.mid()[None].clone()
    targets = hand.fk(q).tip_pos.clone()
    targets[:, 1] = targets[:, 0] + torch.tensor([0.0, 0.0, 0.02], dtype=torch.float64)  # pinch 20 mm apart
    targets[:, 0] += torch.tensor([0.03, 0.0, 0.0], dtype=torch.float64)  # thumb target out of reach
    targets[:, 1] += torch.tensor([0.03, 0.0, 0.0], dtype=torch.float64)
    cfg_off = HandIKConfig(iters=20, pinch_weight=0.0)
    cfg_on = HandIKConfig(iters=20, pinch_weight=5.0)
    rel = targets[:, 0] - targets[:, 1]
    err = []
    for cfg in (cfg_off, cfg_on):
        qs, _ = solve_hand(hand, targets, q.clone(), cfg=cfg)
        tips = hand.fk(qs).tip_pos
        err.append(float(((tips[:, 0] - tips[:, 1]) - rel).norm()))
    assert err[1] < err[0]


def test_arm_ik_reaches_and_flags_unreachable():
    arm = ArmChain.xarm7()
    home = torch.tensor(XARM_HOME, dtype=torch.float64)
    q_true = home + 0.3 * torch.randn(50, 7, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    pos, rot, _, _ = arm.fk(q_true)
    pos[-1] = torch.tensor([2.0, 0.0, 0.5], dtype=torch.float64)  # 2.4 m from the base
    q, pe, re = solve_arm(arm, pos, rot, home.expand(50, 7).clone())
    cfg = ArmIKConfig()
    assert (pe[:-1] < 1e-3).float().mean() > 0.95 and re[:-1].median() < 1e-2
    assert pe[-1] > cfg.reach_pos_tol
    assert (q >= arm.lower - 1e-9).all() and (q <= arm.upper + 1e-9).all()


def test_moving_average_hand_computed():
    x = torch.tensor([[0.0], [3.0], [6.0], [9.0]])
    out = moving_average(x, 3)
    torch.testing.assert_close(out[:, 0], torch.tensor([1.0, 3.0, 6.0, 8.0]))  # edges repeat the end values
