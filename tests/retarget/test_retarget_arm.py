"""Retargeting on top of the IK (`retarget.reference`): the temporal filter, the arm's table clearance."""

from __future__ import annotations

import torch

from dextag.geometry import mat_to_quat
from dextag.retarget.reference import RetargetConfig, default_chains, moving_average, retarget_arm


def test_moving_average_hand_computed():
    x = torch.tensor([[0.0], [3.0], [6.0], [9.0]])
    out = moving_average(x, 3)
    torch.testing.assert_close(out[:, 0], torch.tensor([1.0, 3.0, 6.0, 8.0]))  # edges repeat the end values


def test_arm_retarget_keeps_the_wrist_above_the_table():
    # a writing frame of a synthetic pen demo: this posture reaches the palm with the wrist joints 27 mm under
    # the table top; the retargeted arm reaches the same palm pose with every clearance point above it
    _, arm = default_chains()
    q_dip = torch.tensor([[0.76, 1.22, 0.05, 1.17, 2.57, -1.66, 1.84]], dtype=torch.float64)
    pos, rot, origins, _ = arm.fk(q_dip)
    assert origins[0, 4:6, 2].max() < 0
    cfg = RetargetConfig()
    q, pe, re, bad = retarget_arm(pos.expand(8, 3).numpy(), mat_to_quat(rot).expand(8, 4).numpy(), arm, cfg)
    _, _, origins, _ = arm.fk(q)
    points = torch.stack([0.5 * (origins[:, a, 2] + origins[:, b, 2]) for a, b in cfg.arm_ik.clearance_points], -1)
    assert points.min() > cfg.arm_ik.table_clearance - 0.01
    assert pe.max() < 2e-3 and re.max() < 1e-2 and not bad.any()
