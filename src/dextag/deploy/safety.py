"""Command safety: joint-limit and velocity clamps (pure), applied to every target before it is sent.

`clamp_command(target, last, limits, dt)`: first clip to [lower + margin, upper − margin], then limit
the step from the last sent command to ±max_velocity·dt. A non-finite target is an error, never
sent (`UnsafeCommand`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dextag.assets import wuji_constants as wc
from dextag.assets import xarm7_constants as xc
from dextag.deploy.robot import JOINT_NAMES


class UnsafeCommand(RuntimeError):
    pass


@dataclass(frozen=True)
class SafetyLimits:
    lower: np.ndarray  # (27,) rad
    upper: np.ndarray  # (27,) rad
    max_velocity: np.ndarray  # (27,) rad/s
    margin: float = 0.0  # rad kept clear of each limit

    @staticmethod
    def default(velocity_scale: float = 0.5, margin: float = 0.01) -> "SafetyLimits":
        """Joint ranges and velocity limits of the robot constants; velocities scaled by `velocity_scale`."""
        rng = {**xc.JOINT_RANGE, **wc.JOINT_RANGE}
        vel = {**xc.JOINT_VELOCITY_LIMIT, **wc.JOINT_VELOCITY_LIMIT}
        return SafetyLimits(lower=np.array([rng[j][0] for j in JOINT_NAMES]),
                            upper=np.array([rng[j][1] for j in JOINT_NAMES]),
                            max_velocity=velocity_scale * np.array([vel[j] for j in JOINT_NAMES]), margin=margin)


def clamp_command(target: np.ndarray, last: np.ndarray, limits: SafetyLimits, dt: float) -> np.ndarray:
    """(27,) rad → (27,) rad within the joint limits and at most max_velocity·dt away from `last`."""
    target = np.asarray(target, np.float64)
    if target.shape != limits.lower.shape or not np.isfinite(target).all():
        raise UnsafeCommand(f"command: expected {limits.lower.shape} finite values, found shape {target.shape}"
                            f"{'' if np.isfinite(target).all() else ' with non-finite entries'}")
    q = np.clip(target, limits.lower + limits.margin, limits.upper - limits.margin)
    step = limits.max_velocity * dt
    return np.clip(q, last - step, last + step)
