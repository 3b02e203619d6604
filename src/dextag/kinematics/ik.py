"""Batched damped least-squares IK (analytic Jacobians) for the hand (fingertips) and the arm (palm pose).

Hand: minimise, per frame,
    sum_i |tip_i(q) - x_i|^2 + w_pinch sum_{i>1} g_i |(tip_1 - tip_i)(q) - (x_1 - x_i)|^2 + mu |q - q_ref|^2
with g_i = 1 when the target thumb-finger distance is below `pinch_distance` (pinch-preserving), joint
limits by clamping after each Gauss-Newton step. Arm: 6-D palm pose error, 7 joints, same scheme, plus a
one-sided table clearance: points of the forearm and wrist (joint origins and the midpoints between them)
below `table_clearance` add `clearance_weight * (table_clearance - z)` to the residual. The redundant arm
otherwise picks postures whose wrist dips under the table top while the palm writes just above it.
All frames are solved in parallel; temporal smoothness comes from `q_ref` (see `retarget.reference`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dextag.kinematics.chain import ArmChain, HandChain

Tensor = torch.Tensor


@dataclass
class HandIKConfig:
    iters: int = 12
    damping: float = 1e-4  # Levenberg term, m^2
    reg: float = 1e-5  # mu: pull toward q_ref, m^2 / rad^2
    pinch_weight: float = 1.0
    pinch_distance: float = 0.03  # m, target thumb-finger distance below which the pair vector is kept


def solve_hand(chain: HandChain, targets: Tensor, q_init: Tensor, q_ref: Tensor | None = None,
               cfg: HandIKConfig = HandIKConfig()) -> tuple[Tensor, Tensor]:
    """targets (N,5,3) palm frame m, q_init (N,20) -> q (N,20), per-fingertip residual (N,5) m."""
    n = targets.shape[0]
    q = q_init.clone()
    q_ref = q_init if q_ref is None else q_ref
    rel_target = targets[:, :1] - targets[:, 1:]  # (N,4,3)
    gate = (rel_target.norm(dim=-1) < cfg.pinch_distance).to(q.dtype) * cfg.pinch_weight  # (N,4)
    eye = torch.eye(20, dtype=q.dtype)
    for _ in range(cfg.iters):
        fk = chain.fk(q)
        jf = chain.tip_jacobian(fk)  # (N,5,3,4)
        j = torch.zeros(n, 5, 3, 20, dtype=q.dtype)
        for f in range(5):
            j[:, f, :, 4 * f:4 * f + 4] = jf[:, f]
        err = targets - fk.tip_pos  # (N,5,3)
        j_rel = j[:, :1] - j[:, 1:]  # (N,4,3,20)
        err_rel = rel_target - (fk.tip_pos[:, :1] - fk.tip_pos[:, 1:])
        jt = j.reshape(n, 15, 20)
        jr = j_rel.reshape(n, 12, 20)
        wr = gate.repeat_interleave(3, 1)[..., None]  # (N,12,1)
        h = jt.transpose(1, 2) @ jt + jr.transpose(1, 2) @ (wr * jr) + (cfg.damping + cfg.reg) * eye
        g = (jt.transpose(1, 2) @ err.reshape(n, 15, 1) + jr.transpose(1, 2) @ (wr * err_rel.reshape(n, 12, 1))
             - cfg.reg * (q - q_ref)[..., None])
        q = torch.minimum(torch.maximum(q + torch.linalg.solve(h, g).squeeze(-1), chain.lower), chain.upper)
    residual = (chain.fk(q).tip_pos - targets).norm(dim=-1)
    return q, residual


@dataclass
class ArmIKConfig:
    iters: int = 30
    damping: float = 1e-3
    reg: float = 1e-4
    rot_weight: float = 0.3  # m per rad: orientation error weight against position error
    reach_pos_tol: float = 0.01  # m: frames with a larger palm position error are "unreachable"
    reach_rot_tol: float = 0.1  # rad
    table_clearance: float = 0.08  # m above the table top (z = 0) for the arm points below; 0 turns it off
    clearance_weight: float = 3.0  # per m of clearance missing, against the palm position error (m)
    clearance_points: tuple[tuple[int, int], ...] = ((3, 3), (4, 4), (5, 5), (3, 4), (4, 5))  # joint origins
    # (i, i) and midpoints (i, j) of origins i, j (0-based: 3 = joint 4, the elbow; 4, 5 = the wrist joints)


def rot_error(target: Tensor, current: Tensor) -> Tensor:
    """Axis-angle vector (N,3) of target * current^T (world frame), small-angle safe."""
    r = target @ current.transpose(-1, -2)
    v = torch.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1)
    s = 0.5 * v.norm(dim=-1, keepdim=True)
    c = 0.5 * (r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2] - 1)[..., None]
    ang = torch.atan2(s, c)
    return torch.where(s > 1e-9, v * ang / (2 * s).clamp_min(1e-12), 0.5 * v)


def clearance_residual(origins: Tensor, axes: Tensor, points: tuple[tuple[int, int], ...], height: float,
                       weight: float) -> tuple[Tensor, Tensor]:
    """One-sided table clearance of arm points: residual (N,P) = weight * max(0, height - z) and its Jacobian
    (N,P,7) wrt the joints. Point (i, j) is the midpoint of joint origins i and j; joint k moves origin i only
    when k < i (a joint turns about its own origin), by axis_k x (origin_i - origin_k)."""
    jz = torch.cross(axes[:, None], origins[:, :, None] - origins[:, None], dim=-1)[..., 2]  # (N,7 points,7 joints)
    jz = jz * torch.tril(torch.ones(7, 7, dtype=origins.dtype), diagonal=-1)
    idx_a = torch.tensor([a for a, _ in points])
    idx_b = torch.tensor([b for _, b in points])
    z = 0.5 * (origins[:, idx_a, 2] + origins[:, idx_b, 2])
    active = (z < height).to(origins.dtype)
    res = weight * active * (height - z)
    jac = -weight * active[..., None] * 0.5 * (jz[:, idx_a] + jz[:, idx_b])  # d res / d q
    return res, jac


def solve_arm(chain: ArmChain, pos: Tensor, rot: Tensor, q_init: Tensor, q_ref: Tensor | None = None,
              cfg: ArmIKConfig = ArmIKConfig()) -> tuple[Tensor, Tensor, Tensor]:
    """Palm target pos (N,3), rot (N,3,3) world -> q (N,7), pos error (N,) m, rot error (N,) rad."""
    q = q_init.clone()
    q_ref = q_init if q_ref is None else q_ref
    eye = torch.eye(7, dtype=q.dtype)
    w = torch.tensor([1, 1, 1, cfg.rot_weight, cfg.rot_weight, cfg.rot_weight], dtype=q.dtype)
    for _ in range(cfg.iters):
        p, r, origins, axes = chain.fk(q)
        jp = torch.cross(axes, p[:, None] - origins, dim=-1)  # (N,7,3)
        j = torch.cat([jp, axes], -1).transpose(1, 2) * w[:, None]  # (N,6,7)
        e = torch.cat([pos - p, rot_error(rot, r)], -1) * w
        if cfg.table_clearance > 0:
            # residual convention: e = target - value, so the clearance row enters as e = res, J = -d res/dq
            res, jac = clearance_residual(origins, axes, cfg.clearance_points, cfg.table_clearance,
                                          cfg.clearance_weight)
            j, e = torch.cat([j, -jac], 1), torch.cat([e, res], 1)
        h = j.transpose(1, 2) @ j + (cfg.damping + cfg.reg) * eye
        g = j.transpose(1, 2) @ e[..., None] - cfg.reg * (q - q_ref)[..., None]
        step = torch.linalg.solve(h, g).squeeze(-1).clamp(-0.5, 0.5)
        q = torch.minimum(torch.maximum(q + step, chain.lower), chain.upper)
    p, r, _, _ = chain.fk(q)
    return q, (p - pos).norm(dim=-1), rot_error(rot, r).norm(dim=-1)
