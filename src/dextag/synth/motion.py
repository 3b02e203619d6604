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
    pickup_on_table: bool = False  # the pickup grasp is synthesized with the table (contacts the pads can reach),
    # and its preshape lets the hand come in along its palm normal clear of the object and the table
    approach_behind: bool = False  # the approach starts behind its last straight segment (backed off along the palm
    # normal, then up), not up and back from the grasp: a side grasp of an upright cup otherwise comes down over the
    # cup (seed 0, demo 1: 121 N on the palm, the cup shoved 17 mm; with it, that plan's thumb still hits the cup)
    rest_yaw: tuple[float, float] | None = None  # rad, range of an upright object's yaw at rest (None: any). The cup's
    # handle (object +x) facing the hand is hit by the palm on the way in (seed 0: the 6 of 12 plans with it within
    # 60 deg of the palm failed; the 2 that held had it at 41 and 113 deg; the cup's rate did not rise with it: 1 of 8)
    regrasp: bool = True  # False: the functional grasp is the pickup grasp itself (`functional` unused): the object
    # keeps its pose in the hand and the wrist alone turns it (a re-synthesized grasp moves it up to ~1 cm / 7 deg in
    # the hand during the reorientation, which a cup's wrap let go of in physics)
    functional_clearance: float | None = None  # m: the tool-on-table motions (write, scoop) keep the object's lowest
    # point this far above the table (None: the handle's end rests on it at the handle's rim height, the pen's tip;
    # a spoon's bowl reaches past the handle's end and went ~1 cm into the table)


PLANS: dict[str, ObjectPlan] = {
    "pen": ObjectPlan(
        GraspTemplate("pinch", "pinch", (0, 1, 2), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True),
        GraspTemplate("pinch", "pinch", (0, 1, 2), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True), None, 0.0, "write"),
    "hammer": ObjectPlan(
        GraspTemplate("top", "pinch", (0, 1, 2, 3), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True, handle_s=0.55),
        GraspTemplate("top", "pinch", (0, 1, 2, 3), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True, handle_s=0.55), None,
        0.0, "swing"),
    # stick, spoon: the hammer's pinch with the thumb opposed (the contacts at or below the handle's equator, where
    # the squeeze also cradles it; a grasp whose pads sit on the upper half pushes the object into the table and
    # slides off it when lifting), formed with the table, and the task's turn done by the wrist (functional grasp =
    # pickup grasp: the in-hand slides to a power / tripod grasp of the kinematic plans drop the object in physics)
    "stick": ObjectPlan(
        GraspTemplate("top", "pinch", (0, 1, 2, 3), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True),
        GraspTemplate("top", "pinch", (0, 1, 2, 3), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True), None, 0.0, "stir",
        pickup_on_table=True, regrasp=False),
    "spoon": ObjectPlan(  # pinched at the neck, over the centre of mass
        GraspTemplate("pinch", "pinch", (0, 1, 2), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True, handle_s=0.8),
        GraspTemplate("pinch", "pinch", (0, 1, 2), up_bias=(0.4, 0.0, 0.0), oppose_thumb=True, handle_s=0.8), None,
        0.0, "scoop", pickup_on_table=True, regrasp=False, functional_clearance=0.002),
    # cup: the side wrap, its preshape opened finger by finger where the hand then comes in clear of the body
    # (pickup_on_table; where the thumb's base already touches the cup in the grasp, no preshape clears it), from behind
    "cup": ObjectPlan(
        GraspTemplate("side", "power", (0, 1, 2, 3, 4), palm_contact=True),
        GraspTemplate("side", "power", (0, 1, 2, 3, 4), palm_contact=True), None, 0.0, "pour", pickup_on_table=True,
        approach_behind=True, rest_yaw=(0.5, 2.0), regrasp=False),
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
