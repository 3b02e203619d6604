"""The simulated full-hand tactile sensor: sample points → penetration → normal force → (24, 32) map.

Paper §Tactile simulation: ~700 sample points on the palm-facing surfaces of the hand; at each point the
normal force is `stiffness · penetration` (2000 N/m) where penetration = max(−sdf, 0) into the object; each
pixel reports the MEAN force of the points assigned to it (pixels without points read 0).

Kernel/adapter split: `TactileSensor.update` is pure batched torch on poses given by the sim backend; it keeps
no history. Culling: a (env, body) pair is evaluated only when the body's bounding sphere (of its sample
points) overlaps the object's bounding sphere; the points of other pairs read 0 N without an SDF query.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import torch
from torch import Tensor

from dextag.constants import TACTILE_COLS, TACTILE_PIXELS, TACTILE_ROWS, TACTILE_STIFFNESS
from dextag.geometry import quat_to_mat
from dextag.tactile.sdf import bounding_sphere, compile_parts, object_sdf


@dataclass
class TactileData:
    """One sensor reading for N envs.

    force: (N, P) N, normal force at each sample point (0 where not touching or culled).
    map:   (N, 24, 32) N, mean force of the points assigned to each pixel (glove orientation).
    """

    force: Tensor
    map: Tensor


class TactileSensor:
    """Batched SDF tactile sensor for one object.

    points: a `dextag.tactile.points.TactilePoints` (fields `body (P,) str`, `pos (P,3)` m body frame,
        `pixel (P,) int` flat 0..767; other fields unused here).
    object_spec: an `ObjectSpec` (uses `.parts`) or a list of `Part`s, object frame.
    body_names: the order of bodies in `update`'s `body_pos/body_quat` (B,). Default: the distinct
        `points.body` in order of first appearance (`self.body_names`). Every point's body must be listed.
    stiffness: N/m.  margin: m, added to the culling spheres' radii.
    """

    def __init__(self, points: Any, object_spec: Any, body_names: Sequence[str] | None = None,
                 stiffness: float = TACTILE_STIFFNESS, margin: float = 0.002,
                 device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32):
        bodies = [str(b) for b in np.asarray(points.body).reshape(-1)]
        pos = np.asarray(points.pos, dtype=np.float64).reshape(-1, 3)
        pixel = np.asarray(points.pixel, dtype=np.int64).reshape(-1)
        if not (len(bodies) == len(pos) == len(pixel)) or len(pos) == 0:
            raise ValueError(f"TactileSensor: body, pos, pixel must have the same non-zero length, found "
                             f"{len(bodies)}, {len(pos)}, {len(pixel)}")
        if pixel.min() < 0 or pixel.max() >= TACTILE_PIXELS:
            raise ValueError(f"TactileSensor: pixel indices must lie in [0, {TACTILE_PIXELS}), found "
                             f"{pixel.min()}..{pixel.max()}")
        if body_names is None:
            body_names = list(dict.fromkeys(bodies))
        self.body_names = [str(b) for b in body_names]
        index = {b: i for i, b in enumerate(self.body_names)}
        unknown = sorted(set(bodies) - set(index))
        if unknown:
            raise ValueError(f"TactileSensor: points on bodies not in body_names: {', '.join(unknown)}")
        body_idx = np.array([index[b] for b in bodies], dtype=np.int64)

        self.device, self.dtype, self.stiffness = torch.device(device), dtype, float(stiffness)
        self.num_points = len(pos)
        self.point_body = torch.as_tensor(body_idx, device=device)
        self.point_pos = torch.as_tensor(pos, dtype=dtype, device=device)
        self.point_pixel = torch.as_tensor(pixel, device=device)
        count = np.bincount(pixel, minlength=TACTILE_PIXELS).astype(np.float64)
        self.pixel_inv_count = torch.as_tensor(np.where(count > 0, 1.0 / np.maximum(count, 1), 0.0), dtype=dtype,
                                               device=device)

        # culling spheres: per body (its points, body frame) and for the object (its parts, object frame)
        B = len(self.body_names)
        centers, radii = np.zeros((B, 3)), np.zeros(B)
        for b in range(B):
            sel = pos[body_idx == b]
            if len(sel):
                centers[b] = sel.mean(axis=0)
                radii[b] = np.linalg.norm(sel - centers[b], axis=1).max()
        self.body_center = torch.as_tensor(centers, dtype=dtype, device=device)
        self.body_radius = torch.as_tensor(radii + margin, dtype=dtype, device=device)
        parts = getattr(object_spec, "parts", object_spec)
        self.parts = compile_parts(parts, device, dtype)
        c, r = bounding_sphere(self.parts)
        self.object_center, self.object_radius = c.to(device, dtype), float(r)

    def relative_frames(self, body_pos: Tensor, body_quat: Tensor, obj_pos: Tensor, obj_quat: Tensor
                        ) -> tuple[Tensor, Tensor]:
        """Body frames in the object frame: rotation (N,B,3,3) and origin (N,B,3) m."""
        r_obj_t = quat_to_mat(obj_quat).transpose(-1, -2)  # (N,3,3) world -> object
        rot = r_obj_t[:, None] @ quat_to_mat(body_quat)  # (N,B,3,3) body -> object
        origin = ((body_pos - obj_pos[:, None]).unsqueeze(-2) @ r_obj_t[:, None].transpose(-1, -2)).squeeze(-2)
        return rot, origin

    def update(self, body_pos: Tensor, body_quat: Tensor, obj_pos: Tensor, obj_quat: Tensor) -> TactileData:
        """body_pos (N,B,3) m world, body_quat (N,B,4) wxyz world, obj_pos (N,3), obj_quat (N,4) -> TactileData."""
        n = body_pos.shape[0]
        if body_pos.shape[1:] != (len(self.body_names), 3):
            raise ValueError(f"TactileSensor.update: expected body_pos (N, {len(self.body_names)}, 3), found "
                             f"{tuple(body_pos.shape)}")
        rot, origin = self.relative_frames(body_pos.to(self.dtype), body_quat.to(self.dtype),
                                           obj_pos.to(self.dtype), obj_quat.to(self.dtype))
        center = origin + (rot @ self.body_center[None, :, :, None]).squeeze(-1)  # (N,B,3) object frame
        active = (center - self.object_center).norm(dim=-1) < self.body_radius + self.object_radius  # (N,B)

        force = torch.zeros(n, self.num_points, dtype=self.dtype, device=self.device)
        env, pt = active[:, self.point_body].nonzero(as_tuple=True)  # (M,) pairs that need an SDF query
        if env.numel():
            b = self.point_body[pt]
            p_obj = origin[env, b] + (rot[env, b] @ self.point_pos[pt, :, None]).squeeze(-1)  # (M,3)
            depth = (-object_sdf(self.parts, p_obj)).clamp_min(0.0)
            force[env, pt] = self.stiffness * depth
        return TactileData(force=force, map=self.pixel_map(force))

    def pixel_map(self, force: Tensor) -> Tensor:
        """(N,P) N -> (N,24,32) N: mean force of each pixel's points."""
        summed = torch.zeros(force.shape[0], TACTILE_PIXELS, dtype=force.dtype, device=force.device)
        summed.index_add_(1, self.point_pixel, force)
        return (summed * self.pixel_inv_count).reshape(-1, TACTILE_ROWS, TACTILE_COLS)
