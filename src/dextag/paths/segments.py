"""Object-pose trajectories built from pose segments and sampled at a fixed rate.

A rule-based trajectory is a list of `Segment`s: from the previous pose to `pos`/`quat` (world
frame, m, wxyz) over `duration` s, with a timing profile (`"linear"`: constant speed, used while
writing; `"smooth"`: minimum-jerk 10s³−15s⁴+6s⁵, used for transfers, lifts and swings). Orientations
are interpolated by slerp (`dextag.geometry.quat_slerp`); positions linearly, or, for a segment with a
`pivot`, by rotating about that fixed world point (a swing about the grip).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from dextag.geometry import axis_angle_to_quat, quat_apply, quat_conj, quat_mul, quat_normalize, quat_slerp


@dataclass(frozen=True)
class Segment:
    pos: np.ndarray  # (3,) m, world, object-frame origin at the end of the segment
    quat: np.ndarray  # (4,) wxyz, world, at the end of the segment
    duration: float  # s; 0 = jump (only allowed for the first segment)
    phase: str  # one of ObjectTrajectory.PHASES
    profile: str = "smooth"  # "linear" | "smooth"
    pen_down: bool = False  # the marker tip touches the table during this segment
    pivot: np.ndarray | None = None  # (3,) m, world: rotate about this fixed point instead of moving linearly


@dataclass
class ObjectTrajectory:
    """A sampled object trajectory. All arrays have T rows, time-aligned at `fps`."""

    PHASES = ("approach", "pickup", "reorient", "functional", "place", "release")

    t: np.ndarray  # (T,) s from 0
    object_pos: np.ndarray  # (T,3) m, world
    object_quat: np.ndarray  # (T,4) wxyz, world, w >= 0 not enforced (continuous)
    phase: np.ndarray  # (T,) int8 index into PHASES
    pen_down: np.ndarray  # (T,) bool
    fps: float
    kind: str  # "pen_writing" | "hammer_swing"
    params: dict = field(default_factory=dict)  # the resolved config, for provenance

    def __len__(self) -> int:
        return len(self.t)


def _profile(s: np.ndarray, profile: str) -> np.ndarray:
    if profile == "linear":
        return s
    if profile == "smooth":
        return s**3 * (10 - 15 * s + 6 * s**2)
    raise ValueError(f"profile: expected 'linear' or 'smooth', found {profile!r}")


def sample_segments(start_pos, start_quat, segments: list[Segment], fps: float, kind: str,
                    params: dict | None = None) -> ObjectTrajectory:
    """Sample a start pose followed by `segments` at `fps` Hz. Returns T = 1 + Σ round(duration·fps) frames."""
    pos = [np.asarray(start_pos, np.float64)[None]]
    quat = [np.asarray(start_quat, np.float64)[None]]
    phase = [np.array([ObjectTrajectory.PHASES.index(segments[0].phase)], np.int8)]
    down = [np.array([segments[0].pen_down])]
    p0, q0 = pos[0][0], quat[0][0]
    for seg in segments:
        n = int(round(seg.duration * fps))
        if n == 0:
            continue
        s = _profile(np.arange(1, n + 1) / n, seg.profile)
        p1 = np.asarray(seg.pos, np.float64)
        q1 = np.asarray(seg.quat, np.float64)
        if np.dot(q0, q1) < 0:  # shortest arc; keeps the quaternion sequence continuous
            q1 = -q1
        qa = torch.as_tensor(np.broadcast_to(q0, (n, 4)).copy())
        qb = torch.as_tensor(np.broadcast_to(q1, (n, 4)).copy())
        qs = quat_slerp(qa, qb, torch.as_tensor(s))
        quat.append(qs.numpy())
        if seg.pivot is None:
            pos.append(p0 + s[:, None] * (p1 - p0))
        else:
            delta = quat_mul(qs, quat_conj(qa))  # rotation since the segment start
            arm = torch.as_tensor(np.broadcast_to(p0 - seg.pivot, (n, 3)).copy())
            pos.append(seg.pivot + quat_apply(delta, arm).numpy())
        phase.append(np.full(n, ObjectTrajectory.PHASES.index(seg.phase), np.int8))
        down.append(np.full(n, seg.pen_down))
        p0, q0 = p1, q1
    total = sum(len(p) for p in pos)
    pen_down = np.concatenate(down)
    # the frame where a pen-down segment starts already has the tip on the table
    pen_down[:-1] |= pen_down[1:] & ~pen_down[:-1]
    return ObjectTrajectory(t=np.arange(total) / fps, object_pos=np.concatenate(pos),
                            object_quat=np.concatenate(quat), phase=np.concatenate(phase),
                            pen_down=pen_down, fps=float(fps), kind=kind, params=dict(params or {}))


def quat_from_to(a, b) -> np.ndarray:
    """wxyz quaternion of the shortest rotation taking unit vector `a` (3,) onto unit vector `b` (3,)."""
    a = np.asarray(a, np.float64) / np.linalg.norm(a)
    b = np.asarray(b, np.float64) / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.array([1.0, 0, 0, 0])
        perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])  # 180°: any perpendicular axis
        return np.concatenate([[0.0], perp / np.linalg.norm(perp)])
    return axis_angle_quat(axis / s * np.arctan2(s, c))


def axis_angle_quat(axis_angle) -> np.ndarray:
    """numpy wrapper of `dextag.geometry.axis_angle_to_quat`: (3,) rad → (4,) wxyz."""
    return quat_normalize(axis_angle_to_quat(torch.as_tensor(np.asarray(axis_angle, np.float64)))).numpy()


def quat_mul_np(a, b) -> np.ndarray:
    """numpy wrapper of `dextag.geometry.quat_mul` (apply b, then a)."""
    return quat_mul(torch.as_tensor(np.asarray(a, np.float64)), torch.as_tensor(np.asarray(b, np.float64))).numpy()


def point_world(pos, quat, local) -> np.ndarray:
    """(…,3) m, world: an object-frame point `local` (3,) (a pen's tip) for object poses pos (…,3), quat (…,4) wxyz."""
    pos = np.asarray(pos, np.float64)
    return pos + rotate_np(quat, np.broadcast_to(np.asarray(local, np.float64), pos.shape))


def rotate_np(q, v) -> np.ndarray:
    """numpy wrapper of `dextag.geometry.quat_apply`: rotate (...,3) by (...,4) wxyz."""
    q = torch.tensor(np.asarray(q, np.float64))
    v = torch.tensor(np.asarray(v, np.float64))
    q = q.expand(v.shape[:-1] + (4,)) if q.dim() < v.dim() else q
    return quat_apply(q, v).numpy()
