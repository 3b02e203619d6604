"""Batched physics: one MJCF, a CPU (`mujoco.batch`) and a GPU (MuJoCo Warp) backend, torch tensors out."""

from dextag.sim.backend import Backend, make_backend
from dextag.sim.state import SimState

__all__ = ["Backend", "SimState", "make_backend"]
