"""Grasp synthesis on the object geometry for the human hand, and hand-object penetration.

A grasp is planned in the palm frame: the object's handle axis gets a direction, a grasp centre and a roll
(the nominal `R_po`, object rotation in the palm frame); each contacting fingertip pad gets a contact point
on the surface, chosen where its nominal pad position projects onto the handle, the pad centre placed
`pad_radius - squeeze` outside the surface (SDF projection, any part shape), and the finger joints come
from batched IK of the human hand. `n_candidates` perturbed variants (centre, axis, roll, posture of the
free fingers) are solved together; the best one without penetration beyond `max_penetration` wins.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from dextag.geometry import axis_angle_to_quat, quat_to_mat
from dextag.kinematics.ik import HandIKConfig, solve_hand
from dextag.synth.human_hand import HumanHand, body_frames
from dextag.synth.object_geom import ObjectGeom

Tensor = torch.Tensor

# Nominal human postures (20 joints, thumb..little x joint1..4, WUJI joint semantics, rad).
POSTURES: dict[str, tuple[float, ...]] = {
    "open": (0.3, 0.0, 0.0, 0.0) + (0.05, 0.0, 0.05, 0.05) * 4,
    "relaxed": (0.5, 0.1, 0.2, 0.2) + (0.35, 0.0, 0.35, 0.3) * 4,
    "pinch": (1.0, 0.3, 0.3, 0.3) + (0.7, 0.0, 0.5, 0.4) * 2 + (1.45, 0.0, 1.45, 1.3) * 2,
    "tripod": (0.9, 0.4, 0.3, 0.3) + (0.6, 0.05, 0.6, 0.4) + (0.8, -0.05, 0.8, 0.5) + (1.35, 0.0, 1.35, 1.2) * 2,
    "power": (1.2, 0.5, 0.6, 0.5) + (1.1, 0.0, 1.2, 0.9) * 4,
    "half_fist": (0.8, 0.3, 0.5, 0.4) + (0.8, 0.0, 0.8, 0.6) * 4,
    "fist": (1.4, 0.6, 1.2, 1.0) + (1.5, 0.0, 1.5, 1.3) * 4,
}


@dataclass(frozen=True)
class GraspTemplate:
    """How a grasp of a kind is formed. Offsets in the palm frame, m (multiplied by the hand scale)."""

    name: str
    posture: str  # key of POSTURES
    contact_fingers: tuple[int, ...]  # 0 = thumb .. 4 = little
    palm_contact: bool = False  # power grasp: the handle lies on the palm face
    center_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # from the pad convergence point / palm face
    handle_s: float = 0.0  # grasp centre along the handle, fraction of its half length (-1..1)
    squeeze: float = 0.0015  # m, pad centre this much closer than pad_radius to the surface
    up_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # added to the contact directions (palm frame)
    oppose_thumb: bool = False  # thumb contact mirrored opposite the other contacting fingers (force closure)


@dataclass
class Grasp:
    """A solved grasp: human joints and the object pose in the palm frame."""

    template: GraspTemplate
    q: Tensor  # (20,)
    obj_pos: Tensor  # (3,) object origin, palm frame
    obj_rot: Tensor  # (3,3) object rotation, palm frame
    residual: Tensor  # (5,) m, pad-target error (0 for free fingers)
    penetration: float  # m, deepest hand primitive inside the object
    targets: Tensor = field(repr=False, default=None)  # (5,3) pad-centre targets (palm frame)


def posture(name: str) -> Tensor:
    return torch.tensor(POSTURES[name], dtype=torch.float64)


# --- hand-object geometry -------------------------------------------------------------------------
def _capsule_samples(hand: HumanHand, k: int = 5) -> tuple[Tensor, Tensor, Tensor]:
    """Axis samples of every capsule in its body frame: body (C*k,), pos (C*k,3), radius (C*k,)."""
    t = torch.linspace(0, 1, k, dtype=torch.float64)
    p = hand.prims
    pts = p.cap_a[:, None] + t[None, :, None] * (p.cap_b - p.cap_a)[:, None]
    return p.cap_body.repeat_interleave(k), pts.reshape(-1, 3), p.cap_r.repeat_interleave(k)


def _box_samples(hand: HumanHand, m: int = 5) -> Tensor:
    """Points on the palm boxes' surfaces, palm frame (B*6*m*m, 3)."""
    p = hand.prims
    u = torch.linspace(-1, 1, m, dtype=torch.float64)
    uu, vv = torch.meshgrid(u, u, indexing="ij")
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            f = torch.zeros(m * m, 3, dtype=torch.float64)
            others = [a for a in range(3) if a != axis]
            f[:, axis] = sign
            f[:, others[0]] = uu.reshape(-1)
            f[:, others[1]] = vv.reshape(-1)
            faces.append(f)
    unit = torch.cat(faces)  # (6 m^2, 3) on the unit cube surface
    pts = [c + (r @ (unit * h).T).T for c, r, h in zip(p.box_center, p.box_rot, p.box_half)]
    return torch.cat(pts)


@dataclass
class HandGeometry:
    """Precomputed sample points of the hand's collision primitives."""

    cap_body: Tensor
    cap_pos: Tensor
    cap_r: Tensor
    palm_pts: Tensor

    @classmethod
    def of(cls, hand: HumanHand) -> "HandGeometry":
        b, p, r = _capsule_samples(hand)
        return cls(b, p, r, _box_samples(hand))


def finger_of_body(body: Tensor) -> Tensor:
    """Body index (0 palm, 1 + 4 f + k) -> finger 0..4, -1 for the palm."""
    return torch.where(body == 0, torch.full_like(body, -1), (body - 1) // 4)


def hand_object_gaps(hand: HumanHand, geom: HandGeometry, obj: ObjectGeom, q: Tensor, wrist_pos: Tensor,
                     wrist_rot: Tensor, obj_pos: Tensor, obj_rot: Tensor) -> tuple[Tensor, Tensor]:
    """Signed surface gaps, m (negative = penetration): per capsule sample (N,S) and per palm point (N,M).

    q (N,20); wrist/object poses in the same frame (world, or palm frame with identity wrist).
    """
    fk = hand.chain.fk(q)
    bpos, brot = body_frames(fk, wrist_pos, wrist_rot)
    pts = bpos[:, geom.cap_body] + (brot[:, geom.cap_body] @ geom.cap_pos[None, :, :, None]).squeeze(-1)
    cap_gap = obj.sdf_world(pts, obj_pos, obj_rot) - geom.cap_r
    palm = wrist_pos[:, None] + geom.palm_pts @ wrist_rot.transpose(1, 2)
    return cap_gap, obj.sdf_world(palm, obj_pos, obj_rot)


def finger_contact_gap(geom: HandGeometry, cap_gap: Tensor, palm_gap: Tensor) -> tuple[Tensor, Tensor]:
    """Smallest gap per finger (N,5) and of the palm (N,), m."""
    fingers = finger_of_body(geom.cap_body)
    per = torch.stack([cap_gap[:, fingers == f].amin(1) for f in range(5)], 1)
    return per, palm_gap.amin(1)


def _sdf_and_normal(obj: ObjectGeom, pts_obj: Tensor) -> tuple[Tensor, Tensor]:
    p = pts_obj.detach().requires_grad_(True)
    d = obj.sdf(p)
    (g,) = torch.autograd.grad(d.sum(), p)
    return d.detach(), g / g.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def contact_ik(hand: HumanHand, geom: HandGeometry, obj: ObjectGeom, q: Tensor, obj_pos: Tensor, obj_rot: Tensor,
               targets: Tensor, contact: Tensor, iters: int = 8, margin: float = 0.0005, pen_weight: float = 10.0,
               reg: float = 1e-6, damping: float = 1e-4, pad_allow: float = 0.002,
               plane: tuple[Tensor, Tensor] | None = None) -> tuple[Tensor, Tensor]:
    """Pads of `contact` fingers (N,5 bool) to `targets` (N,5,3), every other hand sample pushed out of the object.

    All in the palm frame; object pose obj_pos (N,3), obj_rot (N,3,3). Returns q (N,20), pad residual (N,5).
    Gauss-Newton on  sum_contact |pad - target|^2 + w sum_samples max(margin - gap, 0)^2 + reg |q - q0|^2.
    `plane` = (normal (N,3), offset (N,)) in the palm frame: the table, gap(p) = normal . p + offset, kept >= 0.
    """
    n = q.shape[0]
    q0 = q.clone()
    body = geom.cap_body
    finger = finger_of_body(body)
    link = (body - 1) % 4  # 0..3
    joint_idx = 4 * finger[:, None] + torch.arange(4)[None]  # (S,4) the finger's joints
    joint_mask = (torch.arange(4)[None] <= link[:, None]).to(q.dtype)  # (S,4) joints before the sample's body
    is_pad = link == 3
    eye = torch.eye(20, dtype=q.dtype)
    wc = contact.to(q.dtype)  # (N,5)
    n_s = len(body)
    for _ in range(iters):
        fk = hand.pad_chain.fk(q)
        jf = hand.pad_chain.tip_jacobian(fk)  # (N,5,3,4)
        jt = torch.zeros(n, 5, 3, 20, dtype=q.dtype)
        for f in range(5):
            jt[:, f, :, 4 * f:4 * f + 4] = jf[:, f] * wc[:, f, None, None]
        et = (targets - fk.tip_pos) * wc[..., None]
        lp = fk.link_pos.reshape(n, 20, 3)
        lr = fk.link_rot.reshape(n, 20, 3, 3)
        pts = lp[:, body - 1] + (lr[:, body - 1] @ geom.cap_pos[None, :, :, None]).squeeze(-1)  # (N,S,3)
        d, nrm = _sdf_and_normal(obj, (pts - obj_pos[:, None]) @ obj_rot)
        gap = d - geom.cap_r
        nrm = nrm @ obj_rot.transpose(1, 2)  # to the palm frame
        held_pad = is_pad[None] & contact[:, finger.clamp_min(0)]
        floor = torch.where(held_pad, -pad_allow, margin)  # held pads may press in up to pad_allow
        active = (gap < floor).to(q.dtype)  # (N,S)
        axes = lr[..., :, 1][:, joint_idx]  # (N,S,4,3)
        jp = torch.linalg.cross(axes, pts[:, :, None] - lp[:, joint_idx], dim=-1)
        rows4 = (jp * nrm[:, :, None]).sum(-1) * joint_mask * active[..., None]  # (N,S,4)
        rows = torch.zeros(n, n_s, 20, dtype=q.dtype).scatter_(2, joint_idx.expand(n, n_s, 4), rows4)
        ep = (floor - gap) * active
        if plane is not None:  # the table: every hand sample above it
            pn, po = plane
            pgap = (pts * pn[:, None]).sum(-1) + po[:, None] - geom.cap_r
            pact = (pgap < margin).to(q.dtype)
            prow4 = (jp * pn[:, None, None]).sum(-1) * joint_mask * pact[..., None]
            prow = torch.zeros(n, n_s, 20, dtype=q.dtype).scatter_(2, joint_idx.expand(n, n_s, 4), prow4)
            rows = torch.cat([rows, prow], 1)
            ep = torch.cat([ep, (margin - pgap) * pact], 1)
        jt2 = jt.reshape(n, 15, 20)
        h = jt2.transpose(1, 2) @ jt2 + pen_weight * rows.transpose(1, 2) @ rows + (reg + damping) * eye
        g = (jt2.transpose(1, 2) @ et.reshape(n, 15, 1) + pen_weight * rows.transpose(1, 2) @ ep[..., None]
             - reg * (q - q0)[..., None])
        q = torch.minimum(torch.maximum(q + torch.linalg.solve(h, g).squeeze(-1), hand.chain.lower), hand.chain.upper)
    res = (hand.pad_chain.fk(q).tip_pos - targets).norm(dim=-1) * wc
    return q, res


# --- synthesis ------------------------------------------------------------------------------------
def _project_to_offset(obj: ObjectGeom, pts: Tensor, offset: float, iters: int = 3) -> Tensor:
    """Move points (…,3, object frame) along the SDF gradient until sdf = offset."""
    for _ in range(iters):
        p = pts.detach().requires_grad_(True)
        d = obj.sdf(p)
        (g,) = torch.autograd.grad(d.sum(), p)
        g = g / g.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        pts = (p - (d - offset)[..., None] * g).detach()
    return pts


def _rot_between(a: Tensor, b: Tensor) -> Tensor:
    """(3,3) minimal rotation taking unit a to unit b."""
    v = torch.linalg.cross(a, b)
    s, c = v.norm(), a @ b
    if s < 1e-9:
        if c > 0:
            return torch.eye(3, dtype=a.dtype)
        perp = torch.linalg.cross(a, torch.tensor([1.0, 0, 0], dtype=a.dtype))
        if perp.norm() < 1e-6:
            perp = torch.linalg.cross(a, torch.tensor([0, 1.0, 0], dtype=a.dtype))
        return quat_to_mat(axis_angle_to_quat(perp / perp.norm() * np.pi))
    return quat_to_mat(axis_angle_to_quat(v / s * torch.atan2(s, c)))


def _oppose_thumb(u: Tensor, along: Tensor, axis: Tensor, others: list[int]) -> tuple[Tensor, Tensor]:
    """Thumb contact direction (n,5,3) = the other fingers' mean direction mirrored through the plane of the
    handle axis and palm -x (world up for a palm-down grasp), at their mean position along the axis: the thumb
    squeezes against them at the same height, the two contact normals at most their elevation off antipodal."""
    up = torch.tensor([-1.0, 0.0, 0.0], dtype=u.dtype).expand_as(axis)
    up = up - (up * axis).sum(-1, keepdim=True) * axis
    up = up / up.norm(dim=-1, keepdim=True).clamp_min(1e-9)  # (n,3)
    m = u[:, others].mean(1)
    m = m / m.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    v = (m * up).sum(-1, keepdim=True) * up
    u, along = u.clone(), along.clone()
    u[:, 0] = v - (m - v)
    along[:, 0] = along[:, others].mean(1)
    return u, along


def _raise_above_table(u: Tensor, up: Tensor, axis: Tensor, min_up: Tensor) -> Tensor:
    """Contact directions u (n,5,3, unit, perpendicular to the handle axis (n,3)) turned about the axis toward
    world `up` (n,3) where u . up < min_up (n,1); each keeps its side of the handle."""
    v = up - (up * axis).sum(-1, keepdim=True) * axis
    v = v / v.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    c = (u * v[:, None]).sum(-1)  # (n,5) cosine to up
    side = u - c[..., None] * v[:, None]
    side = side / side.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    m = min_up.clamp(-1.0, 1.0).expand_as(c)
    raised = m[..., None] * v[:, None] + (1 - m * m).clamp_min(0.0).sqrt()[..., None] * side
    return torch.where((c < m)[..., None], raised, u)


def synthesize_grasp(hand: HumanHand, geom: HandGeometry, obj: ObjectGeom, template: GraspTemplate,
                     obj_rot_palm: Tensor, rng: np.random.Generator, n_candidates: int = 16,
                     max_penetration: float = 0.0025, refine_rounds: int = 3,
                     table: tuple[Tensor, float] | None = None, table_clearance: float = 0.001) -> Grasp:
    """Solve `template` on `obj` for a nominal object rotation in the palm frame `obj_rot_palm` (3,3).

    `table` = (world up in the object frame (3,), object-origin height above the table, m): the grasp is formed
    on an object resting on the table (a pickup). Contact directions are then raised about the handle axis
    until each pad centre clears the table by `table_clearance`, and the IK keeps the whole hand above it, so
    the recorded pickup grasp is one a hand can close around the resting object."""
    s = hand.params.scale
    q_nom = posture(template.posture)
    pad_nom = hand.pad_chain.fk(q_nom[None]).tip_pos[0]  # (5,3)
    contact = list(template.contact_fingers)
    if template.palm_contact:
        p = hand.prims
        face_x = float((p.box_center[0, 0] + p.box_half[0, 0]))
        base = torch.tensor([face_x + obj.handle_radius, 0.0, float(p.box_center[0, 2] + p.box_half[0, 2])],
                            dtype=torch.float64)
    else:
        base = pad_nom[contact].mean(0)
    base = base + torch.tensor(template.center_offset, dtype=torch.float64) * s
    n = n_candidates
    jitter = torch.as_tensor(rng.normal(0.0, 1.0, size=(n, 3)) * 0.004)
    jitter[0] = 0.0
    centers = base + jitter  # (n,3) palm frame: the grasp point on the handle axis
    rot_noise = torch.as_tensor(rng.normal(0.0, 0.12, size=(n, 3)))
    rot_noise[0] = 0.0
    rots = quat_to_mat(axis_angle_to_quat(rot_noise)) @ obj_rot_palm  # (n,3,3) object rotation in palm
    s_grasp = float(np.clip(template.handle_s, -1, 1)) * max(obj.handle_half - 0.02, 0.0)
    s_off = torch.as_tensor(rng.normal(0.0, 0.01, size=n))
    s_off[0] = 0.0
    grasp_pt_obj = obj.handle_center + (s_grasp + s_off)[:, None] * obj.handle_axis  # (n,3) object frame
    obj_pos = centers - (rots @ grasp_pt_obj[..., None]).squeeze(-1)  # object origin in the palm frame
    axis_palm = (rots @ obj.handle_axis)  # (n,3)
    # nominal contact directions: from the handle axis toward each nominal pad (+ bias), perpendicular to it
    rel = pad_nom[None] - centers[:, None]  # (n,5,3)
    along = (rel * axis_palm[:, None]).sum(-1, keepdim=True)
    along = along.clamp(-obj.handle_half + hand.pad_radius, obj.handle_half - hand.pad_radius)
    perp = rel - (rel * axis_palm[:, None]).sum(-1, keepdim=True) * axis_palm[:, None]
    perp = perp / perp.norm(dim=-1, keepdim=True).clamp_min(1e-9) + torch.tensor(template.up_bias, dtype=torch.float64)
    perp = perp - (perp * axis_palm[:, None]).sum(-1, keepdim=True) * axis_palm[:, None]
    u = perp / perp.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    others = [f for f in contact if f != 0]
    if template.oppose_thumb and 0 in contact and others:
        u, along = _oppose_thumb(u, along, axis_palm, others)
    if table is not None:
        up_o, h0 = table
        pn = (rots @ up_o.to(torch.float64)[:, None]).squeeze(-1)  # (n,3) world up in the palm frame
        h_c = (pn * (centers - obj_pos)).sum(-1) + h0  # handle axis height above the table at the grasp centre
        u = _raise_above_table(u, pn, axis_palm, ((hand.pad_radius + table_clearance - h_c)
                                                  / (obj.handle_radius + hand.pad_radius))[:, None])
    guess = centers[:, None] + along * axis_palm[:, None] + (obj.handle_radius + hand.pad_radius) * u
    guess_obj = ((guess - obj_pos[:, None]) @ rots)  # to the object frame
    target_obj = _project_to_offset(obj, guess_obj, hand.pad_radius - template.squeeze)
    targets = obj_pos[:, None] + target_obj @ rots.transpose(1, 2)  # (n,5,3) palm frame
    free = [f for f in range(5) if f not in contact]
    q_free = q_nom.expand(n, 20).clone()
    q_free += torch.as_tensor(rng.normal(0.0, 0.05, size=(n, 20)))
    targets_ik = targets.clone()
    if free:
        targets_ik[:, free] = hand.pad_chain.fk(q_free).tip_pos[:, free]
    cfg = HandIKConfig(iters=12, reg=1e-6)
    q, res = solve_hand(hand.pad_chain, targets_ik, q_free, cfg=cfg)
    cmask = torch.zeros(n, 5, dtype=torch.bool)
    cmask[:, contact] = True
    for _ in range(refine_rounds):  # move the object to where the contacting pads can reach
        err = hand.pad_chain.fk(q).tip_pos[:, contact] - targets[:, contact]  # (n,c,3)
        shift = err.mean(1)
        if template.palm_contact:  # never push the handle into the palm face
            shift[:, 0] = torch.maximum(shift[:, 0], base[0] - 0.001 - centers[:, 0])
        centers = centers + shift
        obj_pos = obj_pos + shift
        targets = targets + shift[:, None]
        plane = None if table is None else (pn, h0 - (pn * obj_pos).sum(-1))
        q, res = contact_ik(hand, geom, obj, q, obj_pos, rots, targets, cmask, plane=plane)
    eye = torch.eye(3, dtype=torch.float64).expand(n, 3, 3)
    cap_gap, palm_gap = hand_object_gaps(hand, geom, obj, q, torch.zeros(n, 3, dtype=torch.float64), eye,
                                         obj_pos, rots)
    pen = torch.maximum(-cap_gap.amin(1), -palm_gap.amin(1)).clamp_min(0.0)
    res_c = res.clone()
    res_c[:, free] = 0.0
    score = res_c.amax(1) + 10.0 * (pen - max_penetration).clamp_min(0.0)
    k = int(score.argmin())
    return Grasp(template, q[k], obj_pos[k], rots[k], res_c[k], float(pen[k]), targets[k])


def release_penetrating(hand: HumanHand, geom: HandGeometry, obj: ObjectGeom, q: Tensor, obj_pos: Tensor,
                        obj_rot: Tensor, limit: float = 0.0025, steps: int = 10) -> Tensor:
    """Open (toward the `open` posture) every finger that is deeper than `limit` in the object, just enough.

    The last resort after `contact_ik`: a finger at its joint limits cannot dodge the object, so it lets go.
    q (N,20), object pose in the palm frame. Returns the new q (N,20).
    """
    n = q.shape[0]
    eye = torch.eye(3, dtype=q.dtype).expand(n, 3, 3)
    zero = torch.zeros(n, 3, dtype=q.dtype)
    fingers = finger_of_body(geom.cap_body)
    q = q.clone()
    q_open = posture("open").to(q.dtype)
    cap_gap, _ = hand_object_gaps(hand, geom, obj, q, zero, eye, obj_pos, obj_rot)
    for f in range(5):
        bad = cap_gap[:, fingers == f].amin(1) < -limit
        if not bad.any():
            continue
        js = slice(4 * f, 4 * f + 4)
        idx = bad.nonzero().squeeze(1)
        q_bad = q[idx]
        done = torch.zeros(len(idx), dtype=torch.bool)
        for k in range(1, steps + 1):
            alpha = k / steps
            trial = q_bad.clone()
            trial[:, js] = (1 - alpha) * q[idx, js] + alpha * q_open[js]
            g, _ = hand_object_gaps(hand, geom, obj, trial, zero[idx], eye[idx], obj_pos[idx], obj_rot[idx])
            ok = (g[:, fingers == f].amin(1) >= -limit) & ~done
            q_bad[ok] = trial[ok]
            done |= ok
            if done.all():
                break
        q[idx] = q_bad
    return q
