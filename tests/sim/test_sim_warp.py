"""Warp backend vs CPU backend: same model, same start, same controls -> same trajectories (Warp CPU device).

Tolerances: Warp runs float32, mujoco.batch float64. Over 8 control steps (0.16 s) with contacts (hand on the
table, pen against an arm link) the trajectories agree to 1e-3 rad / mm and contact forces to 2 %.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dextag.sim import make_backend
from dextag.sim.model import prepare_model
from dextag.sim.standin import standin_spec

pytest.importorskip("mujoco_warp")
pytestmark = pytest.mark.warp

N = 4


def _start(cpu, sim):
    import mujoco

    m = sim.model
    st = cpu.state().clone()
    st.qpos[1, 1] = 0.9  # hand pressing on the table
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    link4 = m.body("link4").id
    mid = d.xpos[link4] + d.xmat[link4].reshape(3, 3) @ np.array([0.0, 0.0, 0.05])
    st.qpos[2, 27:30] = torch.tensor(mid + np.array([0.0, 0.0, 0.037]))  # pen touching an arm link
    return st


def test_warp_cpu_consistency():
    sim = prepare_model(standin_spec())
    cpu = make_backend("cpu", sim, N, substeps=2, nthread=2)
    warp = make_backend("warp", sim, N, substeps=2, device="cpu")
    start = _start(cpu, sim)
    cpu.reset(torch.ones(N, dtype=torch.bool), start)
    warp.reset(torch.ones(N, dtype=torch.bool), start)
    rng = np.random.default_rng(0)
    home = torch.tensor(sim.model.key_ctrl[0], dtype=torch.float32)
    saw_contact = torch.zeros(N, dtype=torch.bool)
    for _ in range(8):
        u = start.qpos[:, :27] + torch.tensor(rng.uniform(-0.2, 0.2, (N, 27)), dtype=torch.float32)
        u[0] = home
        cpu.step(u)
        warp.step(u)
        a, b = cpu.state(), warp.state()
        torch.testing.assert_close(b.qpos, a.qpos, atol=1e-3, rtol=0)
        torch.testing.assert_close(b.fingertip_pos, a.fingertip_pos, atol=1e-3, rtol=0)
        torch.testing.assert_close(b.object_pos, a.object_pos, atol=1e-3, rtol=0)
        torch.testing.assert_close(b.hand_body_quat, a.hand_body_quat, atol=1e-3, rtol=0)
        torch.testing.assert_close(b.wrist_linvel, a.wrist_linvel, atol=2e-2, rtol=0)
        torch.testing.assert_close(b.table_force, a.table_force, atol=0.05, rtol=0.02)
        torch.testing.assert_close(b.arm_contact_force, a.arm_contact_force, atol=0.05, rtol=0.02)
        assert torch.equal(a.bad, b.bad)
        saw_contact |= (a.table_force > 0.5) | (a.arm_contact_force > 0.5)
    assert saw_contact[1] and saw_contact[2]  # the comparison covered contact forces
