"""Hammer swings: lift the hammer off the table, swing it `n_swings` times, put it back.

The hammer rests in its object-frame orientation yawed by `start_yaw` with its origin `rest_height`
above the table. A swing rotates the object about a horizontal world axis (perpendicular to the
handle's horizontal direction) through the grip point `grip_offset` (object frame, m): raise by
`raise_deg`, strike down to `-strike_deg`, return to level.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from dextag.constants import DEMO_FPS
from dextag.errors import DextagError
from dextag.paths.segments import ObjectTrajectory, Segment, axis_angle_quat, quat_mul_np, rotate_np, sample_segments


@dataclass(frozen=True)
class HammerGeometry:
    handle_axis: tuple[float, float, float] = (1.0, 0.0, 0.0)  # object frame, from head towards handle end
    grip_offset: tuple[float, float, float] = (0.08, 0.0, 0.0)  # m, object frame, where the hand holds
    rest_height: float = 0.015  # m, origin height when lying


@dataclass(frozen=True)
class HammerSwingConfig:
    start_xy: tuple[float, float] = (0.0, 0.0)  # m, world (the scene's default object placement)
    start_yaw: float = 0.0  # rad
    lift_height: float = 0.15  # m, origin rise before swinging
    n_swings: int = 3
    raise_deg: float = 35.0
    strike_deg: float = 15.0
    swing_time: float = 1.2  # s per full swing (raise, strike, level)
    hold_time: float = 1.0  # s
    transfer_time: float = 1.5  # s
    fps: float = DEMO_FPS

    def __post_init__(self):
        if self.n_swings < 1:
            raise DextagError(f"traj:hammer:n_swings: expected >= 1, found {self.n_swings}")
        for name in ("swing_time", "transfer_time", "fps"):
            if getattr(self, name) <= 0:
                raise DextagError(f"traj:hammer:{name}: expected a positive number, found {getattr(self, name)}")


def _pivot_pose(pos, quat, pivot_world, axis_world, angle):
    """Rotate the pose (pos, quat) by `angle` rad about the world line through pivot_world along axis_world."""
    r = axis_angle_quat(np.asarray(axis_world) * angle)
    return pivot_world + rotate_np(r, pos - pivot_world), quat_mul_np(r, quat)


def plan_hammer_swings(cfg: HammerSwingConfig, geom: HammerGeometry = HammerGeometry()) -> ObjectTrajectory:
    q_rest = axis_angle_quat([0.0, 0.0, cfg.start_yaw])
    rest_pos = np.array([*cfg.start_xy, geom.rest_height])
    lifted = rest_pos + [0.0, 0.0, cfg.lift_height]
    handle_dir = rotate_np(q_rest, np.asarray(geom.handle_axis, np.float64))
    handle_dir[2] = 0.0
    swing_axis = np.cross([0.0, 0.0, 1.0], handle_dir / np.linalg.norm(handle_dir))  # + raises the head
    pivot = lifted + rotate_np(q_rest, np.asarray(geom.grip_offset, np.float64))
    segs = [Segment(rest_pos, q_rest, cfg.hold_time, "approach"),
            Segment(lifted, q_rest, cfg.transfer_time, "pickup")]
    for _ in range(cfg.n_swings):
        for angle_deg, frac in ((cfg.raise_deg, 0.45), (-cfg.strike_deg, 0.25), (0.0, 0.30)):
            p, q = _pivot_pose(lifted, q_rest, pivot, swing_axis, np.radians(angle_deg))
            segs.append(Segment(p, q, cfg.swing_time * frac, "functional", pivot=pivot))
    segs += [Segment(rest_pos, q_rest, cfg.transfer_time, "place"), Segment(rest_pos, q_rest, cfg.hold_time, "release")]
    params = {"config": asdict(cfg), "geometry": asdict(geom)}
    return sample_segments(rest_pos, q_rest, segs, cfg.fps, "hammer_swing", params)
