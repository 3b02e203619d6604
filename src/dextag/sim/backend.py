"""The `Backend` protocol (one MJCF, CPU or Warp, the same tensors out) and the `SimState` read-out.

All tensors are torch, batched `(N, …)`, SI units, world frame, quaternions wxyz, float32 (qpos/qvel too).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Protocol, runtime_checkable

import torch
from torch import Tensor

from dextag.constants import CONTROL_SUBSTEPS

# A world is reported `bad` (NaN/Inf, or past these magnitudes) until it is reset.
BAD_QVEL_LIMIT = 1.0e3  # rad/s or m/s on any dof
BAD_QPOS_LIMIT = 1.0e2  # m (object position) or rad (joints)


@dataclass
class SimState:
    """The state read-out of N worlds.

    qpos (N, nq), qvel (N, nv): full generalized state (layout: arm 7, hand 20, object 7 pos+wxyz / 6 dofs).
    wrist_pos (N,3) m, wrist_quat (N,4): palm body frame. wrist_linvel, wrist_angvel (N,3) m/s, rad/s.
    fingertip_pos (N,5,3) m: fingertip sites, thumb -> little.
    object_pos (N,3), object_quat (N,4), object_linvel (N,3), object_angvel (N,3): object body frame.
    arm_contact_force (N,) N: sum over the arm links of |net contact force| on that link.
    table_force (N,) N: |net contact force| between the hand (palm subtree) and the table.
    fingertip_dist (N,5) m: signed fingertip-object distance (negative = penetration): the scene's distance
        sensors (distal capsule surface to object, capped at their cutoff) when it has them, else the object
        SDF at the fingertip sites.
    hand_body_pos (N,B,3), hand_body_quat (N,B,4): hand body frames, order = `Backend.hand_body_names`.
    bad (N,) bool: the world's state is NaN/Inf or exploded (see BAD_*_LIMIT); reset it.
    """

    qpos: Tensor
    qvel: Tensor
    wrist_pos: Tensor
    wrist_quat: Tensor
    wrist_linvel: Tensor
    wrist_angvel: Tensor
    fingertip_pos: Tensor
    object_pos: Tensor
    object_quat: Tensor
    object_linvel: Tensor
    object_angvel: Tensor
    arm_contact_force: Tensor
    table_force: Tensor
    fingertip_dist: Tensor
    hand_body_pos: Tensor
    hand_body_quat: Tensor
    bad: Tensor

    def index(self, ids: Tensor) -> "SimState":
        """The rows `ids` (bool mask or indices) of every field."""
        return SimState(**{f.name: getattr(self, f.name)[ids] for f in fields(self)})

    def clone(self) -> "SimState":
        return SimState(**{f.name: getattr(self, f.name).clone() for f in fields(self)})

    @property
    def num_envs(self) -> int:
        return self.qpos.shape[0]


@runtime_checkable
class Backend(Protocol):
    """N worlds of one model. `ctrl` is the 27-D joint-position target (arm 7 then hand 20, radians)."""

    num_envs: int
    substeps: int
    hand_body_names: list[str]
    device: torch.device

    def reset(self, mask: Tensor, state: SimState | None = None) -> None:
        """Set the worlds where `mask (N,) bool` to `state`'s rows (qpos, qvel; ctrl holds the joint pose).

        `state=None` resets them to the model's default pose. Clears `bad` for those worlds.
        """

    def step(self, ctrl: Tensor) -> None:
        """Apply ctrl (N, 27) and advance `substeps` physics steps in every world."""

    def state(self) -> SimState:
        """The read-out after the last `step`/`reset` (fresh tensors)."""


def make_backend(kind: str, model, num_envs: int, substeps: int = CONTROL_SUBSTEPS, **kwargs) -> Backend:
    """`kind` "cpu" (mujoco.batch) or "warp" (MuJoCo Warp); `model` an `MjSpec` or a prepared `SimModel`."""
    if kind == "cpu":
        from dextag.sim.cpu import CpuBackend

        return CpuBackend(model, num_envs, substeps, **kwargs)
    if kind == "warp":
        from dextag.sim.warp import WarpBackend

        return WarpBackend(model, num_envs, substeps, **kwargs)
    from dextag.errors import DextagError

    raise DextagError(f"sim:backend: expected 'cpu' or 'warp', found {kind!r}")
