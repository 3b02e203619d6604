"""What the demonstration generator needs to know about an object: its parts, its handle, its rest pose.

The parts come from `dextag.assets.objects.get_object(name)` (MuJoCo size semantics, object frame); the
signed distance is `dextag.tactile.sdf.object_sdf`. The *handle* is the longest capsule/cylinder part:
grasps are planned around its axis (pen barrel, hammer handle, spoon/stick shaft, cup body).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from dextag.geometry import quat_apply, quat_mul, quat_to_mat
from dextag.tactile.sdf import compile_parts, object_sdf

Tensor = torch.Tensor


@dataclass
class ObjectGeom:
    name: str
    parts: list[Any]
    mass: float
    handle_center: Tensor  # (3,) object frame, m
    handle_axis: Tensor  # (3,) unit, object frame
    handle_radius: float  # m
    handle_half: float  # m, half length of the handle
    symmetric: bool  # rotation about the handle axis is unobservable

    @property
    def upright(self) -> bool:
        """Short, fat handles (a cup body) stand on the table; long ones lie on it."""
        return self.handle_half < 2.0 * self.handle_radius

    @classmethod
    def from_spec(cls, name: str, spec: Any) -> "ObjectGeom":
        def length(part) -> float:
            return float(part.size[1]) if part.type in ("capsule", "cylinder") else float(max(part.size[:3]))

        best = max(spec.parts, key=length)
        if best.type in ("capsule", "cylinder"):
            axis_local = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
            radius, half = float(best.size[0]), float(best.size[1])
        else:  # a box: its longest axis; radius = the larger cross half-size
            axis_i = int(np.argmax(best.size[:3]))
            axis_local = torch.eye(3, dtype=torch.float64)[axis_i]
            radius = float(sorted(best.size[:3])[1])
            half = float(best.size[axis_i])
        q = torch.tensor(np.asarray(best.quat, dtype=np.float64))
        axis = quat_apply(q, axis_local)
        sym = getattr(spec, "symmetry_axis", None) is not None
        return cls(name, list(spec.parts), float(spec.mass), torch.tensor(np.asarray(best.pos, dtype=np.float64)),
                   axis / axis.norm(), radius, half, sym)

    def sdf(self, points_obj: Tensor) -> Tensor:
        """points (…,3) in the object frame -> signed distance (…,) m, negative inside."""
        key = (points_obj.device, points_obj.dtype)
        cache = self.__dict__.setdefault("_compiled", {})  # compiling the parts costs ~6 % of a synthetic demo
        if key not in cache:
            cache[key] = compile_parts(self.parts, *key)
        return object_sdf(cache[key], points_obj)

    def sdf_world(self, points: Tensor, obj_pos: Tensor, obj_rot: Tensor) -> Tensor:
        """points (N,P,3) world, object pose pos (N,3), rot (N,3,3) -> (N,P)."""
        local = ((points - obj_pos[:, None]) @ obj_rot)  # R^T (p - t), row-vector form
        return self.sdf(local)

    def surface_samples(self, n: int = 1000, seed: int = 0) -> Tensor:
        """Approximate surface points (n,3) in the object frame: random box points projected on the surface."""
        g = torch.Generator().manual_seed(seed)
        lo, hi = self.bounds()
        pts = lo + (hi - lo) * torch.rand(4 * n, 3, generator=g, dtype=torch.float64)
        pts = pts.requires_grad_(True)
        d = self.sdf(pts)
        (grad,) = torch.autograd.grad(d.sum(), pts)
        pts = (pts - d[:, None] * grad).detach()
        keep = self.sdf(pts).abs() < 1e-3
        return pts[keep][:n]

    def cached_samples(self) -> Tensor:
        if not hasattr(self, "_samples"):
            self._samples = self.surface_samples()
        return self._samples

    def bounds(self) -> tuple[Tensor, Tensor]:
        """Axis-aligned box (object frame) that contains every part, with a 5 mm margin."""
        lo, hi = [], []
        for p in self.parts:
            r = float(np.linalg.norm(p.size[:3])) if p.type == "box" else float(sum(p.size[:2]))
            c = np.asarray(p.pos, dtype=np.float64)
            lo.append(c - r)
            hi.append(c + r)
        return (torch.tensor(np.min(lo, 0)) - 0.005, torch.tensor(np.max(hi, 0)) + 0.005)

    def rest_quat(self, yaw: float) -> Tensor:
        """wxyz of the object at rest on the table (handle horizontal, or vertical if `upright`), turned by `yaw` about world z."""
        a = self.handle_axis
        # rotation taking the handle axis to world x (lying) or world z (standing)
        target = torch.tensor([0.0, 0.0, 1.0] if self.upright else [1.0, 0.0, 0.0], dtype=torch.float64)
        v = torch.linalg.cross(a, target)
        s, c = float(v.norm()), float(a @ target)
        if s < 1e-9:
            q0 = torch.tensor([1.0, 0, 0, 0], dtype=torch.float64) if c > 0 else torch.tensor([0.0, 0, 0, 1.0],
                                                                                            dtype=torch.float64)
        else:
            ang = np.arctan2(s, c)
            q0 = torch.cat([torch.tensor([np.cos(ang / 2)]), v / s * np.sin(ang / 2)]).double()
        qz = torch.tensor([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], dtype=torch.float64)
        return quat_mul(qz, q0)

    def rest_height(self, quat: Tensor, samples: Tensor | None = None) -> float:
        """Object-origin height so that the lowest surface point touches z = 0 in orientation `quat`."""
        pts = self.surface_samples() if samples is None else samples
        z = (pts @ quat_to_mat(quat).T)[:, 2]
        return float(-z.min())
