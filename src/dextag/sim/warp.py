"""GPU backend on MuJoCo Warp (also runs on Warp's CPU device, slowly: tests only).

Same `SimModel` (same sensors, same `sensordata` layout) and the same `Readout` as the CPU backend, so the
`SimState` tensors mean the same thing. Step semantics match `mujoco.batch` with `stage=mjSTAGE_VEL`:
a control step is `step2` (the position/velocity stages were done at the end of the previous call),
`substeps − 1` full `step`s, then the position + velocity stages and their sensors at the new state. The
contact-force sensors (acceleration stage) keep the values of the last substep, as on the CPU backend.
On CUDA the whole control step is captured once as a CUDA graph and replayed.
"""

from __future__ import annotations

import copy
from typing import Any, Sequence

import mujoco
import numpy as np
import torch
from torch import Tensor

from dextag.assets.scene import sync_act
from dextag.constants import CONTROL_SUBSTEPS, N_ACTIONS
from dextag.errors import DextagError
from dextag.sim.model import SceneNames, SimModel, prepare_model
from dextag.sim.readout import Readout, to_numpy_mask
from dextag.sim.state import SimState


def _import_warp():
    try:
        import mujoco_warp as mjw
        import warp as wp
        from mujoco_warp._src import forward as mjw_forward
        from mujoco_warp._src import sensor as mjw_sensor
        from mujoco_warp._src import smooth as mjw_smooth
    except ImportError as err:  # optional dependency (extra "warp")
        raise DextagError(f"sim:warp: expected mujoco-warp to be installed (pip install -e '.[warp]'), found {err}") from None
    return wp, mjw, mjw_forward, mjw_sensor, mjw_smooth


class WarpBackend:
    """`Backend` on `mujoco_warp`. device: a Warp device ("cuda:0", "cpu"); None = CUDA if available.

    nconmax / njmax: contacts / constraint rows per world (the scene has ~5–40 contacts; elliptic cones
    use `condim` rows per contact).
    """

    def __init__(self, model: Any, num_envs: int, substeps: int = CONTROL_SUBSTEPS, device: str | None = None,
                 object_parts: Sequence[Any] | None = None, names: SceneNames = SceneNames(),
                 nconmax: int = 96, njmax: int = 512, use_graph: bool | None = None, keyframe: int | None = None):
        wp, mjw, self._fwd, self._sensor, self._smooth = _import_warp()
        self.wp, self.mjw = wp, mjw
        self.sim = model if isinstance(model, SimModel) else prepare_model(model, names)
        m = self.sim.model
        if m.nu != N_ACTIONS:
            raise ValueError(f"WarpBackend: expected {N_ACTIONS} actuators, found {m.nu}")
        wp.config.quiet = True  # no per-module load lines on stdout (the bench's JSON goes there)
        wp.init()
        if device is None:
            device = "cuda:0" if wp.is_cuda_available() else "cpu"
        self.wp_device = wp.get_device(device)
        self.device = torch.device("cuda", self.wp_device.ordinal) if self.wp_device.is_cuda else torch.device("cpu")
        self.num_envs, self.substeps = int(num_envs), int(substeps)
        self.keyframe = (0 if m.nkey > 0 else -1) if keyframe is None else keyframe
        d0 = mujoco.MjData(m)
        m_warp = copy.copy(m)  # Warp never auto-resets, and rejects the flag that disables it on the CPU
        m_warp.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        with wp.ScopedDevice(self.wp_device):
            self.mw = mjw.put_model(m_warp)
            self.dw = mjw.put_data(m, d0, nworld=self.num_envs, nconmax=nconmax, njmax=njmax)
        dw = self.dw
        self._qpos, self._qvel, self._ctrl = wp.to_torch(dw.qpos), wp.to_torch(dw.qvel), wp.to_torch(dw.ctrl)
        self._sd = wp.to_torch(dw.sensordata)
        self._act = wp.to_torch(dw.act) if m.na else None
        self._model = m
        if self.keyframe >= 0:
            self._home_qpos = torch.tensor(m.key_qpos[self.keyframe], dtype=torch.float32, device=self.device)
            self._home_qvel = torch.tensor(m.key_qvel[self.keyframe], dtype=torch.float32, device=self.device)
            self._home_ctrl = torch.tensor(m.key_ctrl[self.keyframe], dtype=torch.float32, device=self.device)
        else:
            self._home_qpos = torch.tensor(m.qpos0, dtype=torch.float32, device=self.device)
            self._home_qvel = torch.zeros(m.nv, dtype=torch.float32, device=self.device)
            self._home_ctrl = torch.zeros(m.nu, dtype=torch.float32, device=self.device)
        self._act_qpos = torch.as_tensor(self.sim.actuator_qpos, device=self.device)
        self.readout = Readout(self.sim, object_parts, self.device)
        self.hand_body_names = list(self.sim.hand_body_names)
        self._failed = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        self.use_graph = self.wp_device.is_cuda if use_graph is None else bool(use_graph)
        self._graph = None
        if self.use_graph:  # compile (warm-up step), then capture; reset(None) below undoes both steps
            with self._ctx():
                self._control_step()
                with wp.ScopedCapture() as capture:
                    self._control_step()
                self._graph = capture.graph
        self.reset(None)

    def _ctx(self):
        """Warp calls run on torch's current stream on CUDA (so torch writes and warp kernels are ordered)."""
        if self.wp_device.is_cuda:
            return self.wp.ScopedStream(self.wp.stream_from_torch(torch.cuda.current_stream(self.device)))
        return self.wp.ScopedDevice(self.wp_device)

    # --- the control step -------------------------------------------------------------------------
    def _vel_stage(self) -> None:
        """mj_step1 without zeroing sensordata: position + velocity stages and their sensors."""
        m, d = self.mw, self.dw
        self._fwd.fwd_position(m, d, factorize=not self._smooth.skip_qacc_smooth(m, d))
        self._sensor.sensor_pos(m, d)
        self._fwd.fwd_velocity(m, d)
        self._sensor.sensor_vel(m, d)

    def _control_step(self) -> None:
        self.mjw.step2(self.mw, self.dw)
        for _ in range(self.substeps - 1):
            self.mjw.step(self.mw, self.dw)
        self._vel_stage()

    def _launch(self) -> None:
        with self._ctx():
            if self._graph is not None:
                self.wp.capture_launch(self._graph)
            else:
                self._control_step()

    # --- Backend ----------------------------------------------------------------------------------
    def reset(self, mask: Tensor | np.ndarray | None, state: SimState | None = None) -> None:
        ids_np = to_numpy_mask(mask, self.num_envs)
        if not ids_np.any():
            return
        wp, ids = self.wp, torch.as_tensor(ids_np, device=self.device)
        with self._ctx():
            self.mjw.reset_data(self.mw, self.dw, reset=wp.array(ids_np, dtype=bool))
            if state is None:
                qpos, qvel = self._home_qpos.expand(int(ids.sum()), -1), self._home_qvel.expand(int(ids.sum()), -1)
                ctrl = self._home_ctrl.expand(int(ids.sum()), -1)
            else:
                qpos = torch.as_tensor(state.qpos, device=self.device)[ids].float()
                qvel = torch.as_tensor(state.qvel, device=self.device)[ids].float()
                ctrl = qpos[:, self._act_qpos]
            self._qpos[ids] = qpos
            self._qvel[ids] = qvel
            self._ctrl[ids] = ctrl
            if self._act is not None:  # the command filters start at the held targets
                act = self._act[ids]
                sync_act(self._model, ctrl, act)
                self._act[ids] = act
            self._vel_stage()  # recomputes every world; unchanged worlds get identical values
        self._failed[ids] = False

    def step(self, ctrl: Tensor) -> None:
        if ctrl.shape != (self.num_envs, N_ACTIONS):
            raise ValueError(f"step: expected ctrl ({self.num_envs}, {N_ACTIONS}), found {tuple(ctrl.shape)}")
        self._ctrl.copy_(torch.as_tensor(ctrl, device=self.device, dtype=torch.float32))
        self._launch()

    def state(self) -> SimState:
        # clones: the warp buffers are overwritten in place by the next step
        return self.readout.state(self._qpos.clone(), self._qvel.clone(), self._sd.clone(), self._failed.clone())

    def poses(self) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Tactile inputs only (hand body pos/quat, object pos/quat), cheaper than `state()`."""
        return tuple(t.clone() for t in self.readout.poses(self._sd))  # type: ignore[return-value]

    def physics_step(self, ctrl: Tensor | None = None) -> None:
        """The control step alone (benchmark baseline): write ctrl, run the substeps, no read-out."""
        if ctrl is not None:
            self._ctrl.copy_(torch.as_tensor(ctrl, device=self.device, dtype=torch.float32))
        self._launch()

    def synchronize(self) -> None:
        self.wp.synchronize_device(self.wp_device)
