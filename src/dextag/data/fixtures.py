"""Small valid `Demo`s built directly (no recording, no import): test fixtures for every package."""

from __future__ import annotations

import numpy as np

from dextag.constants import DEMO_FPS
from dextag.data.demo import Demo
from dextag.glove.layout import GloveLayout, load_layout

# Fingertip rest positions in the wrist (palm) frame, m, thumb -> little (+y thumb side, +z distal).
REST_FINGERTIPS = np.array([[0.05, 0.06, 0.07], [0.02, 0.03, 0.17], [0.02, 0.008, 0.18],
                            [0.02, -0.014, 0.17], [0.02, -0.034, 0.15]])


def example_demo(demo_id: str = "demo0", T: int = 40, seed: int = 0, fps: float = DEMO_FPS,
                 object: str = "pen", layout: GloveLayout | None = None, tactile: bool = True) -> Demo:
    """A smooth, valid demo: the wrist moves in a line while the object rises; fingertips wobble."""
    rng = np.random.default_rng(seed)
    layout = layout or load_layout()
    t = np.arange(T) / fps
    s = t / max(t[-1], 1e-9)
    wrist_pos = np.stack([0.4 + 0.1 * s, 0.05 * s, 0.2 - 0.05 * s], -1)
    yaw = 0.3 * s
    wrist_quat = np.stack([np.cos(yaw / 2), 0 * s, 0 * s, np.sin(yaw / 2)], -1)
    wobble = 0.005 * np.sin(2 * np.pi * s[:, None, None] + rng.uniform(0, 6, (1, 5, 1)))
    fingertip_pos = REST_FINGERTIPS[None] + wobble
    fingertip_quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 5, 1))
    object_pos = np.stack([0.5 + 0 * s, 0.0 * s, 0.01 + 0.1 * s], -1)
    object_quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    raw = corrected = None
    if tactile:
        lo, hi = layout.value_range
        raw = rng.uniform(lo, 0.2 * hi, (T, *layout.valid.shape)).astype(np.float32)
        raw[:, ~layout.valid] = np.nan
        corrected = np.where(layout.valid, np.maximum(np.nan_to_num(raw) - 0.5, 0), 0).astype(np.float32)
    phase = (np.minimum(4 * s, 3.999)).astype(np.int8) + 1
    return Demo(demo_id=demo_id, object=object, fps=fps, t=t, wrist_pos=wrist_pos, wrist_quat=wrist_quat,
                fingertip_pos=fingertip_pos, fingertip_quat=fingertip_quat, tactile_raw=raw, tactile=corrected,
                object_pos=object_pos, object_quat=object_quat, phase=phase, source="fixture",
                extras={"true_contact": (rng.uniform(size=(T, 5)) > 0.5)})
