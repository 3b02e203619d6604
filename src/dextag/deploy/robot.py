"""The robot interface the deploy loop drives, and the point-cloud provider interface.

Joint order everywhere: `JOINT_NAMES` = xArm7 `joint1..7` then the 20 WUJI hand joints (MJCF order),
the same 27 as the env's actions. Positions rad, velocities rad/s, times s (monotonic clock).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from dextag.assets.wuji_constants import HAND_JOINTS
from dextag.assets.xarm7_constants import ARM_JOINTS

JOINT_NAMES: tuple[str, ...] = tuple(ARM_JOINTS) + tuple(HAND_JOINTS)
N_JOINTS = len(JOINT_NAMES)  # 27


@dataclass
class RobotState:
    qpos: np.ndarray  # (27,) rad, JOINT_NAMES order
    qvel: np.ndarray  # (27,) rad/s
    stamp: float  # s, time of the measurement (robot's clock = the loop's clock)
    wrist_pos: np.ndarray | None = None  # (3,) m, world: palm frame origin, when the robot knows it (sim)
    wrist_quat: np.ndarray | None = None  # (4,) wxyz, world


@dataclass
class PointCloud:
    points: np.ndarray  # (P,3) m, world frame, fixed count P
    stamp: float  # s


class SensorLost(RuntimeError):
    """A reading is missing, stale or not finite: the loop stops and holds."""


@runtime_checkable
class Robot(Protocol):
    """What the control loop needs from an arm + hand. `send` takes a full, already-clamped (27,) target."""

    joint_names: tuple[str, ...]

    def connect(self) -> None: ...

    def read(self) -> RobotState: ...

    def send(self, q_target: np.ndarray) -> None: ...

    def hold(self) -> None:
        """Stop moving: keep the current measured position. Must be safe to call at any time, repeatedly."""
        ...

    def close(self) -> None: ...


@runtime_checkable
class PointCloudProvider(Protocol):
    def get(self) -> PointCloud | None:
        """The newest cloud, or None when none is available (the loop treats a long gap as sensor loss)."""
        ...


def check_state(state: RobotState, now: float, max_age: float) -> None:
    """Raise `SensorLost` for a reading that is malformed, not finite, or older than `max_age` s."""
    for name in ("qpos", "qvel"):
        v = np.asarray(getattr(state, name))
        if v.shape != (N_JOINTS,):
            raise SensorLost(f"joint reading {name}: expected shape ({N_JOINTS},), found {v.shape}")
        if not np.isfinite(v).all():
            raise SensorLost(f"joint reading {name}: not finite")
    if now - state.stamp > max_age:
        raise SensorLost(f"joint reading is {now - state.stamp:.3f} s old (limit {max_age:.3f} s)")


def check_cloud(cloud: PointCloud | None, now: float, max_age: float) -> None:
    if cloud is None:
        raise SensorLost("point cloud: none received")
    if not np.isfinite(cloud.points).all():
        raise SensorLost("point cloud: not finite")
    if now - cloud.stamp > max_age:
        raise SensorLost(f"point cloud is {now - cloud.stamp:.3f} s old (limit {max_age:.3f} s)")
