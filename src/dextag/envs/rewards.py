"""Reward terms of the tracking env: pure batched functions returning unweighted `(N,)` values.

Tracking terms are exponential kernels `exp(-scale * error)` (ManipTrans' form, see
shared/reference/baselines.md; the paper names the terms but not their scales or weights, so the
defaults below are ours). Tactile terms come from `dextag.tactile` (paper eqs. for r_prox, r_tac).
Penalties are positive magnitudes with negative weights. The env multiplies by `RewardWeights`,
sums, skips weight 0, and logs each term unweighted as `reward/<term>`.

Variants (one config field, `variant_weights`): `full` = prox + sim, `prox_only`, `sim_only`,
`geom_gated` (prox with the gate from reference fingertip-object distance < 20 mm), `no_tactile`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from dextag import tactile
from dextag.constants import GEOM_GATE_DISTANCE, K_PROX, K_TAC
from dextag.envs.obs import check_variant
from dextag.geometry import axis_angle_between, quat_angle, quat_apply

Tensor = torch.Tensor

FINGERTIP_SCALES = (100.0, 90.0, 80.0, 60.0, 60.0)  # 1/m, thumb -> little (ManipTrans)
TIP_WEIGHTS = (0.9, 0.8, 0.75, 0.6, 0.6)  # ManipTrans' per-finger weights, thumb -> little
CONTACT_FULL, CONTACT_NONE = 0.02, 0.03  # m: a human tip within 2 cm counts fully, beyond 3 cm not at all


def exp_kernel(error: Tensor, scale: float) -> Tensor:
    """exp(-scale * error); error >= 0 (m or rad). Returns values in (0, 1]."""
    return torch.exp(-scale * error)


def position_error(pos: Tensor, ref: Tensor) -> Tensor:
    """Euclidean distance (N,) m between (N,3) positions."""
    return (pos - ref).norm(dim=-1)


def wrist_pos(pos: Tensor, ref: Tensor, scale: float = 40.0) -> Tensor:
    """exp(-scale |p - p_ref|); pos, ref (N,3) m world. Returns (N,)."""
    return exp_kernel(position_error(pos, ref), scale)


def wrist_rot(quat: Tensor, ref: Tensor, scale: float = 1.0) -> Tensor:
    """exp(-scale * angle(q, q_ref)); quats (N,4) wxyz. Returns (N,)."""
    return exp_kernel(quat_angle(quat, ref), scale)


def fingertip_errors(fp: Tensor, ref: Tensor) -> Tensor:
    """Per-finger distance (N,5) m between fingertip positions (N,5,3) in the same frame."""
    return (fp - ref).norm(dim=-1)


def fingertip_pos(fp: Tensor, ref: Tensor, scales: tuple[float, ...] = FINGERTIP_SCALES,
                  finger_weights: Tensor | None = None) -> Tensor:
    """Mean over fingers of w_i exp(-scale_i d_i); fp, ref (N,5,3) m, `finger_weights` (N,5) (None: all 1).
    Returns (N,) in [0, 1]."""
    k = torch.as_tensor(scales, dtype=fp.dtype, device=fp.device)
    per_finger = torch.exp(-k * fingertip_errors(fp, ref))
    return (per_finger if finger_weights is None else finger_weights * per_finger).mean(dim=-1)


def hand_joints(q: Tensor, ref: Tensor, scale: float = 3.0) -> Tensor:
    """exp(-scale * mean |q - q_ref|); q, ref (N,20) rad. Returns (N,)."""
    return exp_kernel((q - ref).abs().mean(dim=-1), scale)


def object_pos(pos: Tensor, ref: Tensor, scale: float = 80.0) -> Tensor:
    """exp(-scale |p - p_ref|); (N,3) m. Returns (N,)."""
    return exp_kernel(position_error(pos, ref), scale)


def tool_point(pos: Tensor, quat: Tensor, ref_pos: Tensor, ref_quat: Tensor, point: Tensor,
               scale: float = 100.0) -> Tensor:
    """exp(-scale |x - x_ref|) for the tool's functional point (the pen's tip): `point` (3,) m in the object frame,
    object poses (N,3)/(N,4) wxyz. The object terms let a long tool turn by tens of degrees, which moves its tip by
    centimetres (a pen teacher within the paper's limits wrote 25-38 mm off its words). Returns (N,)."""
    return exp_kernel(tool_point_error(pos, quat, ref_pos, ref_quat, point), scale)


def tool_point_error(pos: Tensor, quat: Tensor, ref_pos: Tensor, ref_quat: Tensor, point: Tensor) -> Tensor:
    """|x - x_ref| (N,) m for the object-frame `point` (3,) under object poses (N,3)/(N,4) wxyz and their references."""
    p = point.to(pos).expand_as(pos)
    return position_error(pos + quat_apply(quat, p), ref_pos + quat_apply(ref_quat, p))


def fingertip_weighted(fp: Tensor, ref: Tensor, weights=TIP_WEIGHTS, scales=FINGERTIP_SCALES) -> Tensor:
    """ManipTrans' per-finger tip term sum_i w_i exp(-k_i |fp_i - ref_i|); fp, ref (N,5,3) m. Returns (N,) in (0, sum w]."""
    k = torch.as_tensor(scales, dtype=fp.dtype, device=fp.device)
    w = torch.as_tensor(weights, dtype=fp.dtype, device=fp.device)
    return (w * torch.exp(-k * fingertip_errors(fp, ref))).sum(-1)


def contact_weight(human_dist: Tensor) -> Tensor:
    """w_i = clamp((0.03 - d_i) / 0.01, 0, 1); human fingertip-object distance (N,5) m -> (N,5) in [0,1]."""
    return ((CONTACT_NONE - human_dist) / (CONTACT_NONE - CONTACT_FULL)).clamp(0.0, 1.0)


def contact_force(tip_force: Tensor, weight: Tensor) -> Tensor:
    """ManipTrans' geometric contact term exp(-1 / (sum_i w_i |F_i| + 1e-5)); tip_force (N,5) N, weight (N,5).
    Returns (N,) in [0,1)."""
    return torch.exp(-1.0 / ((weight * tip_force.abs()).sum(-1) + 1e-5))


def object_rot_error(quat: Tensor, ref: Tensor, symmetry_axis: Tensor | None = None) -> Tensor:
    """Rotation error (N,) rad; with a body-frame `symmetry_axis` (3,), rotation about it is ignored."""
    if symmetry_axis is None:
        return quat_angle(quat, ref)
    return axis_angle_between(quat, ref, symmetry_axis)


def object_rot(quat: Tensor, ref: Tensor, symmetry_axis: Tensor | None = None, scale: float = 3.0) -> Tensor:
    """exp(-scale * rotation error), ignoring rotation about a symmetric object's axis. Returns (N,)."""
    return exp_kernel(object_rot_error(quat, ref, symmetry_axis), scale)


def action_rate(action: Tensor, last_action: Tensor) -> Tensor:
    """Penalty magnitude sum (a_t - a_{t-1})^2 over the 27 normalised actions. Returns (N,) >= 0."""
    return (action - last_action).square().sum(dim=-1)


def joint_vel(qvel: Tensor) -> Tensor:
    """Penalty magnitude sum qdot^2 (rad/s)^2 over the 27 arm+hand joints. Returns (N,) >= 0."""
    return qvel.square().sum(dim=-1)


def table_contact(table_force: Tensor, scale: float = 100.0) -> Tensor:
    """Penalty magnitude table_force / scale (N / N); table_force (N,) N. Returns (N,) >= 0."""
    return table_force / scale


def arm_contact(arm_contact_force: Tensor) -> Tensor:
    """Penalty indicator 1[arm-link contact force > 0]; (N,) N. Returns (N,) in {0, 1}."""
    return (arm_contact_force > 0).to(arm_contact_force.dtype)


def tactile_gates(variant: str, t_ref: Tensor, ref_fingertip_dist: Tensor | None, layout=None) -> Tensor:
    """Per-finger contact gates (N,5) bool for the proximity reward.

    Measured gates (paper): max over each fingertip's pixels of t_ref (N,24,32) > 0. `geom_gated`:
    reference fingertip-object distance (N,5) m < GEOM_GATE_DISTANCE (ManipTrans-style label).
    """
    if variant == "geom_gated":
        if ref_fingertip_dist is None:
            raise ValueError("geom_gated needs the reference fingertip-object distances")
        return tactile.geometric_gates(ref_fingertip_dist, threshold=GEOM_GATE_DISTANCE)
    return tactile.fingertip_gates(t_ref, layout=layout)


def tactile_terms(
    variant: str,
    fingertip_dist: Tensor,
    t_sim: Tensor,
    t_ref: Tensor,
    ref_fingertip_dist: Tensor | None = None,
    layout=None,
    gates: Tensor | None = None,
) -> dict[str, Tensor]:
    """The tactile reward terms a variant uses: `tactile_prox` (N,) in [0,5] and/or `tactile_sim` (N,) in (0,1].

    fingertip_dist (N,5) m signed (sim); t_sim, t_ref (N,24,32) N-like maps; `gates` (N,5) the variant's
    contact gates when the caller has them (`tactile_gates`). Terms a variant does not use are absent (never
    computed), so `no_tactile` returns {}.
    """
    check_variant(variant)
    terms: dict[str, Tensor] = {}
    if variant in ("full", "prox_only", "geom_gated"):
        if gates is None:
            gates = tactile_gates(variant, t_ref, ref_fingertip_dist, layout)
        terms["tactile_prox"] = tactile.proximity_reward(fingertip_dist, gates, k=K_PROX)
    if variant in ("full", "sim_only"):
        terms["tactile_sim"] = tactile.similarity_reward(t_sim, t_ref, k=K_TAC)
    return terms


@dataclass
class RewardWeights:
    """Weight per term (the env computes `sum_k w_k * term_k`; weight 0 skips a term).

    Kernel scales live in the term functions' defaults. Penalties have negative weights.
    """

    wrist_pos: float = 0.5
    wrist_rot: float = 0.5
    fingertip_pos: float = 1.0
    # share of a finger's fingertip_pos tracking kept while its contact gate is on (the variant's gate: the glove's
    # for full / prox_only, geometric for geom_gated; 1 = the paper's): the demo's fingertip positions are noisy,
    # the gate says the finger touches, so with 0 a touching finger is pulled by r_prox alone
    fingertip_pos_on_contact: float = 1.0
    hand_joints: float = 0.5
    object_pos: float = 2.0
    object_rot: float = 1.0
    tool_point: float = 0.0  # off in the paper's reward; > 0 for tasks judged at the tool's tip (writing)
    fingertip_weighted: float = 0.0  # ManipTrans' per-finger tip term (`fingertip_weighted`); off in dextag
    contact_force: float = 0.0  # ManipTrans' geometric contact term (`contact_force`); needs reference tip distances
    tactile_prox: float = 0.3  # r_prox sums 5 gated fingers: at most 1.5
    tactile_sim: float = 1.0
    action_rate: float = -0.01
    joint_vel: float = -1e-4
    table_contact: float = -0.1
    arm_contact: float = -1.0


TACTILE_TERMS = ("tactile_prox", "tactile_sim")
VARIANT_TERMS = {
    "full": ("tactile_prox", "tactile_sim"),
    "prox_only": ("tactile_prox",),
    "sim_only": ("tactile_sim",),
    "geom_gated": ("tactile_prox",),
    "no_tactile": (),
}


def variant_weights(weights: RewardWeights, variant: str) -> RewardWeights:
    """A copy of `weights` with the tactile terms the variant drops set to 0."""
    check_variant(variant)
    drop = {name: 0.0 for name in TACTILE_TERMS if name not in VARIANT_TERMS[variant]}
    return dataclasses.replace(weights, **drop)


def weighted_sum(terms: dict[str, Tensor], weights: RewardWeights) -> Tensor:
    """sum_k w_k term_k over the terms present with nonzero weight. Returns (N,)."""
    total = None
    for name, value in terms.items():
        w = getattr(weights, name)
        if w == 0.0:
            continue
        total = w * value if total is None else total + w * value
    if total is None:
        return torch.zeros_like(next(iter(terms.values())))
    return total


OBJ_TERMS = ("object_pos", "object_rot")
HAND_TERMS = ("wrist_pos", "wrist_rot", "hand_joints")


def obj_hand_aggregates(terms: dict[str, Tensor]) -> dict[str, Tensor]:
    """The paper's `Obj` (object pos + rot) and `Hand` (wrist pos + wrist rot + hand joints): unweighted sums."""
    return {
        "Obj": sum(terms[n] for n in OBJ_TERMS),
        "Hand": sum(terms[n] for n in HAND_TERMS),
    }
