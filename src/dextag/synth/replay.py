"""Physical-consistency replay of a synthetic demo in MuJoCo.

The demonstrator's hand (`human_hand.build_human_spec`) is driven along the recorded motion: the palm is a
free body welded to a mocap target that follows the true wrist pose (interpolated every physics step; a
mocap body itself has no velocity, so friction of a mocap-carried hand cannot carry an object), the 20
finger joints are position servos on the true joint angles (human-strength gains) plus a grip squeeze of
the held fingers (`squeeze_offsets`). The object starts at its recorded pose and is free; the table is a
plane at z = 0. MuJoCo's noslip post-solver is on: without it the soft friction cones let held objects
creep out of the grasp (10 clean pen demos, seed 1: 8 pass with it, 0 without). Per frame the object's position and rotation error against the
recorded object pose is measured (rotation about a symmetric object's axis ignored), and a demo passes
when at least `min_frame_share` of its frames are within the paper's termination limits
(`OBJECT_POS_LIMIT`, `OBJECT_ROT_LIMIT_DEG`).

`simulate(motion, params, object_name, cfg)` is the one stepping loop: `replay` runs it on a demo's recorded
truth, `synth.generate` on a kinematic plan (physics-in-the-loop generation records its `SimTrace`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from dextag.assets import collision
from dextag.assets.objects import get_object
from dextag.assets.scene import add_object
from dextag.constants import OBJECT_POS_LIMIT, OBJECT_ROT_LIMIT_DEG
from dextag.errors import DextagError
from dextag.geometry import quat_apply, quat_conj, quat_mul, quat_slerp, quat_to_mat
from dextag.synth.grasp import _sdf_and_normal
from dextag.synth.human_hand import PALM_BODY, HumanHand, HumanHandParams, build_human_spec
from dextag.synth.object_geom import ObjectGeom


PALM_TARGET = "palm_target"


@dataclass(frozen=True)
class ReplayConfig:
    timestep: float = 0.002
    finger_kp: float = 8.0  # N m / rad (human-strength servo)
    finger_kv: float = 0.25
    finger_force: float = 2.5  # N m
    friction: tuple[float, float, float] = (1.2, 0.01, 0.0002)  # skin: sliding, torsional (m), rolling (m)
    condim: int = 4  # 6: the pad's contact patch also resists rolling
    min_frame_share: float = 0.8  # of frames within the limits for a demo to pass
    squeeze: float = 0.12  # rad: held fingers are commanded this far past the recorded angles, into the object
    # (0.04 held the kinematic plans' pen, whose pads sat 1.5 mm inside it; on physically generated demos, whose
    # recorded pads sit on the surface, it let the hammer slip on replay in 7 of 8 accepted demos, seed 1)
    squeeze_ramp: float = 0.15  # s: a finger's squeeze builds up over this time once its pad touches the object
    palm_solref: tuple[float, float] = (0.004, 1.0)  # weld of the palm to its mocap target (the recorded wrist)
    noslip_iterations: int = 10  # MuJoCo's post-solver that removes the soft-friction creep
    contact_solref: tuple[float, float] = (0.004, 1.0)  # hand-object; MuJoCo's default-like (0.02, 1) lets the
    # servo-pressed pads sink several mm into a 15 g pen (softness scales with the light object's mass)
    contact_solimp: tuple[float, ...] = (0.95, 0.99, 0.001, 0.5, 2.0)  # dmax 0.95 let a hand pressing a resting pen
    # sink 3-4.6 mm into it and it 4 mm into the table (generated pen demos, seed 1; 1.2-1.6 mm at 0.99)
    squeeze_normal: float = 0.5  # weight of the pad's inward normal vs the direction to the other held pads


@dataclass
class HandMotion:
    """What the physics drives the hand along (per frame at `fps`, world frame, numpy)."""

    fps: float
    q: np.ndarray  # (T,20) human finger joints
    wrist_pos: np.ndarray  # (T,3)
    wrist_quat: np.ndarray  # (T,4) unit
    object_pos: np.ndarray  # (T,3) the object's pose to start from (frame 0) and to compare with
    object_quat: np.ndarray  # (T,4) unit
    held: np.ndarray  # (T,5) bool: fingers meant to hold the object
    pad_contact: np.ndarray  # (T,5) bool: pads touching the object (starts each finger's squeeze ramp)

    @classmethod
    def from_demo(cls, demo) -> "HandMotion":
        ex = demo.extras
        missing = [k for k in ("human_hand", "true_hand_q", "true_wrist_pos", "true_wrist_quat", "true_object_pos",
                               "true_object_quat") if k not in ex]
        if missing:
            raise DextagError(f"{demo.demo_id}: expected synthetic ground truth in extras, missing {', '.join(missing)}")
        contact = np.asarray(ex["true_contact"]).astype(bool)
        return cls(float(demo.fps), np.asarray(ex["true_hand_q"], dtype=np.float64),
                   np.asarray(ex["true_wrist_pos"], dtype=np.float64), _unit(ex["true_wrist_quat"]),
                   np.asarray(ex["true_object_pos"], dtype=np.float64), _unit(ex["true_object_quat"]),
                   np.asarray(ex.get("held", contact)).astype(bool), contact)


@dataclass
class SimTrace:
    """The simulated demo, per frame: the free object, the finger joints, the palm (welded to the wrist path)."""

    object_pos: np.ndarray  # (T,3)
    object_quat: np.ndarray  # (T,4)
    hand_q: np.ndarray  # (T,20)
    palm_pos: np.ndarray  # (T,3)
    palm_quat: np.ndarray  # (T,4)
    stopped_at: int | None = None  # `simulate(max_off_frames=...)` stopped before this frame (None: ran to the end)


@dataclass
class ReplayResult:
    pos_error: np.ndarray  # (T,) m
    rot_error_deg: np.ndarray  # (T,) deg
    within: np.ndarray  # (T,) bool
    share_within: float
    passed: bool


def _unit(quat) -> np.ndarray:
    q = np.asarray(quat, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def params_from_row(row: np.ndarray) -> HumanHandParams:
    """Inverse of the `human_hand` extras row [scale, skin, pad_radius, 20 segment scales]."""
    seg = tuple(map(tuple, np.asarray(row[3:23]).reshape(5, 4)))
    return HumanHandParams(scale=float(row[0]), segment_scale=seg, skin=float(row[1]), pad_radius=float(row[2]))


def build_replay_model(params: HumanHandParams, object_name: str, cfg: ReplayConfig) -> mujoco.MjModel:
    spec = build_human_spec(params)
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.noslip_iterations = cfg.noslip_iterations
    # the palm is a free body welded to a mocap target: a mocap body itself has no velocity in MuJoCo, so the
    # contacts of a mocap-carried hand see motionless fingers and friction cannot carry the object along
    palm = spec.body(PALM_BODY)
    palm.add_freejoint(name="palm_free")
    spec.worldbody.add_body(name=PALM_TARGET, mocap=True)
    weld = spec.add_equality(name="palm_weld", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                             name1=PALM_TARGET, name2=PALM_BODY, solref=cfg.palm_solref)
    weld.data = np.array([0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0], dtype=np.float64)[: len(weld.data)]
    for g in spec.geoms:
        if g.contype or g.conaffinity:
            g.friction = cfg.friction
            g.condim = cfg.condim
            g.conaffinity = collision.TABLE | collision.OBJECT  # soft human fingers may press on each other
            g.solref, g.solimp = cfg.contact_solref, cfg.contact_solimp
    for act in spec.actuators:
        act.set_to_position(kp=cfg.finger_kp, kv=cfg.finger_kv)
        act.forcerange = (-cfg.finger_force, cfg.finger_force)
    for j in spec.joints:
        j.actfrcrange = (-cfg.finger_force, cfg.finger_force)
    # the table as stiff as the hand-object contacts: with MuJoCo's default softness a hand pressing on a resting
    # 15 g pen sinks it 5 mm into the table (the object's and the table's solref are averaged)
    floor = spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=(1, 1, 0.01),
                                    friction=(0.8, 0.005, 0.0001), solref=cfg.contact_solref,
                                    solimp=cfg.contact_solimp)
    collision.set_group(floor, "table")
    add_object(spec, get_object(object_name), (0.0, 0.0, 0.1), (1.0, 0.0, 0.0, 0.0), solref=cfg.contact_solref,
               solimp=cfg.contact_solimp)
    return spec.compile()


def rotation_error_deg(q_sim: np.ndarray, q_ref: np.ndarray, symmetry_axis) -> np.ndarray:
    """Angle (deg) between object orientations; about `symmetry_axis` (object frame) ignored if given."""
    a, b = torch.as_tensor(q_sim), torch.as_tensor(q_ref)
    if symmetry_axis is None:
        rel = quat_mul(quat_conj(b), a)
        return np.degrees(2 * np.arccos(np.clip(np.abs(rel[:, 0].numpy()), 0, 1)))
    ax = torch.as_tensor(np.asarray(symmetry_axis, dtype=np.float64)).expand(len(a), 3)
    da, db = quat_apply(a, ax), quat_apply(b, ax)
    return np.degrees(np.arccos(np.clip((da * db).sum(-1).numpy(), -1, 1)))


def squeeze_offsets(motion: HandMotion, params: HumanHandParams, object_name: str, cfg: ReplayConfig) -> np.ndarray:
    """(T,20) joint offsets that press each held finger's pad into the object (grip effort, not motion).

    For finger f held at frame t: delta_f = w_f(t) squeeze unit(J_f^T d_f), d_f = unit(c - p_f) + squeeze_normal (-n_f)
    (the object's `ObjectSpec.squeeze_normal` where it sets one),
    c the centroid of the held pads p (the fingers close on each other, internal force), n the object's outward
    normal at the pad; w_f ramps from 0 to 1 over `squeeze_ramp` s after the pad first touches the object while held
    (a finger that arrives first does not shove the object away before the others close).
    """
    hand = HumanHand.build(params)
    spec = get_object(object_name)
    obj = ObjectGeom.from_spec(object_name, spec)
    q = torch.as_tensor(motion.q, dtype=torch.float64)
    wr = quat_to_mat(torch.as_tensor(motion.wrist_quat))
    orr = quat_to_mat(torch.as_tensor(motion.object_quat))
    rel_r = wr.transpose(1, 2) @ orr
    rel_p = (wr.transpose(1, 2) @ (torch.as_tensor(motion.object_pos)
                                   - torch.as_tensor(motion.wrist_pos))[..., None]).squeeze(-1)
    fk = hand.pad_chain.fk(q)
    jac = hand.pad_chain.tip_jacobian(fk)  # (T,5,3,4)
    _, nrm = _sdf_and_normal(obj, (fk.tip_pos - rel_p[:, None]) @ rel_r)
    n_palm = nrm @ rel_r.transpose(1, 2)  # (T,5,3)
    h = torch.as_tensor(motion.held, dtype=torch.float64)
    centre = (fk.tip_pos * h[..., None]).sum(1) / h.sum(1, keepdim=True).clamp_min(1.0)  # (T,3)
    to_c = centre[:, None] - fk.tip_pos
    to_c = to_c / to_c.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    push = to_c + (cfg.squeeze_normal if spec.squeeze_normal is None else spec.squeeze_normal) * (-n_palm)
    d = (jac.transpose(-1, -2) @ push[..., None]).squeeze(-1)  # (T,5,4)
    d = d / d.norm(dim=-1, keepdim=True).clamp_min(1e-9) * cfg.squeeze
    ramp = _ramp(_latched(motion.held, motion.pad_contact), cfg.squeeze_ramp * motion.fps)
    return (d * torch.as_tensor(ramp)[..., None]).reshape(len(q), 20).numpy()


def _latched(held: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """(T,5) bool: the finger is held and its pad has touched the object since the hold began. A simulated pad's
    gap flickers about the contact threshold; the grip effort must not restart its ramp each time it does."""
    on = np.zeros(held.shape, bool)
    for t in range(len(held)):
        on[t] = held[t] & (contact[t] | (on[t - 1] if t else False))
    return on


def _ramp(on: np.ndarray, frames: float) -> np.ndarray:
    """(T,5) bool -> weights that rise linearly over `frames` frames after each switch-on, 0 when off."""
    w = np.zeros(on.shape)
    step = 1.0 / max(frames, 1.0)
    for t in range(len(on)):
        w[t] = np.where(on[t], np.minimum((w[t - 1] if t else 0.0) + step, 1.0), 0.0)
    return w


def simulate(motion: HandMotion, params: HumanHandParams, object_name: str, cfg: ReplayConfig = ReplayConfig(),
             max_off_frames: int | None = None, check_every: int = 25) -> SimTrace:
    """Drive the hand along `motion` (palm weld target, finger servos + squeeze), the object free from its frame-0
    pose; record every frame. Targets are interpolated linearly (slerp for the wrist) over the physics substeps.

    `max_off_frames`: stop early (checked every `check_every` frames) once more than this many frames had the object
    outside the paper's limits of `motion`'s object pose; the result can then no longer pass, and the frames not
    simulated are left at the last simulated state (`SimTrace.stopped_at` says where it stopped)."""
    model = build_replay_model(params, object_name, cfg)
    data = mujoco.MjData(model)
    wp, wq, q = motion.wrist_pos, motion.wrist_quat, motion.q
    q_cmd = q + squeeze_offsets(motion, params, object_name, cfg)
    jadr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object_free")]
    hadr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "palm_free")]
    fadr = model.jnt_qposadr[model.actuator_trnid[:, 0]]  # the 20 finger joints, actuator order
    data.qpos[fadr] = q[0]
    data.qpos[hadr:hadr + 3], data.qpos[hadr + 3:hadr + 7] = wp[0], wq[0]
    data.qpos[jadr:jadr + 3] = motion.object_pos[0]
    data.qpos[jadr + 3:jadr + 7] = motion.object_quat[0]
    data.mocap_pos[0], data.mocap_quat[0] = wp[0], wq[0]
    data.ctrl[:] = q[0]
    mujoco.mj_forward(model, data)
    T = len(q)
    sub = max(int(round(1.0 / motion.fps / model.opt.timestep)), 1)
    trace = SimTrace(np.zeros((T, 3)), np.zeros((T, 4)), np.zeros((T, 20)), np.zeros((T, 3)), np.zeros((T, 4)))

    def record(k: int) -> None:
        trace.object_pos[k], trace.object_quat[k] = data.qpos[jadr:jadr + 3], data.qpos[jadr + 3:jadr + 7]
        trace.palm_pos[k], trace.palm_quat[k] = data.qpos[hadr:hadr + 3], data.qpos[hadr + 3:hadr + 7]
        trace.hand_q[k] = data.qpos[fadr]

    record(0)
    u = torch.arange(1, sub + 1, dtype=torch.float64) / sub  # substep fractions
    # every substep's wrist orientation in one batched slerp ((T-1) x sub): per-frame calls cost ~10 % of a demo
    quats = quat_slerp(torch.as_tensor(wq[:-1])[:, None].expand(T - 1, sub, 4),
                       torch.as_tensor(wq[1:])[:, None].expand(T - 1, sub, 4), u.expand(T - 1, sub)).numpy()
    fractions = u.numpy()
    for k in range(1, T):
        for s in range(sub):
            a = fractions[s]
            data.mocap_pos[0] = (1 - a) * wp[k - 1] + a * wp[k]
            data.mocap_quat[0] = quats[k - 1, s]
            data.ctrl[:] = (1 - a) * q_cmd[k - 1] + a * q_cmd[k]
            mujoco.mj_step(model, data)
        record(k)
        if max_off_frames is not None and (k % check_every == 0) and k < T - 1:
            done = object_errors(trace.object_pos[:k + 1], _unit(trace.object_quat[:k + 1]), motion.object_pos[:k + 1],
                                 motion.object_quat[:k + 1], object_name, 0.0)
            if int((~done.within).sum()) > max_off_frames:
                for arr in (trace.object_pos, trace.object_quat, trace.hand_q, trace.palm_pos, trace.palm_quat):
                    arr[k + 1:] = arr[k]
                trace.stopped_at = k + 1
                break
    trace.object_quat[:], trace.palm_quat[:] = _unit(trace.object_quat), _unit(trace.palm_quat)
    return trace


def object_errors(sim_pos: np.ndarray, sim_quat: np.ndarray, ref_pos: np.ndarray, ref_quat: np.ndarray,
                  object_name: str, min_frame_share: float) -> ReplayResult:
    """Per-frame object error of a simulation against a reference pose, judged by the paper's limits."""
    pos_err = np.linalg.norm(sim_pos - ref_pos, axis=1)
    rot_err = rotation_error_deg(sim_quat, ref_quat, get_object(object_name).symmetry_axis)
    within = (pos_err <= OBJECT_POS_LIMIT) & (rot_err <= OBJECT_ROT_LIMIT_DEG)
    share = float(within.mean())
    return ReplayResult(pos_err, rot_err, within, share, share >= min_frame_share)


def replay(demo, cfg: ReplayConfig = ReplayConfig()) -> ReplayResult:
    """Replay one synthetic demo (needs the true_* and human_hand extras)."""
    motion = HandMotion.from_demo(demo)
    trace = simulate(motion, params_from_row(demo.extras["human_hand"][0]), demo.object, cfg)
    return object_errors(trace.object_pos, trace.object_quat, motion.object_pos, motion.object_quat, demo.object,
                         cfg.min_frame_share)
