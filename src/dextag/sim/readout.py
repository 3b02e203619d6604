"""Backend-independent read-out: (qpos, qvel, sensordata) tensors -> `SimState`.

Both backends call `Readout.state` on their raw buffers, so the tensors (and their meaning) are identical.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import mujoco
import numpy as np
import torch
from torch import Tensor

from dextag.geometry import quat_apply, quat_conj
from dextag.sim.model import SimModel
from dextag.sim.state import BAD_QPOS_LIMIT, BAD_QVEL_LIMIT, SimState
from dextag.tactile.sdf import compile_parts, object_sdf

_GEOM_TYPES = {
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_BOX: "box",
}


@dataclass(frozen=True)
class GeomPart:
    """A `Part` read back from a compiled model geom (object body frame, MuJoCo size semantics)."""

    type: str
    size: tuple
    pos: tuple
    quat: tuple
    grid: Any = None


def parts_from_model(sim: SimModel) -> list[GeomPart]:
    """The object's colliding primitive geoms as `Part`s. Raises ValueError when there are none."""
    m = sim.model
    parts = []
    for g in sim.object_geoms:
        if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
            continue
        t = _GEOM_TYPES.get(int(m.geom_type[g]))
        if t is None:
            continue
        parts.append(GeomPart(t, tuple(m.geom_size[g]), tuple(m.geom_pos[g]), tuple(m.geom_quat[g])))
    if not parts:
        raise ValueError("object: no colliding primitive geoms; pass object_parts (e.g. ObjectSpec.parts)")
    return parts


class Readout:
    """Slices a backend's raw buffers into `SimState` tensors (float32 on `device`)."""

    def __init__(self, sim: SimModel, object_parts: Sequence[Any] | None, device: torch.device | str = "cpu"):
        self.sim, self.device = sim, torch.device(device)
        parts = getattr(object_parts, "parts", object_parts) if object_parts is not None else parts_from_model(sim)
        self.parts = compile_parts(parts, self.device, torch.float32)
        s = sim.sensor
        self.fingertip = slice(s["fingertip0"][0], s[f"fingertip{len(sim.names.fingertip_sites) - 1}"][1])
        nb = len(sim.hand_body_names)
        self.hand = slice(s["hand0_pos"][0], s[f"hand{nb - 1}_quat"][1])
        arm = [s[f"arm{i}"][0] for i in range(len(sim.arm_body_names))]
        self.arm_force_idx = torch.tensor([[a + 1, a + 2, a + 3] for a in arm], device=self.device)  # skip 'found'
        self.num_hand_bodies = nb
        self.dist_adr = (torch.as_tensor(sim.fingertip_dist_adr, device=self.device)
                         if sim.fingertip_dist_adr is not None else None)

    def _get(self, sd: Tensor, key: str) -> Tensor:
        a, b = self.sim.sensor[key]
        return sd[:, a:b]

    def poses(self, sensordata: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """The tactile sensor's inputs only: hand_body_pos (N,B,3), hand_body_quat (N,B,4), object pos/quat."""
        sd = sensordata.to(dtype=torch.float32, device=self.device)
        hand = sd[:, self.hand].reshape(sd.shape[0], self.num_hand_bodies, 7)
        return hand[..., :3], hand[..., 3:], self._get(sd, "object_pos"), self._get(sd, "object_quat")

    def state(self, qpos: Tensor, qvel: Tensor, sensordata: Tensor, failed: Tensor | None = None) -> SimState:
        """qpos (N,nq), qvel (N,nv), sensordata (N,nsensordata) any float dtype; failed (N,) bool or None."""
        f32 = dict(dtype=torch.float32, device=self.device)
        qpos, qvel, sd = qpos.to(**f32), qvel.to(**f32), sensordata.to(**f32)
        n = qpos.shape[0]
        fingertip = sd[:, self.fingertip].reshape(n, -1, 3)
        hand = sd[:, self.hand].reshape(n, self.num_hand_bodies, 7)
        arm_force = sd[:, self.arm_force_idx].norm(dim=-1).sum(dim=-1)  # (N, n_arm, 3) -> (N,)
        table = self._get(sd, "table")[:, 1:4].norm(dim=-1)
        obj_pos, obj_quat = self._get(sd, "object_pos"), self._get(sd, "object_quat")
        if self.dist_adr is not None:
            dist = sd[:, self.dist_adr]
        else:
            local = quat_apply(quat_conj(obj_quat)[:, None].expand(-1, fingertip.shape[1], 4),
                               fingertip - obj_pos[:, None])
            dist = object_sdf(self.parts, local)
        bad = bad_worlds(qpos, qvel, self.sim)
        if failed is not None:
            bad |= failed.to(self.device)
        return SimState(
            qpos=qpos, qvel=qvel,
            wrist_pos=self._get(sd, "wrist_pos"), wrist_quat=self._get(sd, "wrist_quat"),
            wrist_linvel=self._get(sd, "wrist_linvel"), wrist_angvel=self._get(sd, "wrist_angvel"),
            fingertip_pos=fingertip,
            object_pos=obj_pos, object_quat=obj_quat,
            object_linvel=self._get(sd, "object_linvel"), object_angvel=self._get(sd, "object_angvel"),
            arm_contact_force=arm_force, table_force=table,
            fingertip_dist=dist,
            hand_body_pos=hand[..., :3], hand_body_quat=hand[..., 3:],
            bad=bad,
        )


def bad_worlds(qpos: Tensor, qvel: Tensor, sim: SimModel) -> Tensor:
    """(N,) bool: any non-finite qpos/qvel, any |qvel| > BAD_QVEL_LIMIT, or object/joint |qpos| > BAD_QPOS_LIMIT."""
    finite = torch.isfinite(qpos).all(dim=-1) & torch.isfinite(qvel).all(dim=-1)
    big = (qvel.abs() > BAD_QVEL_LIMIT).any(dim=-1) | (qpos.abs() > BAD_QPOS_LIMIT).any(dim=-1)
    return ~finite | big


def to_numpy_mask(mask: Tensor | np.ndarray | None, n: int) -> np.ndarray:
    """A (N,) bool numpy mask from a torch/numpy mask or None (= all)."""
    if mask is None:
        return np.ones(n, dtype=bool)
    m = mask.detach().cpu().numpy() if isinstance(mask, torch.Tensor) else np.asarray(mask)
    if m.dtype != bool or m.shape != (n,):
        raise ValueError(f"reset: expected a ({n},) bool mask, found {m.dtype} {m.shape}")
    return m
