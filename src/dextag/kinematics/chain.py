"""Batched forward kinematics of serial revolute chains in torch: the WUJI hand and the xArm7 arm.

A chain is a list of joints; joint k's frame is `parent_frame * origin_k * Rot(axis, q_k)`.
Hand: 5 fingers x 4 joints, every joint about its child-frame +y (robot-facts.md 1.3), the
fingertip point a fixed offset in link4 (robot-facts 1.9). Arm: 7 joints about child +z
(robot-facts 2.2). Positions in metres, quaternions wxyz, batch dim first.

`HandChain.from_mjmodel` reads the same numbers from a compiled MuJoCo hand (engineer B's
`build_hand()`), `HandChain.wuji()` uses the published table; a test checks that they agree.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import torch

from dextag.geometry import quat_to_mat, mat_to_quat

Tensor = torch.Tensor

# --- WUJI right hand, robot-facts.md 1.4 / 1.9 (MJCF body pos + quat, per finger, per joint) -------
_WUJI_J1_POS = [
    (0.0084399, 0.020587, 0.028893),
    (-0.0058701, 0.029434, 0.091917),
    (-0.01046, 0.0074615, 0.089544),
    (-0.0076649, -0.013712, 0.084429),
    (-0.0022687, -0.034001, 0.074281),
]
_WUJI_J1_QUAT = [
    (0.68222, -0.61767, 0.080505, -0.38286),
    (0.99169, -0.058829, -0.029275, -0.11061),
    (0.99905, -1.27e-5, -0.043619, 2.91e-4),
    (0.99779, 0.046102, -0.040588, 0.0254),
    (0.99087, 0.099317, -0.038325, 0.082736),
]
_THUMB_REST_POS = [(-0.0047549, -0.0058191, 0.014132), (-0.00026671, 0.0009915, 0.034666), (0.0, 0.0002, 0.0295)]
_THUMB_REST_QUAT = [(0.72625, 0.29085, -0.085591, -0.61696), (0.81574, 0.015004, 0.021238, 0.57784), (1, 0, 0, 0)]
_FINGER_REST_POS = [(0.0022, 0.0, 0.004), (0.0, 0.00475, 0.043618), (0.0, -0.0002, 0.0295)]
_FINGER_REST_QUAT = [(0.70711, 0, 0, 0.70711), (0.70701, 0, 0, -0.7072), (1, 0, 0, 0)]
_WUJI_TIP = [
    (-0.00105, -0.0002, 0.0313),
    (-0.00105, 0.0002, 0.0267),
    (-0.00104909, 0.00020104, 0.0267),
    (-0.00105961, 0.000190451, 0.0267),
    (-0.00104464, 0.00021131, 0.0267),
]
_WUJI_LOWER = [0.0475, -0.1387, -0.4642, -0.4699, -0.1585, -0.37, -0.4777, -0.4683, -0.1644, -0.37, -0.4739,
               -0.4684, -0.1554, -0.37, -0.4765, -0.4777, -0.1626, -0.37, -0.4768, -0.4683]
_WUJI_UPPER = [1.6033, 0.9324, 1.5623, 1.5568, 1.5604, 0.37, 1.5485, 1.5753, 1.5516, 0.37, 1.5512, 1.5745,
               1.5585, 0.37, 1.5487, 1.5634, 1.5585, 0.37, 1.5490, 1.5735]
HAND_BODY_NAMES = [f"right_finger{f}_link{k}" for f in range(1, 6) for k in range(1, 5)]
HAND_JOINT_NAMES = [f"right_finger{f}_joint{k}" for f in range(1, 6) for k in range(1, 5)]


def _rpy_quat(r: float, p: float, y: float) -> tuple[float, float, float, float]:
    """URDF rpy (R = Rz(y) Ry(p) Rx(r)) -> wxyz."""
    cr, sr, cp, sp, cy, sy = np.cos(r / 2), np.sin(r / 2), np.cos(p / 2), np.sin(p / 2), np.cos(y / 2), np.sin(y / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def _axis_rot(axis: int, q: Tensor) -> Tensor:
    """Rotation matrices (…,3,3) about the unit axis x/y/z (0/1/2) by angles q (…)."""
    c, s = torch.cos(q), torch.sin(q)
    o, z = torch.ones_like(q), torch.zeros_like(q)
    if axis == 1:
        rows = [c, z, s, z, o, z, -s, z, c]
    elif axis == 2:
        rows = [c, -s, z, s, c, z, z, z, o]
    else:
        rows = [o, z, z, z, c, -s, z, s, c]
    return torch.stack(rows, -1).reshape(q.shape + (3, 3))


@dataclass
class HandFK:
    """FK of the hand in the palm (= wrist) frame. Shapes: link_* (N,5,4,…), tip_* (N,5,…), m / rotation."""

    link_pos: Tensor  # (N,5,4,3) joint k frame origin
    link_rot: Tensor  # (N,5,4,3,3) joint k frame after its rotation
    tip_pos: Tensor  # (N,5,3)
    tip_rot: Tensor  # (N,5,3,3)

    @property
    def tip_quat(self) -> Tensor:
        return mat_to_quat(self.tip_rot)


@dataclass
class HandChain:
    """5 fingers x 4 revolute joints about child +y. All tensors float64 unless cast with `.to()`."""

    joint_pos: Tensor  # (5,4,3) joint-frame origin in the parent frame, m
    joint_quat: Tensor  # (5,4,4) wxyz
    tip_offset: Tensor  # (5,3) fingertip point in the link4 frame, m
    lower: Tensor  # (20,) rad
    upper: Tensor  # (20,) rad

    @classmethod
    def wuji(cls) -> "HandChain":
        pos, quat = [], []
        for f in range(5):
            rest_p, rest_q = (_THUMB_REST_POS, _THUMB_REST_QUAT) if f == 0 else (_FINGER_REST_POS, _FINGER_REST_QUAT)
            pos.append([_WUJI_J1_POS[f], *rest_p])
            quat.append([_WUJI_J1_QUAT[f], *rest_q])
        q = torch.tensor(quat, dtype=torch.float64)
        return cls(torch.tensor(pos, dtype=torch.float64), q / q.norm(dim=-1, keepdim=True),
                   torch.tensor(_WUJI_TIP, dtype=torch.float64), torch.tensor(_WUJI_LOWER, dtype=torch.float64),
                   torch.tensor(_WUJI_UPPER, dtype=torch.float64))

    @classmethod
    def from_mjmodel(cls, model, tip_offset: Tensor | None = None) -> "HandChain":
        """Read body pos/quat and joint ranges of `right_finger{f}_link{k}` from a compiled MjModel."""
        import mujoco

        pos, quat, lo, hi = [], [], [], []
        for name, jname in zip(HAND_BODY_NAMES, HAND_JOINT_NAMES):
            b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, jname)
            if b < 0 or j < 0:
                raise ValueError(f"hand model has no body {name} / joint {jname}")
            pos.append(model.body_pos[b].copy())
            quat.append(model.body_quat[b].copy())
            lo.append(model.jnt_range[j, 0])
            hi.append(model.jnt_range[j, 1])
        wuji = cls.wuji()
        return cls(torch.tensor(np.array(pos)).reshape(5, 4, 3), torch.tensor(np.array(quat)).reshape(5, 4, 4),
                   wuji.tip_offset if tip_offset is None else tip_offset, torch.tensor(lo), torch.tensor(hi))

    def to(self, dtype=torch.float32) -> "HandChain":
        return replace(self, **{k: getattr(self, k).to(dtype) for k in ("joint_pos", "joint_quat", "tip_offset",
                                                                          "lower", "upper")})

    def mid(self) -> Tensor:
        return 0.5 * (self.lower + self.upper)

    def fk(self, q: Tensor) -> HandFK:
        """q (N,20) rad -> HandFK in the palm frame."""
        n = q.shape[0]
        q = q.reshape(n, 5, 4)
        origin_rot = quat_to_mat(self.joint_quat)  # (5,4,3,3)
        rot = torch.eye(3, dtype=q.dtype).expand(n, 5, 3, 3)
        pos = torch.zeros(n, 5, 3, dtype=q.dtype)
        link_pos, link_rot = [], []
        for k in range(4):
            pos = pos + (rot @ self.joint_pos[:, k, :, None]).squeeze(-1)
            rot = rot @ origin_rot[:, k] @ _axis_rot(1, q[:, :, k])
            link_pos.append(pos)
            link_rot.append(rot)
        tip = pos + (rot @ self.tip_offset[:, :, None]).squeeze(-1)
        return HandFK(torch.stack(link_pos, 2), torch.stack(link_rot, 2), tip, rot)

    def tip_jacobian(self, fk: HandFK) -> Tensor:
        """d tip_pos / d q: (N,5,3,4) per finger (each tip depends only on its finger's 4 joints)."""
        axis = fk.link_rot[..., :, 1]  # (N,5,4,3) joint axis (+y of the joint frame) in the palm frame
        lever = fk.tip_pos[:, :, None, :] - fk.link_pos  # (N,5,4,3)
        return torch.cross(axis, lever, dim=-1).transpose(-1, -2)


# --- xArm7, robot-facts.md 2.2 -------------------------------------------------------------------
_PI2 = float(np.pi / 2)
_XARM_ORIGINS = [((0, 0, 0.267), (0, 0, 0)), ((0, 0, 0), (-_PI2, 0, 0)), ((0, -0.293, 0), (_PI2, 0, 0)),
                 ((0.0525, 0, 0), (_PI2, 0, 0)), ((0.0775, -0.3425, 0), (_PI2, 0, 0)), ((0, 0, 0), (_PI2, 0, 0)),
                 ((0.076, 0.097, 0), (-_PI2, 0, 0))]
XARM_LOWER = (-6.28319, -2.059, -6.28319, -0.19198, -6.28319, -1.69297, -6.28319)
XARM_UPPER = (6.28319, 2.0944, 6.28319, 3.927, 6.28319, 3.14159, 6.28319)
XARM_HOME = (0.0, -0.247, 0.0, 0.909, 0.0, 1.15644, 0.0)


@dataclass
class ArmChain:
    """xArm7: 7 joints about child +z. `base_pos/base_quat` place link_base in the world; `mount_*` is the
    flange (link7) -> palm transform. Tensors float64."""

    joint_pos: Tensor  # (7,3)
    joint_quat: Tensor  # (7,4)
    lower: Tensor
    upper: Tensor
    base_pos: Tensor  # (3,)
    base_quat: Tensor  # (4,)
    mount_pos: Tensor  # (3,)
    mount_quat: Tensor  # (4,)

    @classmethod
    def xarm7(cls, base_pos=(-0.45, 0.0, 0.0), base_quat=(1.0, 0.0, 0.0, 0.0), mount_pos=(0.0, 0.0, 0.05),
              mount_quat=(1.0, 0.0, 0.0, 0.0)) -> "ArmChain":
        t = lambda x: torch.tensor(x, dtype=torch.float64)  # noqa: E731
        return cls(t([o[0] for o in _XARM_ORIGINS]), t([_rpy_quat(*o[1]) for o in _XARM_ORIGINS]), t(XARM_LOWER),
                   t(XARM_UPPER), t(base_pos), t(base_quat), t(mount_pos), t(mount_quat))

    @cached_property
    def _const_rot(self) -> tuple[Tensor, Tensor, Tensor]:
        """Base, per-joint origin and mount rotations: constant, so converted once (FK is the IK's hot loop)."""
        return quat_to_mat(self.base_quat), quat_to_mat(self.joint_quat), quat_to_mat(self.mount_quat)

    def fk(self, q: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """q (N,7) -> palm pos (N,3), palm rot (N,3,3), joint origins (N,7,3), joint axes (N,7,3), world frame."""
        n = q.shape[0]
        base_rot, origin_rot, mount_rot = self._const_rot
        joint_rot = _axis_rot(2, q)  # (N,7,3,3), one call for all joints
        rot = base_rot.expand(n, 3, 3)
        pos = self.base_pos.expand(n, 3)
        origins, axes = [], []
        for k in range(7):
            pos = pos + rot @ self.joint_pos[k]
            rot = rot @ origin_rot[k]
            origins.append(pos)
            axes.append(rot[..., :, 2])
            rot = rot @ joint_rot[:, k]
        palm_pos = pos + rot @ self.mount_pos
        palm_rot = rot @ mount_rot
        return palm_pos, palm_rot, torch.stack(origins, 1), torch.stack(axes, 1)
