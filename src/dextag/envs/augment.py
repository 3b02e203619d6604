"""Trajectory-level SE(2) + scale augmentation, one draw per episode, applied consistently to a reference.

A world point p (m) maps to  p' = R_z(yaw) (c + s (p - c) - b) + b + shift,  where
- c = scale centre: the reference's object position at the start frame, projected onto the table (z = 0),
  so the table stays at z = 0 and heights scale with the object;
- b = rotation pivot on the table: the robot base's vertical axis (joint1 of the xArm7), so that the
  yaw is exactly `joint1 += yaw` for the arm's reference joints;
- shift (2,) planar translation, s uniform scale.
Quaternions (world) map to q' = R_z(yaw) q. Wrist-frame vectors (fingertip positions) scale by s.
Relative hand-object geometry is therefore kept up to the scale s (tests check this).
The arm's reference joints are exact for the yaw and approximate for shift and scale (the policy tracks
the transformed wrist, fingertip and object targets); hand joints and tactile maps are unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from dextag.geometry import quat_apply, quat_mul, yaw_quat
from dextag.kinematics.chain import ArmChain
from dextag.kinematics.ik import ArmIKConfig, solve_arm

Tensor = torch.Tensor


@dataclass
class AugmentConfig:
    """Ranges of the per-episode draw (uniform). All zero / (1, 1) disables the augmentation."""

    yaw: float = math.pi / 12  # rad, +-
    shift: float = 0.03  # m, +- in x and y
    scale: tuple[float, float] = (0.95, 1.05)
    enabled: bool = True

    def scaled(self, factor: float) -> "AugmentConfig":
        """The same draw with every range times `factor` (0: off, 1: unchanged); scale stays centred on 1."""
        if factor < 0:
            raise ValueError(f"augmentation factor: expected >= 0, found {factor}")
        lo, hi = self.scale
        return AugmentConfig(self.yaw * factor, self.shift * factor, (1 + (lo - 1) * factor, 1 + (hi - 1) * factor),
                             self.enabled and factor > 0)


@dataclass
class Augmentation:
    """One draw per env: yaw (N,) rad, shift (N,2) m, scale (N,), centre c (N,3) m, pivot b (N,3) m."""

    yaw: Tensor
    shift: Tensor
    scale: Tensor
    center: Tensor
    pivot: Tensor

    def index(self, ids: Tensor) -> "Augmentation":
        return Augmentation(self.yaw[ids], self.shift[ids], self.scale[ids], self.center[ids], self.pivot[ids])

    def assign(self, ids: Tensor, other: "Augmentation") -> None:
        """Write `other` (len(ids) rows) into rows `ids` in place."""
        for name in ("yaw", "shift", "scale", "center", "pivot"):
            getattr(self, name)[ids] = getattr(other, name)


def on_table(p: Tensor) -> Tensor:
    """Project (N,3) points onto the table plane z = 0."""
    return torch.cat([p[..., :2], torch.zeros_like(p[..., 2:])], dim=-1)


def identity(n: int, pivot: Tensor, device="cpu") -> Augmentation:
    """No-op augmentation for n envs (evaluation)."""
    z = torch.zeros(n, device=device)
    return Augmentation(z.clone(), torch.zeros(n, 2, device=device), torch.ones(n, device=device),
                        torch.zeros(n, 3, device=device), on_table(pivot.expand(n, 3).to(device)).clone())


def sample(cfg: AugmentConfig, center: Tensor, pivot: Tensor, generator: torch.Generator | None = None) -> Augmentation:
    """Draw one augmentation per row of `center` (N,3) (start-frame object position, world m).

    pivot (3,) or (N,3) m: the robot base axis position (only its xy is used).
    """
    n, device = center.shape[0], center.device
    if not cfg.enabled:
        return identity(n, pivot, device)

    def u(*shape):
        return torch.rand(*shape, generator=generator, device=device) * 2.0 - 1.0

    lo, hi = cfg.scale
    scale = lo + (hi - lo) * torch.rand(n, generator=generator, device=device)
    return Augmentation(u(n) * cfg.yaw, u(n, 2) * cfg.shift, scale, on_table(center), on_table(pivot.expand(n, 3)).clone())


def _expand(x: Tensor, like: Tensor) -> Tensor:
    """Reshape a per-env (N, k) tensor to broadcast against (N, ..., k)."""
    return x.reshape(x.shape[:1] + (1,) * (like.dim() - x.dim()) + x.shape[1:])


def apply_points(aug: Augmentation, p: Tensor) -> Tensor:
    """Transform world points p (N, ..., 3) m. Returns the same shape."""
    c, b = _expand(aug.center, p), _expand(aug.pivot, p)
    s = _expand(aug.scale[:, None], p)
    q = _expand(yaw_quat(aug.yaw), p).expand(p.shape[:-1] + (4,))
    shift = torch.cat([aug.shift, torch.zeros_like(aug.shift[:, :1])], dim=-1)
    rotated = quat_apply(q, c + s * (p - c) - b)
    return rotated + b + _expand(shift, p)


def apply_quats(aug: Augmentation, q: Tensor) -> Tensor:
    """Transform world orientations q (N, ..., 4) wxyz: R_z(yaw) q."""
    r = _expand(yaw_quat(aug.yaw), q).expand(q.shape)
    return quat_mul(r, q)


def apply_local(aug: Augmentation, v: Tensor) -> Tensor:
    """Scale body-frame vectors v (N, ..., 3) (e.g. fingertips in the wrist frame) by s."""
    return _expand(aug.scale[:, None], v) * v


def apply_arm_joints(aug: Augmentation, arm_q: Tensor) -> Tensor:
    """Arm reference joints (N, ..., 7) rad with the yaw added to joint1 (the vertical base joint)."""
    out = arm_q.clone()
    out[..., 0] = out[..., 0] + _expand(aug.yaw[:, None], arm_q[..., :1])[..., 0]
    return out


_ARM_CHAIN = []


def arm_joint_offset(arm_q: Tensor, wrist_shift: Tensor, iters: int = 4) -> Tensor:
    """Joint offset (n,7) rad that moves the palm by `wrist_shift` (n,3) m from arm joints `arm_q` (n,7).

    The yaw is exact through joint1; the shift/scale part of an augmentation moves the reference wrist by
    a few cm, which damped least-squares IK on the xArm7 chain (`dextag.retarget`) absorbs. The env adds
    this offset to the arm reference joints of the whole episode (exact at the start frame, first-order
    elsewhere). The palm orientation is held.
    """
    if not _ARM_CHAIN:
        _ARM_CHAIN.append(ArmChain.xarm7())
    chain = _ARM_CHAIN[0]
    q0 = arm_q.detach().cpu().double()  # the chain lives on the CPU in float64
    pos, rot, _, _ = chain.fk(q0)
    q, _, _ = solve_arm(chain, pos + wrist_shift.detach().cpu().double(), rot, q0,
                        cfg=ArmIKConfig(iters=iters, reg=1e-6))
    return (q - q0).to(arm_q)
