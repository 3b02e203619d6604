"""What a scripted demonstration is made of (`synth.script.DemoScripter`): the per-object plans (`PLANS`: grasps and
functional motion), the true motion record (`TrueMotion`), and the interpolation helpers the phases are built with.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from dextag.geometry import axis_angle_to_quat, mat_to_quat, quat_slerp, quat_to_mat
from dextag.synth.grasp import Grasp, GraspTemplate
from dextag.synth.object_geom import ObjectGeom

Tensor = torch.Tensor
F64 = torch.float64
PHASE_ID = {"approach": 1, "pickup": 2, "reorient": 3, "functional": 4, "place": 5}


@dataclass(frozen=True)
class ObjectPlan:
    """Per-object choice of grasps and functional motion."""

    pickup: GraspTemplate
    functional: GraspTemplate
    functional_axis_palm: tuple[float, float, float] | None  # handle axis in the palm, functional grasp (None: where
    # the pickup grasp holds it; the task's reorientation is then done by the wrist, not by sliding fingers)
    functional_roll: float  # rad about that axis
    motion: str  # "write" | "swing" | "stir" | "scoop" | "pour"
    pickup_on_table: bool = False  # the pickup grasp is synthesized with the table (contacts the pads can reach)


PLANS: dict[str, ObjectPlan] = {
    "pen": ObjectPlan(
        GraspTemplate("pinch", "pinch", (0, 1, 2), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True),
        GraspTemplate("pinch", "pinch", (0, 1, 2), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True), None, 0.0, "write"),
    "hammer": ObjectPlan(
        GraspTemplate("top", "pinch", (0, 1, 2, 3), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True, handle_s=0.55),
        GraspTemplate("top", "pinch", (0, 1, 2, 3), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True, handle_s=0.55), None,
        0.0, "swing"),
    "stick": ObjectPlan(
        GraspTemplate("top", "power", (0, 1, 2, 3), up_bias=(-0.6, 0.0, 0.0)),
        GraspTemplate("power", "power", (0, 1, 2, 3, 4), palm_contact=True, center_offset=(0.0, 0.0, 0.02),
                      handle_s=-0.5), (0.0, 0.955, 0.296), 0.0, "stir"),
    "spoon": ObjectPlan(
        GraspTemplate("pinch", "pinch", (0, 1, 2), up_bias=(-0.2, 0.0, 0.0), handle_s=-0.3),
        GraspTemplate("tripod", "tripod", (0, 1, 2), handle_s=-0.5), (0.55, -0.14, 0.82), 0.0, "scoop"),
    "cup": ObjectPlan(
        GraspTemplate("side", "power", (0, 1, 2, 3, 4), palm_contact=True),
        GraspTemplate("side", "power", (0, 1, 2, 3, 4), palm_contact=True, center_offset=(0.0, 0.0, 0.005)),
        (0.0, 1.0, 0.0), 0.0, "pour"),
}


@dataclass
class TrueMotion:
    """The noise-free demonstration at `fps`. World frame; q are the human hand's joints."""

    fps: float
    t: np.ndarray  # (T,)
    wrist_pos: np.ndarray  # (T,3)
    wrist_rot: np.ndarray  # (T,3,3)
    q: np.ndarray  # (T,20)
    object_pos: np.ndarray  # (T,3)
    object_rot: np.ndarray  # (T,3,3)
    phase: np.ndarray  # (T,) int8, data.demo.PHASES index
    held: np.ndarray  # (T,5) bool: fingers meant to hold the object
    attached: np.ndarray  # (T,) bool: the object moves with the hand
    grasps: list[Grasp] = field(default_factory=list)


def min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u * u)


def _rot(axis_angle) -> Tensor:
    return quat_to_mat(axis_angle_to_quat(torch.as_tensor(axis_angle, dtype=F64)))


def _slerp_rot(a: Tensor, b: Tensor, u: np.ndarray) -> Tensor:
    """Rotation matrices interpolated from a (3,3) to b (3,3) at fractions u (T,) -> (T,3,3)."""
    qa, qb = mat_to_quat(a), mat_to_quat(b)
    uu = torch.as_tensor(u, dtype=F64)
    return quat_to_mat(quat_slerp(qa.expand(len(u), 4), qb.expand(len(u), 4), uu))


def _palm_down_rot(handle_dir: Tensor, reach: Tensor) -> Tensor:
    """Palm facing down (x = -z), handle across the palm (palm y = ±handle_dir), fingers along +reach."""
    x = torch.tensor([0.0, 0.0, -1.0], dtype=F64)
    y = handle_dir / handle_dir.norm()
    z = torch.linalg.cross(x, y)
    if z @ reach < 0:
        y, z = -y, -z
    return torch.stack([x, y, z], 1)


def _interp_on_handle(obj: ObjectGeom, p1: Tensor, p2: Tensor, u: np.ndarray) -> Tensor:
    """Points (5,3) -> (5,3) in the object frame interpolated in the handle's cylindrical coordinates (T,5,3):
    along-axis and radius linearly, the angle about the axis along the shorter arc (stays on the surface)."""
    a, c = obj.handle_axis, obj.handle_center
    e1 = torch.linalg.cross(a, torch.tensor([0.0, 0.0, 1.0], dtype=F64))
    if e1.norm() < 1e-6:
        e1 = torch.linalg.cross(a, torch.tensor([1.0, 0.0, 0.0], dtype=F64))
    e1 = e1 / e1.norm()
    e2 = torch.linalg.cross(a, e1)

    def cyl(p):
        d = p - c
        return d @ a, torch.atan2(d @ e2, d @ e1), (d - (d @ a)[:, None] * a).norm(dim=-1)

    s1, th1, r1 = cyl(p1)
    s2, th2, r2 = cyl(p2)
    dth = torch.remainder(th2 - th1 + np.pi, 2 * np.pi) - np.pi
    uu = torch.as_tensor(u, dtype=F64)[:, None]
    s, th, r = s1 + uu * (s2 - s1), th1 + uu * dth, r1 + uu * (r2 - r1)
    return c + s[..., None] * a + r[..., None] * (torch.cos(th)[..., None] * e1 + torch.sin(th)[..., None] * e2)
