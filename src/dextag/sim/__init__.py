"""Batched physics: one MJCF, a CPU (`mujoco.batch`) and a GPU (MuJoCo Warp) backend, torch tensors out."""

from dextag.sim.backend import Backend, SimState, make_backend

__all__ = ["Backend", "SimState", "make_backend"]
