"""The `Backend` protocol (one MJCF, CPU or Warp, the same tensors out, `sim.state.SimState`) and `make_backend`.

All tensors are torch, batched `(N, …)`, SI units, world frame, quaternions wxyz, float32 (qpos/qvel too).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch
from torch import Tensor

from dextag.constants import CONTROL_SUBSTEPS
from dextag.errors import DextagError
from dextag.sim.cpu import CpuBackend
from dextag.sim.state import SimState
from dextag.sim.warp import WarpBackend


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
        return CpuBackend(model, num_envs, substeps, **kwargs)
    if kind == "warp":
        return WarpBackend(model, num_envs, substeps, **kwargs)
    raise DextagError(f"sim:backend: expected 'cpu' or 'warp', found {kind!r}")
