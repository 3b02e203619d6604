"""What a real cell observes, as the deploy loop needs it: the depth camera's point cloud and the object's pose.

- `DepthCameraCloud(frames, calibration, cfg, palm_in_world, base_in_world)`: a `PointCloudProvider` over a
  `sensors.depth.DepthFrameSource` (a RealSense pipeline, a recording, a render), the training camera's crop,
  down-sampling and count (`sensors.depth.DepthToCloud`), in the world frame; a `palm` calibration (a wrist
  camera) is placed with the palm pose of the newest joint reading.
- `ObjectPoseSource.get() -> ObjectPose | None` (world pose + stamp, loop clock). `CameraPoseSource(estimates,
  calibration, …)` is the live interface: `estimates()` returns the pose estimator's newest `(ob_in_cam (4,4),
  stamp)` (FoundationPose's output, camera optical frame) or None; it is mapped to the world with the camera's
  extrinsics. `PoseDirectoryPlayer(dir, clock)` is such an `estimates` for a recorded `ob_in_cam` directory
  (`data.importers.foundationpose`), played on the loop clock from the first call; `load_estimator("pkg.mod:fn")`
  calls a user factory that returns one (e.g. a FoundationPose tracker on the camera's colour frames).
- `CellConfig` (the `dextag deploy` flags of a real cell) `.build(...) -> HardwareSensors`.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Literal, Protocol

import numpy as np

from dextag.data.camera_calibration import CameraCalibration, check_rigid, load_camera_calibration
from dextag.data.importers.foundationpose import matrix_to_pose, read_pose_dir
from dextag.deploy.robot import PointCloud
from dextag.errors import DextagError
from dextag.sensors.camera import WristCameraConfig
from dextag.sensors.depth import DepthFrameSource, DepthToCloud, camera_in_world, trained_camera_in_palm
from dextag.sensors.realsense import RealSenseSource  # imports pyrealsense2 (the robot extra) only when started

Estimates = Callable[[], "tuple[np.ndarray, float] | None"]  # () -> (ob_in_cam (4,4) m, stamp s) | None


class DepthCameraCloud:
    def __init__(self, frames: DepthFrameSource, calibration: CameraCalibration, cfg: WristCameraConfig,
                 palm_in_world: Callable[[], np.ndarray] | None = None, base_in_world: np.ndarray | None = None,
                 seed: int = 0):
        self.frames, self.calibration = frames, calibration
        self.palm_in_world, self.base_in_world = palm_in_world, base_in_world
        self.to_cloud = DepthToCloud(cfg, seed)

    def camera_pose(self) -> np.ndarray:
        palm = self.palm_in_world() if (self.calibration.parent == "palm" and self.palm_in_world) else None
        return camera_in_world(self.calibration, self.base_in_world, palm)

    def get(self) -> PointCloud | None:
        frame = self.frames.latest()
        if frame is None:
            return None
        points, _ = self.to_cloud(frame, self.camera_pose())
        return PointCloud(points=points, stamp=frame.stamp)


@dataclass
class ObjectPose:
    pos: np.ndarray  # (3,) m world
    quat: np.ndarray  # (4,) wxyz world
    stamp: float  # s, loop clock


class ObjectPoseSource(Protocol):
    def get(self) -> ObjectPose | None: ...


class CameraPoseSource:
    """Pose-estimator output (camera frame) -> `ObjectPose` in the world."""

    def __init__(self, estimates: Estimates, calibration: CameraCalibration,
                 palm_in_world: Callable[[], np.ndarray] | None = None, base_in_world: np.ndarray | None = None):
        self.estimates, self.calibration = estimates, calibration
        self.palm_in_world, self.base_in_world = palm_in_world, base_in_world

    def get(self) -> ObjectPose | None:
        got = self.estimates()
        if got is None:
            return None
        ob_in_cam, stamp = got
        ob_in_cam = check_rigid(ob_in_cam, "pose estimator", "ob_in_cam")
        palm = self.palm_in_world() if (self.calibration.parent == "palm" and self.palm_in_world) else None
        pos, quat = matrix_to_pose((camera_in_world(self.calibration, self.base_in_world, palm) @ ob_in_cam)[None])
        return ObjectPose(pos[0], quat[0], float(stamp))


class PoseDirectoryPlayer:
    """A recorded `ob_in_cam` directory as a live estimator: the newest pose whose recorded time (relative to
    the first) has passed on the loop clock since the first call; stamps on the loop clock."""

    def __init__(self, directory: Path, clock: Callable[[], float]):
        self.t, self.poses = read_pose_dir(directory)
        self.clock, self.start = clock, None

    def __call__(self) -> tuple[np.ndarray, float] | None:
        now = self.clock()
        if self.start is None:
            self.start = now
        k = int(np.searchsorted(self.t - self.t[0], now - self.start, side="right")) - 1
        return None if k < 0 else (self.poses[k], self.start + float(self.t[k] - self.t[0]))


def load_estimator(spec: str) -> Estimates:
    """`module:factory` -> factory(), an `Estimates` callable (the user's pose estimator)."""
    module_name, _, attr = spec.partition(":")
    try:
        factory = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError) as err:
        raise DextagError(f"deploy --pose-source: expected MODULE:FACTORY of an importable pose estimator, found "
                          f"{spec!r} ({type(err).__name__}: {err})") from None
    estimates = factory()
    if not callable(estimates):
        raise DextagError(f"deploy --pose-source {spec}: expected the factory to return a callable () -> "
                          f"(ob_in_cam, stamp) | None, found {type(estimates).__name__}")
    return estimates


@dataclass
class HardwareSensors:
    cloud: "DepthCameraCloud | None" = None  # the depth camera's cloud (any `PointCloudProvider`); None: dry run only
    pose: ObjectPoseSource | None = None  # the object's pose (estimator); needed by the tip feedback
    describe: str = ""  # what they are, for the log and the printout
    notes: tuple[str, ...] = ()  # worth a user's attention (a wrist camera mounted unlike the trained one)
    close: Callable[[], None] = lambda: None


@dataclass
class CellConfig:
    """A real cell's camera and object-pose estimator (`dextag deploy --robot xarm`; docs/deployment.md)."""

    camera: Literal["none", "realsense"] = "none"  # the depth camera: required for a run that moves the robot
    camera_calibration: Path | None = None  # its extrinsics: parent palm (wrist camera), robot_base or world
    realsense_serial: str | None = None  # which camera (default: the first)
    realsense_recording: Path | None = None  # play a RealSense recording (.bag / .db3) instead of a live camera
    realsense_size: tuple[int, int] = (640, 480)  # depth stream width, height
    realsense_fps: int = 30
    object_poses: Path | None = None  # a recorded FoundationPose ob_in_cam directory, played on the loop clock
    pose_source: str | None = None  # MODULE:FACTORY returning a live estimator () -> (ob_in_cam (4,4), stamp) | None
    pose_calibration: Path | None = None  # the pose camera's extrinsics (default: --camera-calibration)

    def check(self) -> None:
        """One `DextagError` line for a missing or contradictory flag or a bad calibration file."""
        if self.camera != "none" and self.camera_calibration is None:
            raise DextagError(f"deploy --camera {self.camera}: expected --camera-calibration FILE (docs/deployment.md), "
                              "found none")
        if self.object_poses is not None and self.pose_source is not None:
            raise DextagError("deploy: expected one of --object-poses and --pose-source, found both")
        if (self.object_poses or self.pose_source) and not (self.pose_calibration or self.camera_calibration):
            raise DextagError("deploy --object-poses/--pose-source: expected --pose-calibration FILE (the pose "
                              "camera's extrinsics), found none")
        for path in (self.camera_calibration, self.pose_calibration):
            if path is not None:
                load_camera_calibration(path)  # a bad file stops here, before anything starts

    @property
    def has_cloud(self) -> bool:
        return self.camera != "none"

    @property
    def has_pose(self) -> bool:
        return self.object_poses is not None or self.pose_source is not None

    def build(self, cfg: WristCameraConfig, palm_in_world: Callable[[], np.ndarray], base_in_world: np.ndarray,
              clock: Callable[[], float] = time.monotonic) -> HardwareSensors:
        """The providers (calibrations loaded and validated first; the camera started last)."""
        self.check()
        notes, parts = [], []
        cam_cal = None if self.camera_calibration is None else load_camera_calibration(self.camera_calibration)
        pose_cal = (load_camera_calibration(self.pose_calibration) if self.pose_calibration is not None else cam_cal)
        pose = None
        if self.has_pose:
            estimates = (PoseDirectoryPlayer(self.object_poses, clock) if self.object_poses is not None
                         else load_estimator(self.pose_source))
            pose = CameraPoseSource(estimates, pose_cal, palm_in_world, base_in_world)
            parts.append(f"object poses from {self.object_poses or self.pose_source} ({pose_cal.parent} camera)")
        cloud, close = None, (lambda: None)
        if cam_cal is not None:
            if cam_cal.parent == "palm":
                diff = np.linalg.inv(trained_camera_in_palm(cfg)) @ cam_cal.camera_in_parent
                angle = np.degrees(np.arccos(np.clip((np.trace(diff[:3, :3]) - 1) / 2, -1, 1)))
                if np.linalg.norm(diff[:3, 3]) > 0.01 or angle > 5:
                    notes.append(f"the wrist camera sits {1e3 * np.linalg.norm(diff[:3, 3]):.0f} mm / {angle:.0f} deg "
                                 "from the trained mount: the student sees another view than in training")
            source = RealSenseSource(self.realsense_serial, self.realsense_recording, *self.realsense_size,
                                     fps=self.realsense_fps, clock=clock)
            cloud, close = DepthCameraCloud(source, cam_cal, cfg, palm_in_world, base_in_world), source.close
            parts.append(f"RealSense {self.realsense_recording or self.realsense_serial or 'camera'} "
                         f"{source.intrinsics.width}x{source.intrinsics.height} ({cam_cal.parent} mount)")
        return HardwareSensors(cloud, pose, "; ".join(parts) or "none", tuple(notes), close)
