"""Depth frames rendered from the simulation as a real camera delivers them: for testing the real-camera path.

`render_depth(model, data, intrinsics, camera_in_world, depth_scale)` ray-casts every pixel of a pinhole
image with the given (real-camera) intrinsics from an optical camera pose (OpenCV axes, `sensors.depth`) and
returns a `DepthFrame` of uint16 z-depth in `depth_scale` units (0: no return), like a RealSense z16 stream.
Ray casting needs no GL context, so it runs wherever the tests run. `SimDepthSource` renders the camera on a
`mujoco.MjData` whose kinematics the caller keeps current (a `DepthFrameSource`).
"""

from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np

from dextag.sensors.depth import DepthFrame, Intrinsics

MAX_RANGE = 10.0  # m: a return further than this is none (the z16 range at 0.1 mm units is 6.5 m anyway)


def render_depth(model: mujoco.MjModel, data: mujoco.MjData, intrinsics: Intrinsics, camera_in_world: np.ndarray,
                 depth_scale: float = 1e-4, stamp: float = 0.0) -> DepthFrame:
    k = intrinsics
    u, v = np.meshgrid(np.arange(k.width) + 0.5, np.arange(k.height) + 0.5)
    rays = np.stack([(u - k.ppx) / k.fx, (v - k.ppy) / k.fy, np.ones_like(u)], -1).reshape(-1, 3)  # z = 1
    R, origin = camera_in_world[:3, :3], np.ascontiguousarray(camera_in_world[:3, 3], np.float64)
    unit = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    dirs = np.ascontiguousarray(unit @ R.T)
    n = len(dirs)
    dist, geomid = np.zeros(n), np.zeros(n, np.int32)
    mujoco.mj_multiRay(model, data, origin, dirs.ravel(), None, 1, -1, geomid, dist, None, n, MAX_RANGE)
    z = np.where(dist > 0, dist * unit[:, 2], 0.0)  # distance along the ray -> depth along the optical axis
    raw = np.clip(np.round(z / depth_scale), 0, np.iinfo(np.uint16).max).astype(np.uint16)
    return DepthFrame(raw.reshape(k.height, k.width), depth_scale, k, stamp)


class SimDepthSource:
    """`DepthFrameSource` on a simulation: `camera_in_world()` gives the optical pose (4,4) at render time."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, intrinsics: Intrinsics,
                 camera_in_world: Callable[[], np.ndarray], clock: Callable[[], float], depth_scale: float = 1e-4):
        self.model, self.data, self.intrinsics = model, data, intrinsics
        self.camera_in_world, self.clock, self.depth_scale = camera_in_world, clock, depth_scale

    def latest(self) -> DepthFrame:
        return render_depth(self.model, self.data, self.intrinsics, self.camera_in_world(), self.depth_scale,
                            self.clock())
