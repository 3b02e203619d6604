"""A real depth camera's frames -> the student's point cloud, cropped, down-sampled and counted as in training.

The student learned from the simulated wrist camera (`sensors.camera.WristCameraConfig`: a `width × height`
ray grid over `fovy_deg`, range crop, table crop, `crop_radius`, exactly `n_points`). A real camera has other
intrinsics, so its depth image is *resampled onto the simulated camera's rays*: each training ray (camera frame)
is projected into the real image with the real intrinsics and reads the nearest pixel's depth (z along the
optical axis → distance along the ray; 0 = no return = miss; outside the image = miss). The rays then go
through `camera.to_point_cloud` with the real camera's own noise (the config's noise and dropout set to 0), so
crop, sampling and point count are the training code's, not a copy of it.

Frames: the camera frame is the optical frame (OpenCV: x right, y down, z forward) of RealSense and
FoundationPose; `camera_in_world` (4,4) places it in dextag's world (table) frame, from a calibration file
(`data.camera_calibration`: `world`, `robot_base` or `palm` parent, see `camera_in_world`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from dextag.data.camera_calibration import CameraCalibration
from dextag.errors import DextagError
from dextag.geometry import quat_to_mat
from dextag.sensors.camera import WristCameraConfig, camera_local_mat, pixel_directions, to_point_cloud

# MuJoCo camera axes (x right, y up, looking along -z) -> optical axes (x right, y down, looking along +z)
MUJOCO_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a depth image, pixels (RealSense `rs2_intrinsics`: width, height, ppx, ppy, fx, fy;
    its depth streams have no distortion)."""

    width: int
    height: int
    fx: float
    fy: float
    ppx: float  # principal point, pixels from the left edge of the image
    ppy: float

    @staticmethod
    def from_fovy(width: int, height: int, fovy_deg: float) -> "Intrinsics":
        f = 0.5 * height / np.tan(np.radians(fovy_deg) / 2)
        return Intrinsics(width, height, float(f), float(f), width / 2, height / 2)


@dataclass
class DepthFrame:
    depth: np.ndarray  # (H,W) raw depth units (uint16 z16) along the optical axis; 0 = no return
    depth_scale: float  # m per unit
    intrinsics: Intrinsics
    stamp: float  # s, capture time on the loop's clock


class DepthFrameSource(Protocol):
    """Where depth frames come from: a RealSense pipeline (`sensors.realsense`), a recorded sequence, a render."""

    def latest(self) -> DepthFrame | None:
        """The newest frame (None: none yet)."""
        ...


def check_frame(frame: DepthFrame, where: str = "depth frame") -> None:
    k = frame.intrinsics
    if frame.depth.shape != (k.height, k.width):
        raise DextagError(f"{where}:depth: expected shape ({k.height}, {k.width}) from the intrinsics, found "
                          f"{frame.depth.shape}")
    if not (frame.depth_scale > 0 and k.fx > 0 and k.fy > 0):
        raise DextagError(f"{where}: expected depth_scale, fx, fy > 0, found {frame.depth_scale}, {k.fx}, {k.fy}")


def trained_camera_in_palm(cfg: WristCameraConfig) -> np.ndarray:
    """(4,4) the simulated wrist camera's optical frame in the palm frame: the mount the student trained with."""
    T = np.eye(4)
    T[:3, :3] = camera_local_mat(cfg) @ MUJOCO_TO_OPTICAL
    T[:3, 3] = cfg.pos
    return T


def pose_matrix(pos, quat) -> np.ndarray:
    """(4,4) from (3,) m and (4,) wxyz."""
    T = np.eye(4)
    T[:3, :3] = quat_to_mat(torch.as_tensor(np.asarray(quat, np.float64))).numpy()
    T[:3, 3] = pos
    return T


def camera_in_world(calibration: CameraCalibration, base_in_world: np.ndarray | None = None,
                    palm_in_world: np.ndarray | None = None) -> np.ndarray:
    """(4,4) optical camera frame -> world, from a calibration and (for its parent) the base or palm pose (4,4)."""
    parent = {"world": np.eye(4), "robot_base": base_in_world, "palm": palm_in_world}[calibration.parent]
    if parent is None:
        raise DextagError(f"{calibration.path}:parent: {calibration.parent!r} needs the {calibration.parent} pose, "
                          "found none")
    return parent @ calibration.camera_in_parent


class DepthToCloud:
    """Depth frames -> (n_points, 3) world clouds with the training camera's rays, crop, sampling and count."""

    def __init__(self, cfg: WristCameraConfig, seed: int = 0):
        self.cfg = dataclasses.replace(cfg, noise_std=0.0, noise_rel=0.0, dropout=0.0)  # a real sensor's own noise
        self.rays_optical = pixel_directions(cfg) @ MUJOCO_TO_OPTICAL  # (R,3), +z forward
        self.generator = torch.Generator().manual_seed(seed)

    def ray_distances(self, frame: DepthFrame) -> np.ndarray:
        """(R,) m along each training ray (−1: miss), nearest real pixel."""
        k, d = frame.intrinsics, self.rays_optical
        forward = d[:, 2] > 1e-6
        z = np.where(forward, d[:, 2], 1.0)
        u = np.floor(k.fx * d[:, 0] / z + k.ppx).astype(np.int64)
        v = np.floor(k.fy * d[:, 1] / z + k.ppy).astype(np.int64)
        inside = forward & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
        depth = np.zeros(len(d))
        depth[inside] = frame.depth[v[inside], u[inside]].astype(np.float64) * frame.depth_scale
        return np.where(inside & (depth > 0), depth / z, -1.0)

    def __call__(self, frame: DepthFrame, camera_in_world: np.ndarray) -> tuple[np.ndarray, bool]:
        """World points (n_points, 3) m and whether any pixel survived the crop (else all at the camera)."""
        check_frame(frame)
        dist = self.ray_distances(frame)
        R, origin = camera_in_world[:3, :3], camera_in_world[:3, 3]
        dirs = self.rays_optical @ R.T
        pc = to_point_cloud(dist[None], dirs[None], origin[None], self.cfg, self.generator)
        return pc.points[0].numpy().astype(np.float64), bool(pc.valid[0])
