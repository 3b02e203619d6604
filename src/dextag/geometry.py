"""Batched rotation helpers in torch. Quaternions are wxyz (MuJoCo's order); leading dims are free.

numpy callers: wrap with torch.as_tensor(...) and .numpy(); these are the only quaternion maths in dextag.
"""

from __future__ import annotations

import math

import torch

Tensor = torch.Tensor


def quat_normalize(q: Tensor, eps: float = 1e-12) -> Tensor:
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def quat_conj(q: Tensor) -> Tensor:
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def quat_mul(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product a*b (apply b first, then a)."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def quat_apply(q: Tensor, v: Tensor) -> Tensor:
    """Rotate vectors v (...,3) by unit quaternions q (...,4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def quat_to_mat(q: Tensor) -> Tensor:
    """(...,4) wxyz -> (...,3,3) rotation matrices."""
    w, x, y, z = quat_normalize(q).unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(q.shape[:-1] + (3, 3))


def mat_to_quat(m: Tensor) -> Tensor:
    """(...,3,3) -> (...,4) wxyz with w >= 0 (numerically robust branch selection)."""
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    cands = torch.stack(
        [
            torch.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
            torch.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            torch.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22, m[..., 1, 2] + m[..., 2, 1]], -1),
            torch.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 - m00 - m11 + m22], -1),
        ],
        dim=-2,
    )
    diag = torch.stack([trace, m00, m11, m22], dim=-1)
    best = diag.argmax(dim=-1, keepdim=True)
    q = torch.take_along_dim(cands, best[..., None].expand(best.shape[:-1] + (1, 4)), dim=-2).squeeze(-2)
    q = quat_normalize(q)
    return torch.where(q[..., :1] < 0, -q, q)


def axis_angle_to_quat(axis_angle: Tensor) -> Tensor:
    """(...,3) rotation vector (rad) -> (...,4) wxyz."""
    angle = axis_angle.norm(dim=-1, keepdim=True)
    half = 0.5 * angle
    # sin(half)/angle -> 0.5 as angle -> 0
    scale = torch.where(angle > 1e-8, torch.sin(half) / angle.clamp_min(1e-12), 0.5 - angle * angle / 48.0)
    return torch.cat([torch.cos(half), axis_angle * scale], dim=-1)


def quat_to_axis_angle(q: Tensor) -> Tensor:
    """(...,4) wxyz -> (...,3) rotation vector with angle in [0, pi]."""
    q = quat_normalize(q)
    q = torch.where(q[..., :1] < 0, -q, q)
    sin_half = q[..., 1:].norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(sin_half, q[..., :1])
    scale = torch.where(sin_half > 1e-8, angle / sin_half.clamp_min(1e-12), 2.0 + 0 * angle)
    return q[..., 1:] * scale


def quat_angle(a: Tensor, b: Tensor) -> Tensor:
    """Geodesic angle (rad, in [0, pi]) between rotations a and b; q and -q are the same rotation."""
    dot = (quat_normalize(a) * quat_normalize(b)).sum(-1).abs().clamp(max=1.0)
    return 2.0 * torch.acos(dot)


def axis_angle_between(a: Tensor, b: Tensor, axis: Tensor) -> Tensor:
    """Angle (rad) between rotations a and b ignoring any rotation about the body-frame `axis` (3,).

    Used for axially symmetric objects (the pen): only where the symmetry axis points matters.
    """
    axis = axis.to(a) / axis.norm()
    va = quat_apply(a, axis.expand(a.shape[:-1] + (3,)))
    vb = quat_apply(b, axis.expand(b.shape[:-1] + (3,)))
    cos = (va * vb).sum(-1).clamp(-1.0, 1.0)
    return torch.acos(cos)


def quat_slerp(a: Tensor, b: Tensor, t: Tensor) -> Tensor:
    """Spherical interpolation between unit quaternions a and b at fractions t (...,) in [0,1]."""
    a, b = quat_normalize(a), quat_normalize(b)
    dot = (a * b).sum(-1, keepdim=True)
    b = torch.where(dot < 0, -b, b)
    dot = dot.abs().clamp(max=1.0)
    t = t[..., None]
    theta = torch.acos(dot)
    sin_theta = torch.sin(theta)
    small = sin_theta < 1e-6
    wa = torch.where(small, 1 - t, torch.sin((1 - t) * theta) / sin_theta.clamp_min(1e-12))
    wb = torch.where(small, t, torch.sin(t * theta) / sin_theta.clamp_min(1e-12))
    return quat_normalize(wa * a + wb * b)


def yaw_quat(yaw: Tensor) -> Tensor:
    """Rotation about world z by `yaw` (...,) rad -> (...,4)."""
    half = 0.5 * yaw
    zero = torch.zeros_like(half)
    return torch.stack([torch.cos(half), zero, zero, torch.sin(half)], dim=-1)


def transform_points(pos: Tensor, quat: Tensor, points: Tensor) -> Tensor:
    """Frame (pos (...,3), quat (...,4)) applied to points (...,P,3) given in that frame -> parent frame."""
    return quat_apply(quat[..., None, :], points) + pos[..., None, :]


def inverse_transform_points(pos: Tensor, quat: Tensor, points: Tensor) -> Tensor:
    """Parent-frame points (...,P,3) expressed in the frame (pos, quat)."""
    return quat_apply(quat_conj(quat)[..., None, :], points - pos[..., None, :])


DEG = math.pi / 180.0
