"""MANO right-hand kinematics for the OakInk2 importer: quaternion pose -> joint and fingertip positions.

OakInk2 stores MANO as `pose_coeffs (16,4)` wxyz quaternions (global orientation first, then the 15
finger joints, each relative to its parent), `tsl (3,)` m and `betas (10,)`. Joint *rotations* follow
from the pose alone; joint *positions* need the hand's rest skeleton, which comes from the MANO model
(`v_template`, `shapedirs`, `J_regressor`). The MANO model files are licensed separately and are
**never downloaded** by dextag: the user passes their path (`--mano-model`). Accepted: a `.npz` with
`v_template (778,3)`, `shapedirs (778,3,10)`, `J_regressor (16,778)` (dense), e.g. converted once from
`MANO_RIGHT.pkl` with the official loader; or a `.pkl` holding those keys as plain numpy arrays (read
by `dextag.data.safe_pickle`; the original chumpy pickle is refused, convert it). One-time conversion of
the official file (which you trust; it needs `chumpy` and `scipy`), outside dextag:

    m = pickle.load(open("MANO_RIGHT.pkl", "rb"), encoding="latin1")
    np.savez("MANO_RIGHT.npz", v_template=np.array(m["v_template"]), shapedirs=np.array(m["shapedirs"]),
             J_regressor=m["J_regressor"].toarray())

Approximation (documented): fingertips are the manotorch tip vertices (745, 317, 444, 556, 673,
thumb -> little) attached **rigidly** to their distal joint, i.e. blend skinning and pose correctives
are ignored for the tips (these vertices are skinned almost entirely to the distal joint).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dextag.data import safe_pickle
from dextag.errors import DextagError
from dextag.geometry import mat_to_quat, quat_apply, quat_mul, quat_normalize

# MANO joint order: 0 wrist, 1-3 index, 4-6 middle, 7-9 little, 10-12 ring, 13-15 thumb.
MANO_PARENTS = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14)
MANO_DISTAL_JOINTS = (15, 3, 6, 12, 9)  # thumb, index, middle, ring, little (dextag order)
MANO_TIP_VERTICES = (745, 317, 444, 556, 673)  # manotorch tip vertex ids, same order
MANO_N_JOINTS = 16


@dataclass(frozen=True)
class HandSkeleton:
    """A right hand at rest (zero pose): `rest_joints (16,3)` m and `tip_offsets (5,3)` m, each tip
    relative to its distal joint (thumb -> little), both in the MANO canonical frame."""

    rest_joints: np.ndarray
    tip_offsets: np.ndarray


def load_mano_skeleton(path: str | os.PathLike, betas: np.ndarray) -> HandSkeleton:
    """Rest skeleton of the MANO model at `path` for shape `betas (10,)`. Clear error if missing/bad."""
    path = Path(path)
    if not path.exists():
        raise DextagError(f"{path}: expected the MANO right-hand model (user-supplied, from mano.is.tue.mpg.de; "
                          "dextag never downloads it), found no such file")
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as f:
                model = {k: f[k] for k in f.files}
        except Exception as err:
            raise DextagError(f"{path}: expected a MANO .npz, found an unreadable file ({type(err).__name__})") from None
    else:
        model = safe_pickle.load(path)
        if not isinstance(model, dict):
            raise DextagError(f"{path}: expected a dict of MANO arrays, found {type(model).__name__}")
    need = {"v_template": (778, 3), "shapedirs": (778, 3, None), "J_regressor": (16, 778)}
    for key, shape in need.items():
        arr = model.get(key)
        if arr is None or not hasattr(arr, "shape") or len(arr.shape) != len(shape) or any(
                s is not None and s != a for s, a in zip(shape, arr.shape)):
            raise DextagError(f"{path}:{key}: expected an array of shape {shape}, found "
                              f"{getattr(arr, 'shape', type(arr).__name__)}")
    betas = np.asarray(betas, dtype=np.float64).reshape(-1)
    shapedirs = np.asarray(model["shapedirs"], dtype=np.float64)
    n = min(len(betas), shapedirs.shape[2])
    verts = np.asarray(model["v_template"], dtype=np.float64) + shapedirs[:, :, :n] @ betas[:n]
    joints = np.asarray(model["J_regressor"], dtype=np.float64) @ verts
    tips = verts[list(MANO_TIP_VERTICES)] - joints[list(MANO_DISTAL_JOINTS)]
    return HandSkeleton(rest_joints=joints, tip_offsets=tips)


def global_rotations(pose_quat: torch.Tensor) -> torch.Tensor:
    """(T,16,4) local wxyz (joint 0 = global orientation) -> (T,16,4) world rotations of each joint."""
    pose_quat = quat_normalize(pose_quat)
    rots = [pose_quat[:, 0]]
    for j in range(1, MANO_N_JOINTS):
        rots.append(quat_mul(rots[MANO_PARENTS[j]], pose_quat[:, j]))
    return torch.stack(rots, dim=1)


def forward_kinematics(pose_quat: torch.Tensor, tsl: torch.Tensor, skeleton: HandSkeleton
                       ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """MANO forward kinematics (as manotorch, no centering).

    pose_quat (T,16,4) wxyz, tsl (T,3) m -> joints (T,16,3) m, joint rotations (T,16,4) wxyz,
    fingertips (T,5,3) m (thumb -> little), all in the MANO world frame. The global rotation turns the
    hand about its rest wrist joint; `tsl` is added last (so the wrist is at `rest_joints[0] + tsl`).
    """
    rest = torch.as_tensor(skeleton.rest_joints, dtype=pose_quat.dtype)
    rots = global_rotations(pose_quat)
    pos = [rest[0].expand(len(tsl), 3)]
    for j in range(1, MANO_N_JOINTS):
        p = MANO_PARENTS[j]
        pos.append(pos[p] + quat_apply(rots[:, p], (rest[j] - rest[p]).expand(len(tsl), 3)))
    joints = torch.stack(pos, dim=1) + tsl[:, None]
    offsets = torch.as_tensor(skeleton.tip_offsets, dtype=pose_quat.dtype)
    distal = list(MANO_DISTAL_JOINTS)
    tips = joints[:, distal] + quat_apply(rots[:, distal], offsets.expand(len(tsl), 5, 3))
    return joints, rots, tips


def palm_frame(joints: torch.Tensor) -> torch.Tensor:
    """Palm frame (T,4) wxyz from MANO joints (T,16,3): +z wrist->middle MCP, +y little->index MCP, x = y×z."""
    z = joints[:, 4] - joints[:, 0]
    z = z / z.norm(dim=-1, keepdim=True)
    y = joints[:, 1] - joints[:, 7]
    y = y - (y * z).sum(-1, keepdim=True) * z
    y = y / y.norm(dim=-1, keepdim=True)
    x = torch.cross(y, z, dim=-1)
    return mat_to_quat(torch.stack([x, y, z], dim=-1))
