"""CPU backend on `mujoco.batch`: N worlds stepped on a C thread pool, no Python loop over worlds.

Hot path per control step: one write of ctrl (N,27) into the bound ctrl array, one `Batch.step(nstep=substeps,
stage=mjSTAGE_VEL)` (a persistent batch continues from those stages, so the fresh read-out costs nothing
extra), and zero-copy `torch.from_numpy` views of the bound qpos/qvel/sensordata for `state()`.
Worlds that raise a MuJoCo error keep their previous state and are reported in `SimState.bad`; worlds
that diverge to NaN/huge values stay that way (MuJoCo's auto-reset is disabled) until `reset`.
"""

from __future__ import annotations

import os
from typing import Any, Sequence

import mujoco
import mujoco.batch as mjb
import numpy as np
import torch
from torch import Tensor

from dextag.assets.scene import sync_act
from dextag.constants import CONTROL_SUBSTEPS, N_ACTIONS
from dextag.sim.model import SceneNames, SimModel, prepare_model
from dextag.sim.readout import Readout, to_numpy_mask
from dextag.sim.state import SimState


def _as_sim_model(model: Any, names: SceneNames) -> SimModel:
    return model if isinstance(model, SimModel) else prepare_model(model, names)


class CpuBackend:
    """`Backend` on `mujoco.batch.Batch`. `model`: an `MjSpec` (sensors are added to a copy) or `SimModel`.

    nthread: C threads (0 = all cores). object_parts: the object's `Part`s (or an `ObjectSpec`) for the
    fingertip signed distance; default = the object's colliding primitive geoms.
    """

    def __init__(self, model: Any, num_envs: int, substeps: int = CONTROL_SUBSTEPS, nthread: int = 0,
                 object_parts: Sequence[Any] | None = None, names: SceneNames = SceneNames(),
                 persistent: bool = True, keyframe: int | None = None):
        self.sim = _as_sim_model(model, names)
        m = self.sim.model
        if m.nu != N_ACTIONS:
            raise ValueError(f"CpuBackend: expected {N_ACTIONS} actuators, found {m.nu}")
        self.num_envs, self.substeps = int(num_envs), int(substeps)
        self.device = torch.device("cpu")
        self.nthread = nthread or os.cpu_count() or 1
        self.keyframe = (0 if m.nkey > 0 else -1) if keyframe is None else keyframe
        self.batch = mjb.Batch(m, self.num_envs, nthread=self.nthread, persistent=persistent)
        b = self.batch
        # bind every field we read BEFORE the first call (outputs bound later read zeros until the next call)
        self._qpos, self._qvel, self._ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self._sd = b.bind("sensordata")
        self._act = b.bind("act") if m.na else None  # command-filter states (`assets.scene.sync_act`)
        self.readout = Readout(self.sim, object_parts)
        self.hand_body_names = list(self.sim.hand_body_names)
        self._failed = np.zeros(self.num_envs, dtype=bool)
        self._stage = mujoco.mjtStage.mjSTAGE_VEL
        self.reset(None)

    # --- Backend ---------------------------------------------------------------------------------
    def reset(self, mask: Tensor | np.ndarray | None, state: SimState | None = None) -> None:
        ids = to_numpy_mask(mask, self.num_envs)
        if not ids.any():
            return
        b = self.batch
        if state is None:
            b.reset(ids, keyframe=self.keyframe, stage=mujoco.mjtStage.mjSTAGE_VEL)
        else:
            b.reset(ids, keyframe=self.keyframe, stage=mujoco.mjtStage.mjSTAGE_NONE)
            qpos = _rows(state.qpos, ids)
            self._qpos[ids] = qpos
            self._qvel[ids] = _rows(state.qvel, ids)
            self._ctrl[ids] = qpos[:, self.sim.actuator_qpos]  # the PD targets hold the reset pose
            if self._act is not None:  # and so do their filtered values
                act = self._act[ids]
                sync_act(self.sim.model, self._ctrl[ids], act)
                self._act[ids] = act
            b.forward(ids, stage=mujoco.mjtStage.mjSTAGE_VEL)
        self._failed[ids] = False

    def step(self, ctrl: Tensor) -> None:
        if ctrl.shape != (self.num_envs, N_ACTIONS):
            raise ValueError(f"step: expected ctrl ({self.num_envs}, {N_ACTIONS}), found {tuple(ctrl.shape)}")
        self._ctrl[:] = ctrl.detach().numpy() if isinstance(ctrl, Tensor) else ctrl
        try:
            self.batch.step(nstep=self.substeps, stage=self._stage)
        except mjb.SimulationError as err:  # those worlds kept their previous state; the others ran
            self._failed[np.asarray(err.ids, dtype=np.int64)] = True

    def state(self) -> SimState:
        return self.readout.state(_f32(self._qpos), _f32(self._qvel), _f32(self._sd),
                                  torch.from_numpy(self._failed.copy()))

    # --- helpers -----------------------------------------------------------------------------------
    def poses(self) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Tactile inputs only (hand body pos/quat, object pos/quat), cheaper than `state()`."""
        return self.readout.poses(_f32(self._sd))

    def physics_step(self, ctrl: Tensor | None = None) -> None:
        """Bare physics (benchmark baseline): write ctrl, `substeps` mj_step, no read-out stage."""
        if ctrl is not None:
            self._ctrl[:] = ctrl.detach().numpy() if isinstance(ctrl, Tensor) else ctrl
        self.batch.step(nstep=self.substeps)

    def get_data(self, i: int) -> mujoco.MjData:
        """World i as a full MjData (persistent batches only), e.g. for contacts or rendering."""
        return self.batch.get_data(i)


def _f32(a: np.ndarray) -> Tensor:
    return torch.from_numpy(np.asarray(a, dtype=np.float32))  # a copy: bound outputs are read-only


def _rows(x: Tensor | np.ndarray, ids: np.ndarray) -> np.ndarray:
    a = x.detach().cpu().numpy() if isinstance(x, Tensor) else np.asarray(x)
    return a[ids].astype(np.float64)
