"""The demonstrator's hand: WUJI kinematics scaled per person, with perturbed segments and larger, softer pads.

Built from engineer B's `assets.wuji_hand.build_hand()` MjSpec: every body offset is multiplied by the
person's scale times a per-segment factor, every collision primitive is scaled the same way and made
thicker (skin), the fingertip pads are larger and softer (solref/solimp). The result is a different
kinematic tree from the robot, so retargeting is a real mapping.

Frames: the human *wrist frame* is this hand's palm frame (x palmar normal, y thumb side, z distal).
Body indices used here: 0 = palm, 1 + 4 f + (k - 1) = link k of finger f (f = 0 thumb .. 4 little).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from dextag.assets.wuji_hand import build_hand
from dextag.geometry import quat_to_mat
from dextag.kinematics.chain import HAND_BODY_NAMES, HandChain, HandFK

Tensor = torch.Tensor
N_BODIES = 21
PALM_BODY = "right_palm_link"


@dataclass(frozen=True)
class HumanHandParams:
    """One demonstrator. Lengths are multipliers of the WUJI hand's."""

    scale: float = 1.12  # overall, 1.05..1.20
    segment_scale: tuple[tuple[float, ...], ...] = ((1.0,) * 4,) * 5  # (5,4): finger base, proximal, middle, distal
    skin: float = 1.05  # phalanx radius multiplier on top of `scale`
    pad_radius: float = 0.0095  # m, fingertip pad (robot 0.0075)
    pad_solref: tuple[float, float] = (0.025, 1.0)  # softer than MuJoCo default 0.02

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "HumanHandParams":
        scale = float(rng.uniform(1.05, 1.20))
        seg = np.clip(rng.normal(1.0, 0.04, size=(5, 4)), 0.92, 1.08)
        seg[:, 0] = np.clip(rng.normal(1.0, 0.02, size=5), 0.96, 1.04)  # finger bases move less
        return cls(scale=scale, segment_scale=tuple(map(tuple, seg.round(4))), skin=float(rng.uniform(1.0, 1.1)),
                   pad_radius=float(rng.uniform(0.0088, 0.0102) * scale / 1.1))


def build_human_spec(params: HumanHandParams) -> mujoco.MjSpec:
    """B's WUJI hand spec, scaled and re-skinned for `params` (palm fixed at the origin, no free joint)."""
    spec = build_hand()  # radians, like every dextag spec
    spec.modelname = "human_hand"
    seg = np.asarray(params.segment_scale)
    for body in spec.bodies:
        if body.name == PALM_BODY:
            for g in body.geoms:
                g.pos = np.asarray(g.pos) * params.scale
                g.size = np.asarray(g.size) * params.scale
            continue
        if body.name not in HAND_BODY_NAMES:
            continue
        idx = HAND_BODY_NAMES.index(body.name)
        f, k = divmod(idx, 4)  # k = 0..3 for link1..4
        body.pos = np.asarray(body.pos) * params.scale * seg[f, k]
        own = params.scale * (seg[f, k + 1] if k < 3 else seg[f, 3])
        for g in body.geoms:
            if g.type == mujoco.mjtGeom.mjGEOM_CAPSULE:
                g.fromto = np.asarray(g.fromto) * own
                r = params.pad_radius if k == 3 else 0.0075 * params.scale * params.skin
                g.size = np.array([r, 0.0, 0.0])
                if k == 3:
                    g.solref = params.pad_solref
                    g.solimp = (0.8, 0.95, 0.004, 0.5, 2.0)
            else:
                g.pos = np.asarray(g.pos) * own
                g.size = np.asarray(g.size) * own
        for s in body.sites:
            s.pos = np.asarray(s.pos) * params.scale * seg[f, 3]
    return spec


@dataclass
class Primitives:
    """Collision primitives of the hand in body frames. Capsules: segment a->b, radius r. Boxes on the palm."""

    cap_body: Tensor  # (C,) long
    cap_a: Tensor  # (C,3)
    cap_b: Tensor  # (C,3)
    cap_r: Tensor  # (C,)
    box_center: Tensor  # (B,3) palm frame
    box_rot: Tensor  # (B,3,3)
    box_half: Tensor  # (B,3)


def _body_index(name: str) -> int:
    return 0 if name == PALM_BODY else 1 + HAND_BODY_NAMES.index(name)


def read_primitives(model: mujoco.MjModel) -> Primitives:
    """Capsules and boxes (collision only, contype != 0) of a compiled hand model."""
    cb, ca, cbb, cr, bc, brot, bh = [], [], [], [], [], [], []
    for g in range(model.ngeom):
        if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue
        name = model.body(model.geom_bodyid[g]).name
        if name != PALM_BODY and name not in HAND_BODY_NAMES:
            continue
        rot = quat_to_mat(torch.tensor(model.geom_quat[g]))
        pos = torch.tensor(model.geom_pos[g])
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half = float(model.geom_size[g, 1])
            ends = sorted([pos - rot[:, 2] * half, pos + rot[:, 2] * half], key=lambda e: float(e[2]))
            cb.append(_body_index(name))
            ca.append(ends[0])  # proximal end (smaller body z)
            cbb.append(ends[1])  # distal end
            cr.append(float(model.geom_size[g, 0]))
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            bc.append(pos)
            brot.append(rot)
            bh.append(torch.tensor(model.geom_size[g]))
    return Primitives(torch.tensor(cb), torch.stack(ca), torch.stack(cbb), torch.tensor(cr, dtype=torch.float64),
                      torch.stack(bc), torch.stack(brot), torch.stack(bh))


@dataclass
class HumanHand:
    """A compiled demonstrator hand: kinematics (`chain`: EMF fingertip points; `pad_chain`: pad centres)."""

    params: HumanHandParams
    model: mujoco.MjModel
    chain: HandChain
    pad_chain: HandChain
    prims: Primitives

    @classmethod
    def build(cls, params: HumanHandParams) -> "HumanHand":
        model = build_human_spec(params).compile()
        seg = torch.tensor(params.segment_scale, dtype=torch.float64)
        wuji = HandChain.wuji()
        tip = wuji.tip_offset * params.scale * seg[:, 3:4]
        chain = HandChain.from_mjmodel(model, tip_offset=tip)
        prims = read_primitives(model)
        # pad centre = far end of each link4 capsule (body index 4 f + 4)
        pad = torch.stack([prims.cap_b[(prims.cap_body == 4 * f + 4).nonzero()[0, 0]] for f in range(5)])
        pad_chain = HandChain(chain.joint_pos, chain.joint_quat, pad, chain.lower, chain.upper)
        return cls(params, model, chain, pad_chain, prims)

    @property
    def pad_radius(self) -> float:
        return self.params.pad_radius


def body_frames(fk: HandFK, wrist_pos: Tensor, wrist_rot: Tensor) -> tuple[Tensor, Tensor]:
    """World poses of the 21 bodies: pos (N,21,3), rot (N,21,3,3), from palm-frame FK and the wrist pose."""
    n = wrist_pos.shape[0]
    lp = fk.link_pos.reshape(n, 20, 3)
    lr = fk.link_rot.reshape(n, 20, 3, 3)
    pos = torch.cat([wrist_pos[:, None], wrist_pos[:, None] + (wrist_rot[:, None] @ lp[..., None]).squeeze(-1)], 1)
    rot = torch.cat([wrist_rot[:, None], wrist_rot[:, None] @ lr], 1)
    return pos, rot
