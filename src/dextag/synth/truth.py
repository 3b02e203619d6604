"""The ground truth of one synthetic demonstration and the physics checks of a plan (`synth.generate`).

`derive_truth` turns a `TrueMotion` into contacts, gaps, penetration, the object's clearance and the glove forces;
`simulate_plan` drives the human hand along a plan in MuJoCo (`replay.simulate`); `rejection` and
`replays_consistently` decide whether the simulated demonstration is a clean one.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import torch

from dextag.data.validate import FINGER_ORDER_TOL, fingertips_in_order
from dextag.geometry import mat_to_quat, quat_to_mat
from dextag.synth.config import SynthConfig
from dextag.synth.glove import GloveSensor
from dextag.synth.grasp import HandGeometry, finger_of_body, hand_object_gaps
from dextag.synth.human_hand import HumanHand
from dextag.synth.motion import TrueMotion
from dextag.synth.object_geom import ObjectGeom
from dextag.synth.replay import HandMotion, ReplayResult, object_errors, simulate

CONTACT_GAP = 0.0005  # m: a hand part touches the object when its surface gap is below this
LIFTED_CLEARANCE = 0.002  # m: an object whose lowest point is this far above the table is off it


@dataclass
class Truth:
    """The true demo at `fps` plus its derived contacts (all numpy)."""

    motion: TrueMotion
    tip_pos: np.ndarray  # (T,5,3) wrist frame (EMF point)
    tip_quat: np.ndarray  # (T,5,4)
    wrist_quat: np.ndarray  # (T,4)
    object_quat: np.ndarray  # (T,4)
    contact: np.ndarray  # (T,5) distal pad touches
    finger_contact: np.ndarray  # (T,5) any link touches
    palm_contact: np.ndarray  # (T,)
    tip_gap: np.ndarray  # (T,5) m
    max_penetration: np.ndarray  # (T,) m
    object_clearance: np.ndarray  # (T,) m: the object's lowest surface point above the table (z = 0)
    force: np.ndarray  # (T,24,32) N per pixel


def part_gaps(hand: HumanHand, geom: HandGeometry, obj: ObjectGeom, m: TrueMotion):
    """Surface gaps (m, < 0 inside) per frame: any link of each finger (T,5), its distal pad (T,5), the palm (T,),
    and the deepest penetration of any part (T,) (>= 0)."""
    cap_gap, palm_gap = hand_object_gaps(hand, geom, obj, torch.as_tensor(m.q), torch.as_tensor(m.wrist_pos),
                                         torch.as_tensor(m.wrist_rot), torch.as_tensor(m.object_pos),
                                         torch.as_tensor(m.object_rot))
    fingers = finger_of_body(geom.cap_body)
    distal = (geom.cap_body - 1) % 4 == 3
    per = torch.stack([cap_gap[:, fingers == f].amin(1) for f in range(5)], 1)
    tip = torch.stack([cap_gap[:, (fingers == f) & distal].amin(1) for f in range(5)], 1)
    pen = torch.maximum(-cap_gap.amin(1), -palm_gap.amin(1)).clamp_min(0.0)
    return per, tip, palm_gap.amin(1), pen


def derive_truth(hand: HumanHand, geom: HandGeometry, obj: ObjectGeom, m: TrueMotion, glove: GloveSensor) -> Truth:
    q = torch.as_tensor(m.q)
    wp, wr = torch.as_tensor(m.wrist_pos), torch.as_tensor(m.wrist_rot)
    op, orr = torch.as_tensor(m.object_pos), torch.as_tensor(m.object_rot)
    fk = hand.chain.fk(q)
    per, tip, palm, pen = part_gaps(hand, geom, obj, m)
    return Truth(m, fk.tip_pos.numpy(), fk.tip_quat.numpy(), mat_to_quat(wr).numpy(), mat_to_quat(orr).numpy(),
                 (tip < CONTACT_GAP).numpy(), (per < CONTACT_GAP).numpy(), (palm < CONTACT_GAP).numpy(),
                 tip.numpy(), pen.numpy(), object_clearance(obj, m), glove.forces(hand, obj, q, wp, wr, op, orr))


def object_clearance(obj: ObjectGeom, m: TrueMotion) -> np.ndarray:
    """(T,) height of the object's lowest surface sample above the table; about 0 while it rests on it."""
    low = (obj.cached_samples().numpy() @ m.object_rot.transpose(0, 2, 1))[..., 2].min(1)
    return m.object_pos[:, 2] + low


def max_off_frames(n_frames: int, min_share: float) -> int:
    """The most frames outside the limits a run of `n_frames` may have and still keep `min_share` of them within."""
    return n_frames - math.ceil(min_share * n_frames - 1e-9)


def simulate_plan(plan: TrueMotion, hand: HumanHand, geom: HandGeometry, obj: ObjectGeom, cfg: SynthConfig,
                  stop_early: bool = False) -> tuple[TrueMotion, ReplayResult]:
    """The plan as it happens in physics, and how far the simulated object stays from the planned one.
    `stop_early`: stop simulating once the plan can no longer pass (the trace is then only good for rejecting it)."""
    _, tip, _, _ = part_gaps(hand, geom, obj, plan)
    intent = HandMotion(plan.fps, plan.q, plan.wrist_pos, mat_to_quat(torch.as_tensor(plan.wrist_rot)).numpy(),
                        plan.object_pos, mat_to_quat(torch.as_tensor(plan.object_rot)).numpy(), plan.held,
                        (tip < CONTACT_GAP).numpy())
    limit = max_off_frames(len(plan.q), 1.0 - cfg.max_off_plan_share) if stop_early else None
    trace = simulate(intent, hand.params, obj.name, cfg.sim, max_off_frames=limit)
    on_plan = object_errors(trace.object_pos, trace.object_quat, intent.object_pos, intent.object_quat, obj.name,
                            1.0 - cfg.max_off_plan_share)
    physical = dataclasses.replace(
        plan, q=trace.hand_q, wrist_pos=trace.palm_pos, wrist_rot=quat_to_mat(torch.as_tensor(trace.palm_quat)).numpy(),
        object_pos=trace.object_pos, object_rot=quat_to_mat(torch.as_tensor(trace.object_quat)).numpy())
    return physical, on_plan


def recorded_motion(truth: Truth) -> HandMotion:
    """What the consistency replay reads back from this demo's truth extras."""
    m = truth.motion
    return HandMotion(m.fps, m.q, m.wrist_pos, truth.wrist_quat, m.object_pos, truth.object_quat, m.held,
                      truth.contact)


def replays_consistently(truth: Truth, hand: HumanHand, obj: ObjectGeom, cfg: SynthConfig) -> bool:
    """The consistency replay on the recorded truth: the hand driven along it, the object free, keeps the object
    within the paper limits of its recorded pose (the replay infers the grip from the recorded joints + squeeze,
    the generation had the plan's; a grip that held in generation can be too weak on replay)."""
    motion = recorded_motion(truth)
    trace = simulate(motion, hand.params, obj.name, cfg.sim,
                     max_off_frames=max_off_frames(len(motion.q), cfg.sim.min_frame_share))
    return object_errors(trace.object_pos, trace.object_quat, motion.object_pos, motion.object_quat, obj.name,
                         cfg.sim.min_frame_share).passed


def rejection(on_plan: ReplayResult, truth: Truth, cfg: SynthConfig) -> str | None:
    """Why a simulated plan is a failed demonstration (None: it is not): the object left the plan, a hand part
    went deeper than `max_penetration`, the object never cleared the table by `min_lift`, an object off the table
    was touched by < 2 hand parts (dropped), or the object pushed one fingertip across its neighbour."""
    if not on_plan.passed:
        return "off_plan"
    if truth.object_clearance.max() < cfg.min_lift:  # a plan whose object never leaves the table stays "on plan"
        return "not_lifted"
    if truth.max_penetration.max() > cfg.max_penetration:
        return "penetration"
    lifted = truth.object_clearance > LIFTED_CLEARANCE
    if ((truth.finger_contact.sum(1) + truth.palm_contact)[lifted] < 2).any():
        return "unsupported"
    # the human model's fingers do not collide with each other: an object can push one across its neighbour, a
    # recording the importer rejects (validate.fingertips_in_order); half the tolerance leaves room for EMF noise
    if not fingertips_in_order(truth.tip_pos, FINGER_ORDER_TOL / 2):
        return "crossed_fingers"
    return None
