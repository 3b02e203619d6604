"""Reward terms against hand-computed values; each variant switches exactly its tactile terms."""

import dataclasses
import math

import pytest
import torch

from dextag.envs import rewards as R
from dextag.envs.obs import VARIANTS, critic_has_t_ref, obs_spec
from dextag.geometry import axis_angle_to_quat

ID = torch.tensor([[1.0, 0, 0, 0]])


def test_position_kernels_hand_computed():
    p = torch.tensor([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])
    ref = torch.zeros(2, 3)
    assert R.wrist_pos(p, ref).tolist() == pytest.approx([1.0, math.exp(-0.4)])
    assert R.object_pos(p, ref).tolist() == pytest.approx([1.0, math.exp(-0.8)])


def test_rotation_kernels_hand_computed():
    q = axis_angle_to_quat(torch.tensor([[0.0, 0.0, 0.5]]))
    assert R.wrist_rot(q, ID).item() == pytest.approx(math.exp(-0.5), rel=1e-5)
    assert R.object_rot(q, ID).item() == pytest.approx(math.exp(-1.5), rel=1e-5)
    # about the pen axis: no error
    assert R.object_rot(q, ID, symmetry_axis=torch.tensor([0.0, 0.0, 1.0])).item() == pytest.approx(1.0, abs=1e-5)


def test_fingertip_kernel_per_finger_scales():
    fp = torch.zeros(1, 5, 3)
    fp[0, 0, 0] = 0.01  # thumb 1 cm off: exp(-1.0); the others exact
    assert R.fingertip_pos(fp, torch.zeros(1, 5, 3)).item() == pytest.approx((math.exp(-1.0) + 4) / 5)


def test_hand_joints_kernel():
    q = torch.zeros(1, 20)
    q[0, :10] = 0.2  # mean |dq| = 0.1
    assert R.hand_joints(q, torch.zeros(1, 20)).item() == pytest.approx(math.exp(-0.3))


def test_penalties():
    a, last = torch.tensor([[1.0, 0.0, -1.0]]), torch.tensor([[0.0, 0.0, 1.0]])
    assert R.action_rate(a, last).item() == pytest.approx(5.0)
    assert R.joint_vel(torch.tensor([[3.0, 4.0]])).item() == pytest.approx(25.0)
    assert R.table_contact(torch.tensor([50.0])).item() == pytest.approx(0.5)
    assert R.arm_contact(torch.tensor([0.0, 0.1])).tolist() == [0.0, 1.0]


def fingertip_maps(on):
    """Reference maps lighting the fingertips `on` (indices) only; uses the packaged layout's pixel sets."""
    from dextag.tactile.maps import fingertip_index

    idx = fingertip_index()
    m = torch.zeros(1, 768)
    for i in on:
        m[0, idx[i, 0]] = 5.0
    return m.reshape(1, 24, 32)


def test_variant_terms_and_weights():
    t_ref = fingertip_maps([0, 1])
    t_sim = torch.zeros(1, 24, 32)
    dist = torch.tensor([[0.0, 0.01, 0.0, 0.0, 0.0]])
    ref_dist = torch.tensor([[0.03, 0.0, 0.0, 0.05, 0.05]])  # geometry says fingers 2, 3 touch
    expect = {
        "full": {"tactile_prox", "tactile_sim"},
        "prox_only": {"tactile_prox"},
        "sim_only": {"tactile_sim"},
        "geom_gated": {"tactile_prox"},
        "no_tactile": set(),
    }
    for v in VARIANTS:
        terms = R.tactile_terms(v, dist, t_sim, t_ref, ref_dist)
        assert set(terms) == expect[v], v
        w = R.variant_weights(R.RewardWeights(), v)
        for name in R.TACTILE_TERMS:
            assert (getattr(w, name) != 0) == (name in expect[v]), (v, name)
        # all non-tactile weights untouched
        base = dataclasses.asdict(R.RewardWeights())
        assert {k: x for k, x in dataclasses.asdict(w).items() if k not in R.TACTILE_TERMS} == \
            {k: x for k, x in base.items() if k not in R.TACTILE_TERMS}
    # measured gates: thumb (d=0 -> 1) + index (d=1 cm -> exp(-0.5))
    assert R.tactile_terms("prox_only", dist, t_sim, t_ref)["tactile_prox"].item() == pytest.approx(1 + math.exp(-0.5))
    # geometric gates: fingers 2 and 3 (index d=1 cm, middle d=0)
    got = R.tactile_terms("geom_gated", dist, t_sim, t_ref, ref_dist)["tactile_prox"].item()
    assert got == pytest.approx(math.exp(-0.5) + 1)
    # similarity of an empty sim map against a non-empty ref is below 1; identical maps give 1
    assert R.tactile_terms("sim_only", dist, t_ref, t_ref)["tactile_sim"].item() == pytest.approx(1.0)
    assert R.tactile_terms("sim_only", dist, t_sim, t_ref)["tactile_sim"].item() < 1.0


def test_variant_critic_inputs():
    for v in VARIANTS:
        critic_terms = [name for name, _ in obs_spec(v)["critic"]]
        assert ("t_ref" in critic_terms) == (v not in ("geom_gated", "no_tactile")) == critic_has_t_ref(v)
        # the actor keeps t_sim in every variant
        assert "t_sim" in [name for name, _ in obs_spec(v)["policy"]]
        assert "t_ref" not in [name for name, _ in obs_spec(v)["policy"]]


def test_unknown_variant_is_a_clear_error():
    from dextag.errors import DextagError

    with pytest.raises(DextagError, match="expected one of full, prox_only"):
        R.variant_weights(R.RewardWeights(), "tactile")


def test_weighted_sum_skips_zero_weights_and_aggregates():
    terms = {"wrist_pos": torch.tensor([1.0]), "wrist_rot": torch.tensor([0.5]), "hand_joints": torch.tensor([0.25]),
             "object_pos": torch.tensor([0.5]), "object_rot": torch.tensor([0.25]),
             "tactile_sim": torch.tensor([float("nan")])}
    w = R.variant_weights(R.RewardWeights(), "no_tactile")  # tactile_sim weight 0: its NaN must not leak
    got = R.weighted_sum(terms, w).item()
    assert got == pytest.approx(0.5 * 1 + 0.5 * 0.5 + 0.5 * 0.25 + 2.0 * 0.5 + 1.0 * 0.25)
    agg = R.obj_hand_aggregates(terms)
    assert agg["Obj"].item() == pytest.approx(0.75)
    assert agg["Hand"].item() == pytest.approx(1.75)


def test_tool_point_tracks_the_tip_hand_computed():
    point = torch.tensor([0.1, 0.0, 0.0])  # the tip 10 cm along the object's x axis
    ident = torch.tensor([[1.0, 0.0, 0.0, 0.0]])
    zero = torch.zeros(1, 3)
    # shifted 1 cm: exp(-100 * 0.01) = e^-1
    assert float(R.tool_point(zero, ident, torch.tensor([[0.01, 0.0, 0.0]]), ident, point)) == pytest.approx(math.exp(-1))
    # turned 180 deg about z at the same origin: the tips are 0.2 m apart, exp(-20)
    turned = torch.tensor([[0.0, 0.0, 0.0, 1.0]])
    assert float(R.tool_point(zero, ident, zero, turned, point)) == pytest.approx(math.exp(-20), rel=1e-4)
    assert R.RewardWeights().tool_point == 0.0  # off in the paper's reward


def test_fingertip_tracking_yields_to_the_contact_gate():
    """`fingertip_pos_on_contact` scales a gated finger's tracking kernel: with 0 a touching finger is pulled by
    r_prox alone; the term is the mean over the five fingers."""
    import math

    ref = torch.zeros(1, 5, 3)
    fp = ref.clone()
    fp[0, :, 0] = 0.01  # every tip 1 cm off: kernels exp(-k_i * 0.01)
    k = torch.tensor(R.FINGERTIP_SCALES)
    full = torch.exp(-k * 0.01)
    assert R.fingertip_pos(fp, ref).item() == pytest.approx(full.mean().item(), rel=1e-6)
    w = torch.tensor([[0.0, 1.0, 1.0, 0.5, 1.0]])  # thumb gated with share 0, ring with 0.5
    expect = (full[1] + full[2] + 0.5 * full[3] + full[4]).item() / 5
    assert R.fingertip_pos(fp, ref, finger_weights=w).item() == pytest.approx(expect, rel=1e-6)
    assert math.isclose(R.RewardWeights().fingertip_pos_on_contact, 1.0)  # the paper's reward by default
