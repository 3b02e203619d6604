"""The simulated full-hand tactile sensor: sample points → penetration → normal force → (24, 32) map.

Paper §Tactile simulation: ~700 sample points on the palm-facing surfaces of the hand; at each point the
normal force is `stiffness · penetration` (2000 N/m) where penetration = max(−sdf, 0) into the object; each
pixel reports the MEAN force of the points assigned to it (pixels without points read 0).

Kernel/adapter split: `TactileSensor.update` is pure batched torch on poses given by the sim backend; it keeps
no history. Culling: each body's points are split into patches of <= 32 nearby points; an (env, patch) pair
is evaluated point by point only when the body's bounding sphere meets the object's and the object's SDF at
the patch centre is below the patch's radius (+ margin); the SDF is 1-Lipschitz, so the other pairs cannot
touch and read 0 N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import torch
from torch import Tensor

from dextag.constants import TACTILE_COLS, TACTILE_PIXELS, TACTILE_ROWS, TACTILE_STIFFNESS
from dextag.geometry import quat_apply, quat_conj, quat_mul, quat_to_mat
from dextag.tactile.sdf import bounding_sphere, compile_parts, object_sdf, penetration_in_frames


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
    stiffness: N/m.  margin: m, added to the culling spheres' radii.  patch_size: points per culling patch.
    """

    def __init__(self, points: Any, object_spec: Any, body_names: Sequence[str] | None = None,
                 stiffness: float = TACTILE_STIFFNESS, margin: float = 0.002, patch_size: int = 32,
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

        # culling tables: patches of <= patch_size nearby points of one body, each with a bounding sphere,
        # and one bounding sphere per body (body frames)
        patches = _make_patches(pos, body_idx, patch_size)
        c_max = max(len(ix) for ix in patches)
        index = np.full((len(patches), c_max), self.num_points, dtype=np.int64)  # padding -> dummy slot P
        for k, ix in enumerate(patches):
            index[k, : len(ix)] = ix
        centers, radii = _bounding_spheres(pos, patches)
        padded_pos = np.concatenate([pos, np.zeros((1, 3))])[index]
        padded_pos[index == self.num_points] = 0.0
        t = dict(dtype=dtype, device=device)
        self.patch_points = torch.as_tensor(padded_pos, **t)  # (Q,C,3) body frame (padding at 0, force masked)
        self.patch_index = torch.as_tensor(index, device=device)  # (Q,C) flat point index, P = padding
        self.patch_body = torch.as_tensor(body_idx[[ix[0] for ix in patches]], device=device)  # (Q,)
        self.patch_center = torch.as_tensor(centers, **t)  # (Q,3) body frame
        self.patch_radius = torch.as_tensor(radii + margin, **t)  # (Q,) m
        pixel_of_index = torch.cat([self.point_pixel, torch.zeros(1, dtype=torch.long, device=device)])
        self.patch_pixel = pixel_of_index[self.patch_index]  # (Q,C) pixel of each slot (padding -> 0)
        self.patch_valid = (self.patch_index < self.num_points).to(dtype)  # (Q,C) 1 = real point
        groups = [np.flatnonzero(body_idx == b) for b in range(len(self.body_names))]
        b_center, b_radius = _bounding_spheres(pos, groups)
        self.body_center = torch.as_tensor(b_center, **t)  # (B,3) body frame
        self.body_radius = torch.as_tensor(b_radius + margin, **t)  # (B,) m
        parts = getattr(object_spec, "parts", object_spec)
        self.parts = compile_parts(parts, device, dtype)
        c, r = bounding_sphere(self.parts)
        self.object_center, self.object_radius = c.to(device, dtype), float(r)

    def update(self, body_pos: Tensor, body_quat: Tensor, obj_pos: Tensor, obj_quat: Tensor) -> TactileData:
        """body_pos (N,B,3) m world, body_quat (N,B,4) wxyz world, obj_pos (N,3), obj_quat (N,4) -> TactileData."""
        n = body_pos.shape[0]
        if body_pos.shape[1:] != (len(self.body_names), 3):
            raise ValueError(f"TactileSensor.update: expected body_pos (N, {len(self.body_names)}, 3), found "
                             f"{tuple(body_pos.shape)}")
        dt = self.dtype
        body_pos, body_quat = body_pos.to(dt), body_quat.to(dt)
        obj_pos, obj_quat = obj_pos.to(dt), obj_quat.to(dt)
        # culling, two stages: (1) body spheres vs the object's sphere, (N,B); (2) for the patches of near
        # bodies, the object SDF at the patch centre vs the patch radius (the SDF is 1-Lipschitz, so a farther
        # patch cannot touch). Only the surviving (env, patch) pairs are queried point by point.
        body_c = body_pos + quat_apply(body_quat, self.body_center.expand_as(body_pos))  # (N,B,3) world
        obj_c = obj_pos + quat_apply(obj_quat, self.object_center.expand_as(obj_pos))  # (N,3)
        near = (body_c - obj_c[:, None]).square().sum(-1) < (self.body_radius + self.object_radius).square()
        q, nb = self.patch_body.numel(), body_pos.shape[1]
        pair = near[:, self.patch_body].reshape(-1).nonzero().squeeze(1)  # (K',) flat env * Q + patch

        force = torch.zeros(n * (self.num_points + 1), dtype=dt, device=self.device)
        summed = torch.zeros(n * TACTILE_PIXELS, dtype=dt, device=self.device)
        if pair.numel():
            env, patch = pair // q, pair % q
            flat_body = env * nb + self.patch_body.index_select(0, patch)
            pos_b = body_pos.reshape(-1, 3).index_select(0, flat_body)  # (K',3)
            quat_b = body_quat.reshape(-1, 4).index_select(0, flat_body)  # (K',4)
            q_inv = quat_conj(obj_quat.index_select(0, env))  # (K',4) world -> object
            origin = quat_apply(q_inv, pos_b - obj_pos.index_select(0, env))  # body origin, object frame
            q_rel = quat_mul(q_inv, quat_b)  # body -> object
            center = origin + quat_apply(q_rel, self.patch_center.index_select(0, patch))
            keep = (object_sdf(self.parts, center) < self.patch_radius.index_select(0, patch)).nonzero().squeeze(1)
            env, patch = env.index_select(0, keep), patch.index_select(0, keep)
            rot = quat_to_mat(q_rel.index_select(0, keep))  # (K,3,3)
            depth = penetration_in_frames(self.parts, self.patch_points.index_select(0, patch), rot,
                                          origin.index_select(0, keep))  # (K,C) m
            f = self.stiffness * depth * self.patch_valid.index_select(0, patch)  # (K,C) N; padded slots 0
            slot = env[:, None] * (self.num_points + 1) + self.patch_index.index_select(0, patch)
            force.index_copy_(0, slot.reshape(-1), f.reshape(-1))
            cell = env[:, None] * TACTILE_PIXELS + self.patch_pixel.index_select(0, patch)
            summed.index_add_(0, cell.reshape(-1), f.reshape(-1))
        force = force.reshape(n, self.num_points + 1)
        pixel_map = summed.reshape(n, TACTILE_PIXELS) * self.pixel_inv_count
        return TactileData(force=force[:, : self.num_points], map=pixel_map.reshape(n, TACTILE_ROWS, TACTILE_COLS))

    def pixel_map(self, force: Tensor) -> Tensor:
        """(N,P) N -> (N,24,32) N: mean force of each pixel's points."""
        summed = torch.zeros(force.shape[0], TACTILE_PIXELS, dtype=force.dtype, device=force.device)
        summed.index_add_(1, self.point_pixel, force)
        return (summed * self.pixel_inv_count).reshape(-1, TACTILE_ROWS, TACTILE_COLS)


def _bounding_spheres(pos: np.ndarray, groups: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per index group: box-centre (G,3) and the radius (G,) that contains its points (0 for empty groups)."""
    centers, radii = np.zeros((len(groups), 3)), np.zeros(len(groups))
    for k, ix in enumerate(groups):
        if len(ix):
            centers[k] = (pos[ix].min(axis=0) + pos[ix].max(axis=0)) / 2
            radii[k] = np.linalg.norm(pos[ix] - centers[k], axis=1).max()
    return centers, radii


def _make_patches(pos: np.ndarray, body_idx: np.ndarray, size: int) -> list[np.ndarray]:
    """Point-index groups of <= size points, each within one body, split recursively along the longest extent."""
    out: list[np.ndarray] = []

    def split(ix: np.ndarray) -> None:
        if len(ix) <= size:
            out.append(ix)
            return
        ext = pos[ix].max(axis=0) - pos[ix].min(axis=0)
        order = ix[np.argsort(pos[ix, int(np.argmax(ext))], kind="stable")]
        half = len(order) // 2
        split(order[:half])
        split(order[half:])

    for b in np.unique(body_idx):
        split(np.flatnonzero(body_idx == b))
    return out
