"""Batched IK: exact targets are reached, pinch distances kept, limits respected, unreachable flagged."""

from __future__ import annotations

import torch

from dextag.kinematics.chain import XARM_HOME, ArmChain, HandChain
from dextag.kinematics.ik import ArmIKConfig, HandIKConfig, clearance_residual, solve_arm, solve_hand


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


def test_clearance_residual_hand_computed():
    # origin 1 sits 0.05 m under the 0.1 m clearance; joint 0 (axis +y through (0, 0, 0.2)) turning by +d
    # moves it by axis x (o1 - o0) = (-0.15, 0, -0.1) d, so the residual 2 * (0.1 - z) grows by 2 * 0.1 d
    origins = torch.zeros(1, 7, 3, dtype=torch.float64)
    origins[0, :, 2] = 0.3
    origins[0, 0] = torch.tensor([0.0, 0.0, 0.2])
    origins[0, 1] = torch.tensor([0.1, 0.0, 0.05])
    origins[0, 2] = torch.tensor([0.1, 0.0, 0.15])  # the midpoint of origins 1 and 2 is at 0.1: not below
    axes = torch.zeros(1, 7, 3, dtype=torch.float64)
    axes[0, :, 1] = 1.0
    res, jac = clearance_residual(origins, axes, ((1, 1), (1, 2)), height=0.1, weight=2.0)
    torch.testing.assert_close(res, torch.tensor([[0.1, 0.0]], dtype=torch.float64))
    expected = torch.zeros(1, 2, 7, dtype=torch.float64)
    expected[0, 0, 0] = 0.2
    torch.testing.assert_close(jac, expected)


def test_clearance_jacobian_matches_finite_differences():
    arm = ArmChain.xarm7()
    cfg = ArmIKConfig(table_clearance=10.0)  # every point active
    q = torch.tensor(XARM_HOME, dtype=torch.float64)[None] + 0.4 * torch.randn(
        4, 7, generator=torch.Generator().manual_seed(2), dtype=torch.float64)

    def residual(qq):
        _, _, origins, axes = arm.fk(qq)
        return clearance_residual(origins, axes, cfg.clearance_points, cfg.table_clearance, cfg.clearance_weight)

    res, jac = residual(q)
    eps = 1e-6
    for k in range(7):
        dq = torch.zeros_like(q)
        dq[:, k] = eps
        numeric = (residual(q + dq)[0] - residual(q - dq)[0]) / (2 * eps)
        torch.testing.assert_close(jac[..., k], numeric, atol=1e-6, rtol=1e-5)
