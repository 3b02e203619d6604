"""Per-demo summary numbers for `dextag data inspect`: duration, fps, contact fraction, missing data."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dextag.data.demo import Demo
from dextag.glove.layout import GloveLayout


@dataclass(frozen=True)
class DemoSummary:
    demo_id: str
    object: str
    source: str
    frames: int
    duration: float  # s
    fps: float  # Hz
    contact_fraction: tuple[float, ...] | None  # (5,) frames with max_{p in P_i} tactile > threshold; None: no tactile
    filled_fraction: float  # frames where any stream was interpolated across a dropout
    reference: bool  # hand_qpos and arm_qpos present


def contact_gates(tactile: np.ndarray, layout: GloveLayout, threshold: float = 0.0) -> np.ndarray:
    """Paper's gate g_i = 1[max_{p in P_i} t_p > threshold] for maps (T,24,32) -> (T,5) bool."""
    flat = tactile.reshape(len(tactile), -1)
    return np.stack([flat[:, pix].max(axis=1) > threshold for pix in layout.fingertip_pixels], axis=1)


def summarize(demo: Demo, layout: GloveLayout, threshold: float = 0.0) -> DemoSummary:
    contact = None
    if demo.tactile is not None:
        contact = tuple(float(x) for x in contact_gates(demo.tactile, layout, threshold).mean(axis=0))
    flags = [v.reshape(len(demo.t), -1).any(axis=1) for k, v in demo.extras.items()
             if k.startswith("filled_") and v.shape[:1] == (len(demo.t),)]
    filled = float(np.logical_or.reduce(flags).mean()) if flags else 0.0
    return DemoSummary(demo.demo_id, demo.object, demo.source, demo.num_frames, demo.duration, demo.fps,
                       contact, filled, demo.is_reference)
