"""`SimState`: the state read-out of N worlds, the one type every backend returns (`sim.backend.Backend.state`).

All tensors are torch, batched `(N, …)`, SI units, world frame, quaternions wxyz, float32 (qpos/qvel too).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from torch import Tensor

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
