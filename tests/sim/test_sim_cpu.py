"""CPU backend (mujoco.batch) on the stand-in scene: read-out vs plain MjData, masked reset, bad worlds."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from dextag.errors import DextagError
from dextag.geometry import quat_apply, quat_conj
from dextag.sim import make_backend
from dextag.sim.backend import Backend, SimState
from dextag.sim.model import SceneNames, prepare_model
from dextag.sim.standin import PEN_HALF_LENGTH, PEN_RADIUS, standin_spec

N = 6


@pytest.fixture(scope="module")
def sim():
    return prepare_model(standin_spec())


@pytest.fixture()
def backend(sim):
    return make_backend("cpu", sim, N, substeps=4, nthread=2)


def _ctrl(sim, n, seed=0):
    rng = np.random.default_rng(seed)
    home = sim.model.key_ctrl[0]
    return torch.tensor(home + rng.uniform(-0.3, 0.3, (n, sim.nu)), dtype=torch.float32)


def _reference(sim, qpos, qvel, ctrls, substeps=4):
    """Plain MjData loop from one world's state under the same controls."""
    m = sim.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[:], d.qvel[:] = qpos, qvel
    for c in ctrls:
        d.ctrl[:] = c
        for _ in range(substeps):
            mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    return d


def test_is_a_backend_with_contract_shapes(backend, sim):
    assert isinstance(backend, Backend)
    s = backend.state()
    nb = len(backend.hand_body_names)
    assert backend.hand_body_names[0] == "right_palm_link" and nb == 21
    shapes = dict(qpos=(N, 34), qvel=(N, 33), wrist_pos=(N, 3), wrist_quat=(N, 4), wrist_linvel=(N, 3),
                  wrist_angvel=(N, 3), fingertip_pos=(N, 5, 3), object_pos=(N, 3), object_quat=(N, 4),
                  object_linvel=(N, 3), object_angvel=(N, 3), arm_contact_force=(N,), table_force=(N,),
                  fingertip_dist=(N, 5), hand_body_pos=(N, nb, 3), hand_body_quat=(N, nb, 4), bad=(N,))
    for name, shape in shapes.items():
        t = getattr(s, name)
        assert tuple(t.shape) == shape, name
        assert t.dtype == (torch.bool if name == "bad" else torch.float32), name
    assert not s.bad.any()


def test_readout_matches_plain_mujoco(backend, sim):
    ctrls = [_ctrl(sim, N, seed=k) for k in range(5)]
    q0, v0 = backend.state().qpos[3].double().numpy(), backend.state().qvel[3].double().numpy()
    for c in ctrls:
        backend.step(c)
    s = backend.state()
    d = _reference(sim, q0, v0, [c[3].double().numpy() for c in ctrls])
    m = sim.model
    f32 = lambda x: torch.tensor(np.asarray(x), dtype=torch.float32)  # noqa: E731
    torch.testing.assert_close(s.qpos[3], f32(d.qpos), atol=1e-5, rtol=0)
    torch.testing.assert_close(s.qvel[3], f32(d.qvel), atol=1e-4, rtol=0)
    palm = m.body("right_palm_link").id
    torch.testing.assert_close(s.wrist_pos[3], f32(d.xpos[palm]), atol=1e-5, rtol=0)
    torch.testing.assert_close(s.wrist_quat[3], f32(d.xquat[palm]), atol=1e-5, rtol=0)
    tips = [m.site(f"right_finger{i}_tip").id for i in range(1, 6)]
    torch.testing.assert_close(s.fingertip_pos[3], f32(d.site_xpos[tips]), atol=1e-5, rtol=0)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, palm, vel, 0)  # world frame [ang, lin]
    torch.testing.assert_close(s.wrist_angvel[3], f32(vel[:3]), atol=1e-4, rtol=0)
    torch.testing.assert_close(s.wrist_linvel[3], f32(vel[3:]), atol=1e-4, rtol=0)
    ids = [m.body(n).id for n in backend.hand_body_names]
    torch.testing.assert_close(s.hand_body_pos[3], f32(d.xpos[ids]), atol=1e-5, rtol=0)
    torch.testing.assert_close(s.hand_body_quat[3], f32(d.xquat[ids]), atol=1e-5, rtol=0)


def test_fingertip_distance_is_pen_sdf(backend):
    s = backend.state()
    local = quat_apply(quat_conj(s.object_quat)[:, None].expand(-1, 5, 4), s.fingertip_pos - s.object_pos[:, None])
    z = local[..., 2].clamp(-PEN_HALF_LENGTH, PEN_HALF_LENGTH)
    expected = torch.stack([local[..., 0], local[..., 1], local[..., 2] - z], -1).norm(dim=-1) - PEN_RADIUS
    torch.testing.assert_close(s.fingertip_dist, expected, atol=1e-6, rtol=0)


def test_masked_reset_restores_only_those_worlds(backend, sim):
    snap = backend.state().clone()
    for k in range(3):
        backend.step(_ctrl(sim, N, seed=10 + k))
    moved = backend.state()
    mask = torch.tensor([True, False, True, False, False, True])
    backend.reset(mask, snap)
    s = backend.state()
    torch.testing.assert_close(s.qpos[mask], snap.qpos[mask])
    torch.testing.assert_close(s.qvel[mask], snap.qvel[mask])
    torch.testing.assert_close(s.wrist_pos[mask], snap.wrist_pos[mask])  # derived read-out is current too
    torch.testing.assert_close(s.qpos[~mask], moved.qpos[~mask])
    backend.reset(torch.ones(N, dtype=torch.bool))  # state=None: the model's home keyframe
    torch.testing.assert_close(backend.state().qpos, snap.qpos)


def test_nan_world_is_reported_and_others_unaffected(sim):
    ref = make_backend("cpu", sim, N, nthread=2)
    bk = make_backend("cpu", sim, N, nthread=2)
    start = bk.state()
    poisoned = start.clone()
    poisoned.qvel[2, 3] = float("nan")  # world 2: NaN
    poisoned.qvel[4, 10] = 1e9  # world 4: exploding
    bk.reset(torch.tensor([False, False, True, False, True, False]), poisoned)
    ctrls = [_ctrl(sim, N, seed=20 + k) for k in range(4)]
    for c in ctrls:
        bk.step(c)
        ref.step(c)
    s, r = bk.state(), ref.state()
    assert s.bad.tolist() == [False, False, True, False, True, False]
    ok = ~s.bad
    assert torch.equal(s.qpos[ok], r.qpos[ok]) and torch.equal(s.qvel[ok], r.qvel[ok])
    bk.reset(s.bad, start)  # the env resets the bad worlds; they run again
    bk.step(ctrls[0])
    s = bk.state()
    assert not s.bad.any() and torch.isfinite(s.qpos).all()


def _contact_net_force(m, d, body_filter):
    """|sum of world-frame contact forces| over the contacts selected by body_filter(b1, b2) -> sign."""
    total = np.zeros(3)
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        sign = body_filter(m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2], c.geom1, c.geom2)
        if sign:
            mujoco.mj_contactForce(m, d, i, f6)
            total += sign * (c.frame.reshape(3, 3).T @ f6[:3])
    return float(np.linalg.norm(total))


def test_table_and_arm_contact_forces_match_mujoco_contacts(sim):
    m = sim.model
    bk = make_backend("cpu", sim, 2, substeps=1, nthread=2)  # one substep: the light pen is pushed off fast
    st = bk.state().clone()
    st.qpos[0, 1] = 0.9  # world 0: the hand dips into the table
    link4 = m.body("link4").id
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    mid = d.xpos[link4] + d.xmat[link4].reshape(3, 3) @ np.array([0.0, 0.0, 0.05])
    st.qpos[1, 27:30] = torch.tensor(mid + np.array([0.0, 0.0, 0.035]))  # world 1: pen grazing an arm link
    bk.reset(torch.ones(2, dtype=torch.bool), st)
    ctrl = st.qpos[:, :27].clone()
    bk.step(ctrl)
    s = bk.state()
    hand = {m.body(n).id for n in bk.hand_body_names}
    arm = {m.body(n).id for n in sim.arm_body_names}
    table = m.geom("table").id
    for w in range(2):
        # the contact sensors hold the forces of the last substep's forward pass, i.e. at the reset state
        dw = mujoco.MjData(m)
        dw.qpos[:], dw.qvel[:], dw.ctrl[:] = st.qpos[w].double(), st.qvel[w].double(), ctrl[w].double()
        mujoco.mj_forward(m, dw)
        ft = _contact_net_force(m, dw, lambda b1, b2, g1, g2: int(b1 in hand and g2 == table) - int(b2 in hand and g1 == table))
        fa = sum(_contact_net_force(m, dw, lambda b1, b2, g1, g2, a=a: int(b1 == a) - int(b2 == a)) for a in arm)
        assert s.table_force[w].item() == pytest.approx(ft, rel=1e-4, abs=1e-6)
        assert s.arm_contact_force[w].item() == pytest.approx(fa, rel=1e-4, abs=1e-6)
    assert s.table_force[0] > 1.0 and s.table_force[1] == 0.0
    assert s.arm_contact_force[1] > 0.1 and s.arm_contact_force[0] == 0.0


def test_missing_names_and_bad_kind_raise(sim):
    with pytest.raises(DextagError, match="palm_body|'nope'"):
        prepare_model(standin_spec(), SceneNames(palm_body="nope"))
    with pytest.raises(DextagError, match="expected 'cpu' or 'warp'"):
        make_backend("gpu", sim, 2)
    bk = make_backend("cpu", sim, 2, nthread=1)
    with pytest.raises(ValueError, match="ctrl"):
        bk.step(torch.zeros(3, 27))
    with pytest.raises(ValueError, match="bool mask"):
        bk.reset(torch.ones(3, dtype=torch.bool))


def test_state_is_fresh_tensors(backend, sim):
    a = backend.state()
    backend.step(_ctrl(sim, N))
    b = backend.state()
    assert isinstance(a, SimState) and not torch.equal(a.qpos, b.qpos)
