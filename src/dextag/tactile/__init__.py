"""Simulated full-hand tactile sensing and the tactile rewards.

Public API (issue 5, pure batched torch): `normalize_map, blur_map, similarity_reward, fingertip_gates,
proximity_reward, geometric_gates`. The sensor itself is `dextag.tactile.sensor.TactileSensor`; the signed
distance query is `dextag.tactile.sdf.object_sdf`; the sample points come from `dextag.tactile.points`.
"""

from dextag.tactile.maps import (
    blur_map,
    fingertip_gates,
    geometric_gates,
    normalize_map,
    proximity_reward,
    similarity_error,
    similarity_reward,
)

__all__ = [
    "normalize_map",
    "blur_map",
    "similarity_error",
    "similarity_reward",
    "fingertip_gates",
    "proximity_reward",
    "geometric_gates",
]
