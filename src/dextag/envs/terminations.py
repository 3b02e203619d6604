"""Termination tests of the tracking env: pure batched functions returning `(N,)` bool per reason.

Limits are the paper's (`dextag.constants`); every test is strict (`error > limit` fires, `== limit`
does not). The table-force limit follows a curriculum over training steps (env control steps, i.e.
`TrackingEnv.step` calls since construction): linear between the schedule points, flat after the last.
Student mode (distillation) drops the hand-tracking tests (fingertips) and keeps object mismatch;
contact, speed and non-finite tests still apply because they flag physically invalid episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dextag.constants import (
    FINGERTIP_ERROR_LIMITS,
    MAX_ANGULAR_SPEED,
    MAX_LINEAR_SPEED,
    OBJECT_POS_LIMIT,
    OBJECT_ROT_LIMIT_DEG,
    TABLE_FORCE_SCHEDULE,
)
from dextag.envs.rewards import fingertip_errors, object_rot_error, position_error, tool_point_error
from dextag.geometry import DEG

Tensor = torch.Tensor


@dataclass
class TerminationLimits:
    """Termination thresholds (SI units; defaults from the paper via `dextag.constants`)."""

    fingertip: tuple[float, ...] = FINGERTIP_ERROR_LIMITS  # m, thumb -> little
    object_pos: float = OBJECT_POS_LIMIT  # m
    object_rot_deg: float = OBJECT_ROT_LIMIT_DEG  # deg; about the symmetry axis ignored
    table_force_schedule: tuple[tuple[int, float], ...] = TABLE_FORCE_SCHEDULE  # (step, N)
    max_linear_speed: float = MAX_LINEAR_SPEED  # m/s, wrist and object
    max_angular_speed: float = MAX_ANGULAR_SPEED  # rad/s, wrist, object, mean |hand qdot|
    student: bool = False  # object mismatch only (no fingertip tests)
    # m; > 0: the tool's functional point (the pen tip) farther than this from the reference's while the
    # reference is in its functional phase (writing). Off in the paper, whose object limits let a pen's tip
    # wander by centimetres; opt-in for training writers (evaluation keeps the paper's limits).
    tool_point_functional: float = 0.0


def table_force_limit(step: int, schedule: tuple[tuple[int, float], ...] = TABLE_FORCE_SCHEDULE) -> float:
    """Table-force limit (N) at training `step`: piecewise linear through `schedule`, flat outside it.

    Paper schedule: 500 N at 0, 100 N at 10k, 50 N at 20k and after (so 300 N at 5k, 75 N at 15k).
    """
    steps = [s for s, _ in schedule]
    values = [v for _, v in schedule]
    if step <= steps[0]:
        return float(values[0])
    for (s0, v0), (s1, v1) in zip(schedule[:-1], schedule[1:]):
        if step <= s1:
            return float(v0 + (v1 - v0) * (step - s0) / (s1 - s0))
    return float(values[-1])


def fingertip_mismatch(fp: Tensor, ref: Tensor, limits: tuple[float, ...] = FINGERTIP_ERROR_LIMITS) -> Tensor:
    """Any finger with |fp_i - ref_i| > limit_i; fp, ref (N,5,3) m. Returns (N,) bool."""
    lim = torch.as_tensor(limits, dtype=fp.dtype, device=fp.device)
    return (fingertip_errors(fp, ref) > lim).any(dim=-1)


def object_pos_mismatch(pos: Tensor, ref: Tensor, limit: float = OBJECT_POS_LIMIT) -> Tensor:
    """|p - p_ref| > limit; (N,3) m. Returns (N,) bool."""
    return position_error(pos, ref) > limit


def object_rot_mismatch(
    quat: Tensor, ref: Tensor, symmetry_axis: Tensor | None = None, limit_deg: float = OBJECT_ROT_LIMIT_DEG
) -> Tensor:
    """Rotation error > limit (deg); rotation about the body-frame `symmetry_axis` (3,) is ignored."""
    return object_rot_error(quat, ref, symmetry_axis) > limit_deg * DEG


def tool_point_mismatch(pos: Tensor, quat: Tensor, ref_pos: Tensor, ref_quat: Tensor, point: Tensor,
                        active: Tensor, limit: float) -> Tensor:
    """Where `active` (N,) bool: |x - x_ref| > limit (m) for the object-frame `point` (3,) under object poses
    (N,3)/(N,4) wxyz and their references. Returns (N,) bool (False where inactive)."""
    return active & (tool_point_error(pos, quat, ref_pos, ref_quat, point) > limit)


def arm_contact(arm_contact_force: Tensor) -> Tensor:
    """Any nonzero arm-link contact force (N,) N. Returns (N,) bool."""
    return arm_contact_force > 0


def table_overload(table_force: Tensor, limit: float) -> Tensor:
    """Table contact force (N,) N above `limit` N. Returns (N,) bool."""
    return table_force > limit


def over_speed(linvel: Tensor, angvel: Tensor, max_linear: float, max_angular: float) -> Tensor:
    """|v| > max_linear (m/s) or |w| > max_angular (rad/s); (N,3) each. Returns (N,) bool."""
    return (linvel.norm(dim=-1) > max_linear) | (angvel.norm(dim=-1) > max_angular)


def hand_joint_over_speed(hand_qvel: Tensor, max_angular: float) -> Tensor:
    """Mean |hand joint velocity| (N,20) rad/s above max_angular. Returns (N,) bool."""
    return hand_qvel.abs().mean(dim=-1) > max_angular


def non_finite(*tensors: Tensor) -> Tensor:
    """Any NaN/inf in any of the (N, ...) tensors. Returns (N,) bool."""
    bad = None
    for t in tensors:
        b = ~torch.isfinite(t.reshape(t.shape[0], -1)).all(dim=-1)
        bad = b if bad is None else bad | b
    return bad


def compute_terminations(
    s,
    ref_fingertip_pos: Tensor,
    ref_object_pos: Tensor,
    ref_object_quat: Tensor,
    limits: TerminationLimits,
    step: int,
    symmetry_axis: Tensor | None = None,
    hand_qvel: Tensor | None = None,
) -> dict[str, Tensor]:
    """Every termination reason (N,) bool for a sim state `s` (the `dextag.sim.SimState` fields).

    ref_fingertip_pos (N,5,3) m world; ref_object_pos (N,3) m; ref_object_quat (N,4) wxyz;
    `hand_qvel` (N,20) rad/s (default: the last 20 qvel columns before the object's 6).
    Returns {reason: (N,) bool}; the env ORs them (`any_termination`).
    """
    out: dict[str, Tensor] = {}
    if not limits.student:
        out["fingertip"] = fingertip_mismatch(s.fingertip_pos, ref_fingertip_pos, limits.fingertip)
    out["object_pos"] = object_pos_mismatch(s.object_pos, ref_object_pos, limits.object_pos)
    out["object_rot"] = object_rot_mismatch(s.object_quat, ref_object_quat, symmetry_axis, limits.object_rot_deg)
    out["arm_contact"] = arm_contact(s.arm_contact_force)
    out["table_force"] = table_overload(s.table_force, table_force_limit(step, limits.table_force_schedule))
    wrist = over_speed(s.wrist_linvel, s.wrist_angvel, limits.max_linear_speed, limits.max_angular_speed)
    obj = over_speed(s.object_linvel, s.object_angvel, limits.max_linear_speed, limits.max_angular_speed)
    if hand_qvel is None:
        hand_qvel = s.qvel[:, 7:27]
    out["speed"] = wrist | obj | hand_joint_over_speed(hand_qvel, limits.max_angular_speed)
    bad = non_finite(s.qpos, s.qvel, s.object_pos, s.object_quat, s.fingertip_pos)
    backend_bad = getattr(s, "bad", None)
    out["non_finite"] = bad if backend_bad is None else bad | backend_bad.to(torch.bool)
    # comparisons with NaN are False: a non-finite world must still terminate
    return out


def any_termination(reasons: dict[str, Tensor]) -> Tensor:
    """OR of all reasons. Returns (N,) bool."""
    it = iter(reasons.values())
    out = next(it).clone()
    for r in it:
        out |= r
    return out
