"""What a tracking env is built on: the object's scene on a sim backend, the tactile sensor, the glove's
fingertip pixel sets, the object's functional point and the arm's base axis (the augmentation pivot)."""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from dextag.assets.objects import get_object
from dextag.assets.scene import SceneConfig, build_scene
from dextag.constants import TACTILE_PIXELS
from dextag.envs.config import TrackingEnvConfig
from dextag.errors import DextagError
from dextag.glove.layout import load_layout
from dextag.sim.backend import make_backend
from dextag.sim.model import prepare_model
from dextag.tactile.points import tactile_points
from dextag.tactile.sensor import TactileSensor

Tensor = torch.Tensor


def build_backend(cfg: TrackingEnvConfig):
    """The scene of `cfg.object` on the configured backend (a `dextag.sim.Backend`) and the object spec."""
    obj = get_object(cfg.object)
    sim_model = prepare_model(build_scene(obj, SceneConfig(timestep=cfg.sim_dt)))
    extra = {"device": cfg.device} if cfg.backend == "warp" else {}  # the CPU backend is CPU-only
    backend = make_backend(cfg.backend, sim_model, cfg.num_envs, cfg.substeps, object_parts=obj.parts, **extra)
    return backend, sim_model, obj


def functional_point(obj) -> np.ndarray:
    """(3,) m, object frame: the point a tool does its job with (`ObjectSpec.functional_point`)."""
    if obj.functional_point is None:
        raise DextagError(f"rewards:tool_point: expected an object with a functional point (e.g. the pen's tip), "
                          f"found {obj.name!r} without one")
    return np.asarray(obj.functional_point, np.float64)


def fingertip_pixel_matrix(device) -> Tensor:
    """(5, 768) 0/1: row i selects the glove's fingertip pixel set P_i (thumb -> little)."""
    m = torch.zeros(5, TACTILE_PIXELS, device=device)
    for i, pix in enumerate(load_layout().fingertip_pixels):
        m[i, torch.as_tensor(np.array(pix), dtype=torch.long, device=device)] = 1.0
    return m


def build_tactile_sensor(obj, hand_body_names, device) -> TactileSensor:
    """The SDF tactile sensor on the packaged sample points (`dextag.tactile.points`)."""
    return TactileSensor(tactile_points(), obj, body_names=hand_body_names, device=device)


def joint1_pivot(model) -> Tensor:
    """World position of the arm's base yaw axis (joint1 anchor) from the compiled model."""
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "joint1")
    axis = d.xaxis[jid]
    if abs(abs(axis[2]) - 1.0) > 1e-6:
        raise DextagError(f"scene:joint1: expected a vertical base axis for the SE(2) augmentation, found {axis}")
    return torch.as_tensor(d.xanchor[jid].copy(), dtype=torch.float32)
