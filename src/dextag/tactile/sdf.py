"""Batched signed distance to an object made of primitive `Part`s (union = min over parts).

Sign convention: metres, negative inside the object. Frames: the query points are in the OBJECT frame; each
`Part` carries `pos (3,)`, `quat (4,) wxyz` of its own frame in the object frame and MuJoCo `size`
semantics:

| type | size | shape in the part frame |
|---|---|---|
| sphere | (r,) | centred sphere |
| capsule | (r, half_length) | segment along z from −h to +h, radius r (exact) |
| cylinder | (r, half_height) | flat-capped cylinder along z (exact) |
| box | (hx, hy, hz) | half-extents (exact) |
| grid | unused | trilinear interpolation of a voxel SDF (see `SdfGrid`) |

A grid part's `grid` is either an `SdfGrid` or a path to an `.npz` with `values` (or `sdf`) `(X,Y,Z) float`
(m, negative inside) and either `origin (3,)` (part-frame position of voxel [0,0,0]) + `spacing` (scalar or
(3,), m), or neither: then the samples span the box of half-extents `Part.size` centred on the part. Points
outside the grid box read the interpolated value at the nearest box point plus the distance to the box.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import torch
from torch import Tensor

from dextag.geometry import quat_to_mat

PART_TYPES = ("capsule", "cylinder", "box", "sphere", "grid")


@dataclass(frozen=True)
class SdfGrid:
    """A voxel signed-distance field. values (X,Y,Z) m (negative inside); origin (3,) m; spacing (3,) m."""

    values: Tensor
    origin: Tensor
    spacing: Tensor

    @classmethod
    def load(cls, path: str | os.PathLike, half_extents: Sequence[float] | None = None) -> "SdfGrid":
        """Read `values` (or `sdf`) (X,Y,Z) from an `.npz`; `origin`/`spacing` from the file, or else a box
        centred on the part origin with `half_extents` (the grid Part's `size`)."""
        with np.load(path, allow_pickle=False) as z:
            key = "values" if "values" in z.files else "sdf" if "sdf" in z.files else None
            if key is None:
                raise ValueError(f"{path}: SDF grid needs an array 'values' (or 'sdf'), found {', '.join(z.files)}")
            values = np.asarray(z[key], dtype=np.float32)
            if values.ndim != 3 or min(values.shape) < 2:
                raise ValueError(f"{path}: SDF grid values must be (X,Y,Z) with every side >= 2, found {values.shape}")
            if "origin" in z.files and "spacing" in z.files:
                origin = np.asarray(z["origin"], dtype=np.float32).reshape(3)
                spacing = np.broadcast_to(np.asarray(z["spacing"], dtype=np.float32).reshape(-1), (3,)).copy()
            elif half_extents is not None and len(half_extents) >= 3:
                half = np.asarray(half_extents[:3], dtype=np.float32)
                origin = -half
                spacing = 2 * half / (np.asarray(values.shape, dtype=np.float32) - 1)
            else:
                raise ValueError(f"{path}: SDF grid needs origin and spacing, or a Part size with 3 half-extents")
        return cls(torch.from_numpy(values), torch.from_numpy(origin), torch.from_numpy(spacing))

    @property
    def upper(self) -> Tensor:
        """(3,) m, part-frame position of the last voxel."""
        return self.origin + self.spacing * (torch.tensor(self.values.shape, dtype=self.spacing.dtype) - 1)


# --- analytic primitives, points (…, 3) in the part frame -> (…,) ---------------------------------
def sdf_sphere(p: Tensor, radius: float) -> Tensor:
    return p.norm(dim=-1) - radius


def sdf_capsule(p: Tensor, radius: float, half_length: float) -> Tensor:
    z = p[..., 2].clamp(-half_length, half_length)
    q = torch.stack([p[..., 0], p[..., 1], p[..., 2] - z], dim=-1)
    return q.norm(dim=-1) - radius


def sdf_cylinder(p: Tensor, radius: float, half_height: float) -> Tensor:
    d = torch.stack([p[..., :2].norm(dim=-1) - radius, p[..., 2].abs() - half_height], dim=-1)
    return d.amax(dim=-1).clamp_max(0.0) + d.clamp_min(0.0).norm(dim=-1)


def sdf_box(p: Tensor, half: Tensor) -> Tensor:
    q = p.abs() - half
    return q.clamp_min(0.0).norm(dim=-1) + q.amax(dim=-1).clamp_max(0.0)


def sdf_grid(p: Tensor, grid: SdfGrid) -> Tensor:
    """Trilinear interpolation of `grid` at p (…, 3) part frame; outside the box: nearest-box value + distance."""
    dev, dt = p.device, p.dtype
    origin, spacing, upper = grid.origin.to(dev, dt), grid.spacing.to(dev, dt), grid.upper.to(dev, dt)
    values = grid.values.to(dev, dt)
    pc = torch.maximum(torch.minimum(p, upper), origin)
    outside = (p - pc).norm(dim=-1)
    u = (pc - origin) / spacing
    shape = torch.tensor(values.shape, device=dev)
    i0 = u.floor().long().clamp(min=torch.zeros_like(shape), max=shape - 2)
    f = u - i0.to(dt)
    sx, sy, sz = values.shape
    flat = values.reshape(-1)
    out = torch.zeros(p.shape[:-1], device=dev, dtype=dt)
    for dx in (0, 1):
        wx = f[..., 0] if dx else 1 - f[..., 0]
        for dy in (0, 1):
            wy = f[..., 1] if dy else 1 - f[..., 1]
            for dz in (0, 1):
                wz = f[..., 2] if dz else 1 - f[..., 2]
                idx = ((i0[..., 0] + dx) * sy + (i0[..., 1] + dy)) * sz + (i0[..., 2] + dz)
                out = out + wx * wy * wz * flat[idx]
    return out + outside


# --- parts ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _CompiledPart:
    type: str
    size: tuple[float, ...]
    pos: Tensor  # (3,)
    rot_t: Tensor  # (3,3) = R^T, object -> part frame
    identity: bool
    grid: SdfGrid | None
    bound_center: Tensor  # (3,) object frame
    bound_radius: float


def _part_bound(type_: str, size: tuple[float, ...], grid: SdfGrid | None) -> tuple[np.ndarray, float]:
    """Bounding sphere of one part in its own frame: (centre (3,), radius)."""
    if type_ == "sphere":
        return np.zeros(3), size[0]
    if type_ == "capsule":
        return np.zeros(3), size[0] + size[1]
    if type_ == "cylinder":
        return np.zeros(3), float(np.hypot(size[0], size[1]))
    if type_ == "box":
        return np.zeros(3), float(np.linalg.norm(size[:3]))
    lo, hi = grid.origin.numpy().astype(np.float64), grid.upper.numpy().astype(np.float64)
    return (lo + hi) / 2, float(np.linalg.norm(hi - lo) / 2)


def compile_parts(parts: Sequence[Any], device: torch.device | str = "cpu",
                  dtype: torch.dtype = torch.float32) -> list[_CompiledPart]:
    """Validate duck-typed `Part`s (type, size, pos, quat, grid) and precompute their frames."""
    if len(parts) == 0:
        raise ValueError("object_sdf: expected at least one Part, found none")
    out = []
    for i, part in enumerate(parts):
        type_ = str(part.type)
        if type_ not in PART_TYPES:
            raise ValueError(f"part {i}: expected type in {', '.join(PART_TYPES)}, found {type_!r}")
        size = tuple(float(s) for s in np.asarray(part.size if part.size is not None else [], dtype=float).ravel())
        need = {"sphere": 1, "capsule": 2, "cylinder": 2, "box": 3, "grid": 0}[type_]
        if len(size) < need or any(s <= 0 for s in size[:need]):
            raise ValueError(f"part {i} ({type_}): expected {need} positive size values, found {size}")
        grid = None
        if type_ == "grid":
            g = getattr(part, "grid", None)
            if g is None:
                raise ValueError(f"part {i} (grid): expected a grid file or SdfGrid, found None")
            grid = g if isinstance(g, SdfGrid) else SdfGrid.load(g, size if len(size) >= 3 else None)
        pos = np.asarray(part.pos if part.pos is not None else np.zeros(3), dtype=np.float64).reshape(3)
        quat = np.asarray(part.quat if part.quat is not None else [1, 0, 0, 0], dtype=np.float64).reshape(4)
        quat = quat / np.linalg.norm(quat)
        rot = quat_to_mat(torch.as_tensor(quat)).numpy()
        c_local, radius = _part_bound(type_, size, grid)
        out.append(_CompiledPart(
            type=type_, size=size, pos=torch.as_tensor(pos, dtype=dtype, device=device),
            rot_t=torch.as_tensor(rot.T, dtype=dtype, device=device),
            identity=bool(np.allclose(rot, np.eye(3))), grid=grid,
            bound_center=torch.as_tensor(pos + rot @ c_local, dtype=dtype, device=device), bound_radius=radius))
    return out


def _part_sdf(part: _CompiledPart, points: Tensor) -> Tensor:
    p = points - part.pos.to(points)
    if not part.identity:
        p = p @ part.rot_t.to(points).T  # row vectors: p_local = R^T p
    if part.type == "sphere":
        return sdf_sphere(p, part.size[0])
    if part.type == "capsule":
        return sdf_capsule(p, part.size[0], part.size[1])
    if part.type == "cylinder":
        return sdf_cylinder(p, part.size[0], part.size[1])
    if part.type == "box":
        return sdf_box(p, p.new_tensor(part.size[:3]))
    return sdf_grid(p, part.grid)


def object_sdf(parts: Sequence[Any], points: Tensor) -> Tensor:
    """Signed distance (m, negative inside) from points (…, 3) in the object frame to the union of `parts`.

    `parts`: a list of `Part`s (or their `compile_parts` result). Returns (…,) = min over parts.
    """
    compiled = parts if parts and isinstance(parts[0], _CompiledPart) else compile_parts(parts, points.device,
                                                                                        points.dtype)
    out = None
    for part in compiled:
        d = _part_sdf(part, points)
        out = d if out is None else torch.minimum(out, d)
    return out


def bounding_sphere(parts: Sequence[Any]) -> tuple[Tensor, float]:
    """A sphere (centre (3,) object frame, radius m) that contains every part (for culling)."""
    compiled = parts if parts and isinstance(parts[0], _CompiledPart) else compile_parts(parts)
    centers = torch.stack([p.bound_center for p in compiled]).double()
    radii = torch.tensor([p.bound_radius for p in compiled], dtype=torch.float64)
    center = centers.mean(dim=0)
    radius = float(((centers - center).norm(dim=-1) + radii).max())
    return center.to(compiled[0].bound_center.dtype), radius


# --- penetration depth only (the sensor's hot path) -------------------------------------------------
def _part_depth_local(part: _CompiledPart, x: Tensor, y: Tensor, z: Tensor) -> Tensor:
    """max(−sdf, 0) of one part at part-frame coordinates (x, y, z) (each (…,)); no outside term needed."""
    if part.type == "sphere":
        return (part.size[0] - torch.sqrt(x * x + y * y + z * z)).clamp_min(0.0)
    if part.type == "capsule":
        dz = z - z.clamp(-part.size[1], part.size[1])
        return (part.size[0] - torch.sqrt(x * x + y * y + dz * dz)).clamp_min(0.0)
    if part.type == "cylinder":
        radial = part.size[0] - torch.sqrt(x * x + y * y)
        return torch.minimum(radial, part.size[1] - z.abs()).clamp_min(0.0)
    if part.type == "box":
        hx, hy, hz = part.size[:3]
        return torch.minimum(torch.minimum(hx - x.abs(), hy - y.abs()), hz - z.abs()).clamp_min(0.0)
    return (-sdf_grid(torch.stack([x, y, z], dim=-1), part.grid)).clamp_min(0.0)


def penetration_in_frames(parts: Sequence[_CompiledPart], points: Tensor, rot: Tensor, origin: Tensor) -> Tensor:
    """Penetration depth max(−sdf, 0) (m) of body-frame points under per-row frames, = relu(−object_sdf).

    points (K,C,3) body frame; rot (K,3,3) body -> object; origin (K,3) body origin in the object frame.
    Each part's frame is composed with (rot, origin) once per row, then the points go straight into the part
    frame, one coordinate at a time (3x3 products as fused multiply-adds beat batched matmul here).
    Returns (K,C) >= 0.
    """
    px, py, pz = points.unbind(-1)  # (K,C) each
    out = None
    for part in parts:
        if part.identity:
            a, b = rot, origin - part.pos.to(origin)
        else:
            rt = part.rot_t.to(rot)
            a, b = rt @ rot, (origin - part.pos.to(origin)) @ rt.T
        x, y, z = (b[:, i, None] + px * a[:, i, 0, None] + py * a[:, i, 1, None] + pz * a[:, i, 2, None]
                   for i in range(3))
        d = _part_depth_local(part, x, y, z)
        out = d if out is None else torch.maximum(out, d)
    return out
