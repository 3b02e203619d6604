"""Wrist depth camera → batched, fixed-size point clouds (the student's visual input).

- The camera rides on the palm body at (`pos`, `xyaxes`) in the palm frame; MuJoCo cameras look
  along their local −z with +y up. Ray casting computes its pose from the palm pose, so it works on
  any scene and backend state (`SimState.wrist_pos/quat`) without editing the model.
- `add_wrist_camera(spec, cfg)`: the documented hook that puts the same camera `cfg.name` into a scene
  `MjSpec` (call it on `assets.scene.build_scene(...)` before compiling), for renders and depth
  rendering.
- Ray casting: one ray per pixel of a `width × height` pinhole grid (`fovy_deg`), cast in every world
  of a `mujoco.batch.Batch` (`cast_batch`) or in one `MjData` (`cast_data`, `mj_multiRay`). Depth rendering (`depth_distances`) gives the same per-pixel distances from
  `mujoco.Renderer`; `dextag bench camera` measures which is faster.
- `to_point_cloud(dist, dirs, origin, cfg, generator)`: pure torch. Depth noise (σ = `noise_std` +
  `noise_rel`·d), pixel dropout (`dropout`), crop (range `near..far`, world z ≥ `crop_min_z`: the table
  plane is cut away, `crop_radius` around the camera), then exactly `n_points` points by sampling
  the kept pixels (with replacement when fewer are kept). A world with no kept pixel gets every
  point at the camera origin and `valid = False`.
Output: `PointCloudBatch(points (N, n_points, 3) m world, valid (N,) bool)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from dextag.assets.wuji_constants import PALM_BODY
from dextag.errors import DextagError
from dextag.geometry import quat_to_mat


@dataclass(frozen=True)
class WristCameraConfig:
    name: str = "wrist_depth"
    body: str = PALM_BODY
    pos: tuple[float, float, float] = (0.06, 0.0, 0.0)  # m, palm frame: 6 cm out on the palmar side, at the wrist
    # camera axes in the palm frame: it looks along −z_cam = (0.342, 0, 0.940), i.e. along the fingers,
    # tilted 20° to the palmar side (a palm-down hand sees the table and the object below its fingers)
    xyaxes: tuple[float, float, float, float, float, float] = (0.0, 1.0, 0.0, 0.940, 0.0, -0.342)
    fovy_deg: float = 70.0
    width: int = 64  # rays (pixels): ~1 cm per pixel at 0.35 m, fine enough to hit a 14 mm pen
    height: int = 48
    near: float = 0.02  # m
    far: float = 0.6  # m
    crop_min_z: float = 0.005  # m, world: drop the table plane (z = 0) and below
    crop_radius: float = 0.5  # m around the camera
    n_points: int = 256
    noise_std: float = 0.001  # m
    noise_rel: float = 0.003  # per m of distance
    dropout: float = 0.05  # probability a pixel returns nothing


@dataclass
class PointCloudBatch:
    points: torch.Tensor  # (N, P, 3) m, world
    valid: torch.Tensor  # (N,) bool: at least one pixel survived the crop


def add_wrist_camera(spec: mujoco.MjSpec, cfg: WristCameraConfig = WristCameraConfig()) -> mujoco.MjsCamera:
    """Add the depth camera to `cfg.body` of a scene spec (in place); returns the camera element."""
    body = spec.body(cfg.body)
    if body is None:
        raise DextagError(f"wrist camera:body: expected a body named {cfg.body!r} in the scene, found none")
    return body.add_camera(name=cfg.name, pos=cfg.pos, xyaxes=cfg.xyaxes, fovy=cfg.fovy_deg)


def pixel_directions(cfg: WristCameraConfig) -> np.ndarray:
    """(H·W, 3) unit ray directions in the camera frame (row-major from the top-left pixel, −z forward)."""
    f = 0.5 * cfg.height / math.tan(math.radians(cfg.fovy_deg) / 2)
    u = (np.arange(cfg.width) + 0.5 - cfg.width / 2) / f
    v = (cfg.height / 2 - np.arange(cfg.height) - 0.5) / f
    uu, vv = np.meshgrid(u, v)
    d = np.stack([uu, vv, -np.ones_like(uu)], axis=-1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def camera_local_mat(cfg: WristCameraConfig) -> np.ndarray:
    """(3,3) camera axes in the body frame (columns x, y, z = x × y), MuJoCo's `xyaxes` semantics."""
    x = np.asarray(cfg.xyaxes[:3], np.float64)
    x /= np.linalg.norm(x)
    y = np.asarray(cfg.xyaxes[3:], np.float64)
    y -= x * np.dot(x, y)
    y /= np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], axis=1)


def camera_pose(body_pos, body_quat, cfg: WristCameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """Camera position (N,3) m and axes (N,3,3) in the world, from the palm pose (N,3), (N,4) wxyz world."""
    body_mat = quat_to_mat(torch.tensor(np.asarray(body_quat, np.float64))).numpy()  # (N,3,3)
    pos = np.asarray(body_pos, np.float64) + body_mat @ np.asarray(cfg.pos, np.float64)
    return pos, body_mat @ camera_local_mat(cfg)


class WristCamera:
    """Ray-cast depth camera riding on the palm: its pose is the palm pose ∘ (cfg.pos, cfg.xyaxes).

    Ray casting needs no camera element in the model; `add_wrist_camera` adds the same camera for
    rendering and for `depth_distances`.
    """

    def __init__(self, model: mujoco.MjModel, cfg: WristCameraConfig = WristCameraConfig()):
        self.model, self.cfg = model, cfg
        self.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, cfg.body)
        if self.body_id < 0:
            raise DextagError(f"wrist camera:body: expected a body named {cfg.body!r} in the model, found none")
        self.cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cfg.name)  # -1: not added (ray casting only)
        self.local_dirs = pixel_directions(cfg)  # (R,3) camera frame

    def rays(self, body_pos, body_quat) -> tuple[np.ndarray, np.ndarray]:
        """Origins (N,3) and world unit directions (N,R,3) for palm poses (N,3), (N,4)."""
        pos, mat = camera_pose(body_pos, body_quat, self.cfg)
        return pos, np.einsum("nij,rj->nri", mat, self.local_dirs)

    def cast_batch(self, batch, body_pos, body_quat, ids=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every world of a `mujoco.batch.Batch` (its current state): dist (N,R) (−1 miss), dirs (N,R,3), origin (N,3)."""
        origin, dirs = self.rays(body_pos, body_quat)
        pnt = np.ascontiguousarray(np.broadcast_to(origin[:, None, :], dirs.shape))
        dist, _ = batch.ray(pnt, np.ascontiguousarray(dirs), ids=ids)
        return np.asarray(dist), dirs, origin

    def cast_data(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One world (kinematics must be current): dist (1,R), dirs (1,R,3), origin (1,3)."""
        origin, dirs = self.rays(data.xpos[self.body_id][None], data.xquat[self.body_id][None])
        n = dirs.shape[1]
        dist = np.zeros(n)
        geomid = np.zeros(n, np.int32)
        mujoco.mj_multiRay(self.model, data, origin[0], dirs[0].ravel(), None, 1, -1, geomid, dist, None, n,
                           self.cfg.far)
        return dist[None], dirs, origin

    def depth_distances(self, renderer: mujoco.Renderer, data: mujoco.MjData) -> np.ndarray:
        """(1,R) distances along each pixel ray from a depth render (renderer: cfg.height × cfg.width);
        needs the camera added by `add_wrist_camera`."""
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera=self.cam_id)
        depth = renderer.render().reshape(-1)  # z-depth along the camera axis, m
        renderer.disable_depth_rendering()
        dist = depth / -self.local_dirs[:, 2]
        return np.where(dist > self.cfg.far, -1.0, dist)[None]


def to_point_cloud(dist, dirs, origin, cfg: WristCameraConfig, generator: torch.Generator | None = None
                   ) -> PointCloudBatch:
    """dist (N,R) m (−1 miss), dirs (N,R,3) world unit, origin (N,3) m world → fixed-size noisy cropped clouds."""
    dist = torch.as_tensor(np.asarray(dist), dtype=torch.float32)
    dirs = torch.as_tensor(np.asarray(dirs), dtype=torch.float32)
    origin = torch.as_tensor(np.asarray(origin), dtype=torch.float32)
    n, r = dist.shape
    hit = dist > 0
    noise = torch.randn(dist.shape, generator=generator) * (cfg.noise_std + cfg.noise_rel * dist.clamp_min(0))
    d = dist + noise * hit
    keep = hit & (torch.rand(dist.shape, generator=generator) >= cfg.dropout) & (d >= cfg.near) & (d <= cfg.far)
    pts = origin[:, None, :] + d[..., None] * dirs
    keep &= (pts[..., 2] >= cfg.crop_min_z) & ((pts - origin[:, None, :]).norm(dim=-1) <= cfg.crop_radius)
    valid = keep.any(dim=1)
    weights = torch.where(valid[:, None], keep.float(), torch.ones_like(d))
    idx = torch.multinomial(weights, cfg.n_points, replacement=True, generator=generator)  # (N,P)
    out = torch.gather(pts, 1, idx[..., None].expand(-1, -1, 3))
    out = torch.where(valid[:, None, None], out, origin[:, None, :].expand_as(out))
    return PointCloudBatch(points=out, valid=valid)
