"""FK of the WUJI hand and the xArm7 against robot-facts.md regression values and B's MJCF."""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from dextag.kinematics.chain import XARM_HOME, ArmChain, HandChain


def test_wuji_fk_regression_values():
    hand = HandChain.wuji()
    q0 = hand.fk(torch.zeros(1, 20, dtype=torch.float64)).tip_pos[0] * 1000
    expected_q0 = [[10.56, 125.41, 65.89], [-14.05, 43.00, 194.58], [-23.09, 7.46, 192.65], [-19.42, -23.66, 187.16],
                   [-11.98, -55.64, 175.42]]  # robot-facts 1.10, mm
    np.testing.assert_allclose(q0.numpy(), expected_q0, atol=0.02)
    mid = hand.fk(hand.mid()[None])
    np.testing.assert_allclose(mid.tip_pos[0, 1].numpy() * 1000, [72.94, 16.81, 140.38], atol=0.02)
    np.testing.assert_allclose(mid.tip_quat[0, 2].numpy(), [0.6607, -0.0002, 0.7506, 0.0000], atol=2e-4)


def test_hand_chain_from_b_mjcf_matches_table():
    from dextag.assets.wuji_hand import build_hand

    model = build_hand().compile()
    a, b = HandChain.from_mjmodel(model), HandChain.wuji()
    torch.testing.assert_close(a.joint_pos, b.joint_pos, atol=1e-6, rtol=0)
    torch.testing.assert_close(a.lower, b.lower, atol=1e-4, rtol=0)
    data = mujoco.MjData(model)
    q = np.random.default_rng(0).uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    ours = a.fk(torch.as_tensor(q)[None]).tip_pos[0].numpy()
    for f in range(5):
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"right_finger{f + 1}_tip")
        np.testing.assert_allclose(ours[f], data.site_xpos[site], atol=1e-6)


def test_xarm_fk_regression_values():
    arm = ArmChain.xarm7(base_pos=(0, 0, 0), mount_pos=(0, 0, 0))
    pos, rot, _, _ = arm.fk(torch.zeros(1, 7, dtype=torch.float64))
    np.testing.assert_allclose(pos[0].numpy(), [0.2060, 0, 0.1205], atol=1e-4)  # robot-facts 2.5
    np.testing.assert_allclose(rot[0].numpy(), [[1, 0, 0], [0, -1, 0], [0, 0, -1]], atol=1e-6)
    pos, _, _, _ = arm.fk(torch.tensor([XARM_HOME], dtype=torch.float64))
    np.testing.assert_allclose(pos[0].numpy(), [0.3999, 0, 0.3998], atol=1e-4)
    pos, _, _, _ = arm.fk(torch.tensor([[0, 0.5, 0, 1.0, 0, 0, 0]], dtype=torch.float64))
    np.testing.assert_allclose(pos[0].numpy(), [0.5320, 0, 0.1869], atol=1e-4)
