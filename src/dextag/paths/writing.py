"""Pen writing as tip paths: text -> strokes on the table (`text_tip_path`) -> timed pose segments (`writing_segments`).

`PenWritingConfig` holds the whole writing task (`dextag traj pen`, `traj.pen.plan_pen_writing`); the strokes and
their timing use `text`, `origin`, `letter_height`, `yaw`, `write_speed`, `travel_speed`, `lift_height` (the
synthetic pen demos, `synth.script`, write words with them too).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dextag.constants import DEMO_FPS
from dextag.errors import DextagError
from dextag.paths.font import layout_text
from dextag.paths.segments import Segment


@dataclass(frozen=True)
class PenWritingConfig:
    text: str = "HELLO"
    origin: tuple[float, float] = (-0.08, 0.06)  # m, world xy of the first letter's baseline start
    letter_height: float = 0.04  # m, cap height
    yaw: float = 0.0  # rad, direction of the baseline (0 = world +x)
    tilt_deg: float = 15.0  # pen tilt from vertical while writing, leaning back against the writing direction
    write_speed: float = 0.03  # m/s along a stroke
    travel_speed: float = 0.06  # m/s between strokes (pen up)
    lift_height: float = 0.015  # m, tip height between strokes
    write_height: float = 0.0  # m: the strokes this far above the table (0: on it; > 0 writes in the air)
    start_xy: tuple[float, float] = (0.0, 0.0)  # m, world xy where the pen lies at the start and end (scene default)
    start_yaw: float = 0.0  # rad, direction of pen_axis while lying (world z rotation from +x)
    pickup_height: float = 0.10  # m, tip height after the pickup lift
    hold_time: float = 1.0  # s at rest before pickup and after placing
    transfer_time: float = 1.5  # s, shortest pickup / reorientation / place transfer
    transfer_speed: float = 0.1  # m/s mean speed of a transfer (longer transfers take longer)
    fps: float = DEMO_FPS

    def __post_init__(self):
        for name in ("letter_height", "write_speed", "travel_speed", "fps", "transfer_time", "transfer_speed"):
            if getattr(self, name) <= 0:
                raise DextagError(f"traj:pen:{name}: expected a positive number, found {getattr(self, name)}")
        if not 0 <= self.tilt_deg < 60:
            raise DextagError(f"traj:pen:tilt_deg: expected 0 <= tilt < 60 degrees, found {self.tilt_deg}")


def text_tip_path(cfg: PenWritingConfig) -> list[np.ndarray]:
    """The strokes of `cfg.text` on the table: list of (S, 3) tip positions, m, world, z = 0."""
    strokes, _ = layout_text(cfg.text)
    c, s = np.cos(cfg.yaw), np.sin(cfg.yaw)
    rot = np.array([[c, -s], [s, c]])
    out = []
    for st in strokes:
        xy = (st * cfg.letter_height) @ rot.T + np.asarray(cfg.origin)
        out.append(np.column_stack([xy, np.zeros(len(xy))]))
    return out


def writing_segments(strokes: list[np.ndarray], cfg: PenWritingConfig, pose, quat: np.ndarray) -> list[Segment]:
    """The `functional` segments that write `strokes` (list of (S,3) tip paths on the table), starting with the
    tip `cfg.lift_height` above the first stroke: down, along each stroke at `write_speed` (pen down), up, and
    over to the next stroke at `travel_speed`. `pose(tip (3,))` -> the object position for that tip position
    (the identity for a tip-only path); `quat` the fixed writing orientation."""
    up = np.array([0.0, 0.0, cfg.lift_height])
    t_lift = cfg.lift_height / (cfg.travel_speed / 2)
    segs: list[Segment] = []
    prev = strokes[0][0] + up
    for k, stroke in enumerate(strokes):
        start = stroke[0] + up
        if k > 0:
            dist = np.linalg.norm(start - prev)
            segs.append(Segment(pose(start), quat, max(dist / cfg.travel_speed, 0.2), "functional"))
        segs.append(Segment(pose(stroke[0]), quat, t_lift, "functional"))
        for a, b in zip(stroke[:-1], stroke[1:]):
            segs.append(Segment(pose(b), quat, np.linalg.norm(b - a) / cfg.write_speed, "functional", "linear",
                                pen_down=True))
        segs.append(Segment(pose(stroke[-1] + up), quat, t_lift, "functional"))
        prev = stroke[-1] + up
    return segs
