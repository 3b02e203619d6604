"""Trajectory Completion: the fraction of a reference's frames tracked before termination (paper §Experiments)."""

from __future__ import annotations

import torch

Tensor = torch.Tensor


def completion(frames_tracked: Tensor, start_frame: Tensor, length: Tensor) -> Tensor:
    """Fraction (N,) in [0, 1] of the frames from `start_frame` to the reference's last frame tracked.

    frames_tracked (N,) int: control steps survived since the episode started (a timeout at the last
    frame has tracked all `length - 1 - start_frame` steps, completion 1). start_frame (N,) int (0 in
    evaluation); length (N,) int frames of the reference. A 1-frame reference counts as complete.
    """
    span = (length - 1 - start_frame).clamp_min(1).to(torch.float32)
    return (frames_tracked.to(torch.float32) / span).clamp(0.0, 1.0)
