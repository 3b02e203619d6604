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
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from dextag.constants import OBJECT_POS_LIMIT, OBJECT_ROT_LIMIT_DEG
from dextag.geometry import quat_apply, quat_conj, quat_mul, quat_slerp
from dextag.synth.human_hand import PALM_BODY, HumanHandParams, build_human_spec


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
    squeeze: float = 0.04  # rad: held fingers are commanded this far past the recorded angles, into the object
    squeeze_ramp: float = 0.15  # s: a finger's squeeze builds up over this time once its pad touches the object
    palm_solref: tuple[float, float] = (0.004, 1.0)  # weld of the palm to its mocap target (the recorded wrist)
    noslip_iterations: int = 10  # MuJoCo's post-solver that removes the soft-friction creep
    contact_solref: tuple[float, float] = (0.004, 1.0)  # hand-object; MuJoCo's default-like (0.02, 1) lets the
    # servo-pressed pads sink several mm into a 15 g pen (softness scales with the light object's mass)
    contact_solimp: tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0)
    squeeze_normal: float = 0.5  # weight of the pad's inward normal vs the direction to the other held pads


@dataclass
class ReplayResult:
    pos_error: np.ndarray  # (T,) m
    rot_error_deg: np.ndarray  # (T,) deg
    within: np.ndarray  # (T,) bool
    share_within: float
    passed: bool


def params_from_row(row: np.ndarray) -> HumanHandParams:
    """Inverse of the `human_hand` extras row [scale, skin, pad_radius, 20 segment scales]."""
    seg = tuple(map(tuple, np.asarray(row[3:23]).reshape(5, 4)))
    return HumanHandParams(scale=float(row[0]), segment_scale=seg, skin=float(row[1]), pad_radius=float(row[2]))


def build_replay_model(params: HumanHandParams, object_name: str, cfg: ReplayConfig) -> mujoco.MjModel:
    from dextag.assets import collision
    from dextag.assets.objects import get_object
    from dextag.assets.scene import add_object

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
    floor = spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=(1, 1, 0.01),
                                    friction=(0.8, 0.005, 0.0001))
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


def squeeze_offsets(demo, params: HumanHandParams, cfg: ReplayConfig) -> np.ndarray:
    """(T,20) joint offsets that press each held finger's pad into the object (grip effort, not motion).

    For finger f held at frame t: delta_f = w_f(t) squeeze unit(J_f^T d_f), d_f = unit(c - p_f) + squeeze_normal (-n_f),
    c the centroid of the held pads p (the fingers close on each other, internal force), n the object's outward
    normal at the pad; w_f ramps from 0 to 1 over `squeeze_ramp` s after the recorded pad touches the object (a
    finger that arrives first does not shove the object away before the others close).
    """
    from dextag.assets.objects import get_object
    from dextag.geometry import quat_to_mat
    from dextag.synth.grasp import _sdf_and_normal
    from dextag.synth.human_hand import HumanHand
    from dextag.synth.object_geom import ObjectGeom

    ex = demo.extras
    held = np.asarray(ex.get("held", ex["true_contact"])).astype(bool)
    hand = HumanHand.build(params)
    obj = ObjectGeom.from_spec(demo.object, get_object(demo.object))
    q = torch.as_tensor(np.asarray(ex["true_hand_q"]), dtype=torch.float64)
    wr = quat_to_mat(torch.as_tensor(np.asarray(ex["true_wrist_quat"])))
    orr = quat_to_mat(torch.as_tensor(np.asarray(ex["true_object_quat"])))
    rel_r = wr.transpose(1, 2) @ orr
    rel_p = (wr.transpose(1, 2) @ (torch.as_tensor(np.asarray(ex["true_object_pos"]))
                                   - torch.as_tensor(np.asarray(ex["true_wrist_pos"])))[..., None]).squeeze(-1)
    fk = hand.pad_chain.fk(q)
    jac = hand.pad_chain.tip_jacobian(fk)  # (T,5,3,4)
    _, nrm = _sdf_and_normal(obj, (fk.tip_pos - rel_p[:, None]) @ rel_r)
    n_palm = nrm @ rel_r.transpose(1, 2)  # (T,5,3)
    h = torch.as_tensor(held, dtype=torch.float64)
    centre = (fk.tip_pos * h[..., None]).sum(1) / h.sum(1, keepdim=True).clamp_min(1.0)  # (T,3)
    to_c = centre[:, None] - fk.tip_pos
    to_c = to_c / to_c.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    push = to_c + cfg.squeeze_normal * (-n_palm)
    d = (jac.transpose(-1, -2) @ push[..., None]).squeeze(-1)  # (T,5,4)
    d = d / d.norm(dim=-1, keepdim=True).clamp_min(1e-9) * cfg.squeeze
    return (d * torch.as_tensor(_ramp(held & np.asarray(ex["true_contact"]).astype(bool), cfg.squeeze_ramp * demo.fps))[..., None]).reshape(len(q), 20).numpy()


def _ramp(on: np.ndarray, frames: float) -> np.ndarray:
    """(T,5) bool -> weights that rise linearly over `frames` frames after each switch-on, 0 when off."""
    w = np.zeros(on.shape)
    step = 1.0 / max(frames, 1.0)
    for t in range(len(on)):
        w[t] = np.where(on[t], np.minimum((w[t - 1] if t else 0.0) + step, 1.0), 0.0)
    return w


def replay(demo, cfg: ReplayConfig = ReplayConfig()) -> ReplayResult:
    """Replay one synthetic demo (needs the true_* and human_hand extras)."""
    from dextag.assets.objects import get_object

    ex = demo.extras
    missing = [k for k in ("human_hand", "true_hand_q", "true_wrist_pos", "true_wrist_quat", "true_object_pos",
                           "true_object_quat") if k not in ex]
    if missing:
        from dextag.errors import DextagError

        raise DextagError(f"{demo.demo_id}: expected synthetic ground truth in extras, missing {', '.join(missing)}")
    params = params_from_row(ex["human_hand"][0])
    model = build_replay_model(params, demo.object, cfg)
    data = mujoco.MjData(model)
    wp, wq = np.asarray(ex["true_wrist_pos"]), np.asarray(ex["true_wrist_quat"])
    wq = wq / np.linalg.norm(wq, axis=1, keepdims=True)
    q = np.asarray(ex["true_hand_q"])
    q_cmd = q + squeeze_offsets(demo, params, cfg)
    op, oq = np.asarray(ex["true_object_pos"]), np.asarray(ex["true_object_quat"])
    oq = oq / np.linalg.norm(oq, axis=1, keepdims=True)
    jadr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object_free")]
    hadr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "palm_free")]
    fadr = model.jnt_qposadr[model.actuator_trnid[:, 0]]  # the 20 finger joints, actuator order
    data.qpos[fadr] = q[0]
    data.qpos[hadr:hadr + 3], data.qpos[hadr + 3:hadr + 7] = wp[0], wq[0]
    data.qpos[jadr:jadr + 3] = op[0]
    data.qpos[jadr + 3:jadr + 7] = oq[0]
    data.mocap_pos[0], data.mocap_quat[0] = wp[0], wq[0]
    data.ctrl[:] = q[0]
    mujoco.mj_forward(model, data)
    T = len(q)
    dt_frame = 1.0 / demo.fps
    sub = max(int(round(dt_frame / model.opt.timestep)), 1)
    sim_p, sim_q = np.zeros((T, 3)), np.zeros((T, 4))
    sim_p[0], sim_q[0] = op[0], oq[0]
    u = torch.arange(1, sub + 1, dtype=torch.float64) / sub  # substep fractions
    for k in range(1, T):
        quats = quat_slerp(torch.as_tensor(wq[k - 1]).expand(sub, 4), torch.as_tensor(wq[k]).expand(sub, 4), u).numpy()
        for s in range(sub):
            a = float(u[s])
            data.mocap_pos[0] = (1 - a) * wp[k - 1] + a * wp[k]
            data.mocap_quat[0] = quats[s]
            data.ctrl[:] = (1 - a) * q_cmd[k - 1] + a * q_cmd[k]
            mujoco.mj_step(model, data)
        sim_p[k] = data.qpos[jadr:jadr + 3]
        sim_q[k] = data.qpos[jadr + 3:jadr + 7]
    pos_err = np.linalg.norm(sim_p - op, axis=1)
    rot_err = rotation_error_deg(sim_q, oq, get_object(demo.object).symmetry_axis)
    within = (pos_err <= OBJECT_POS_LIMIT) & (rot_err <= OBJECT_ROT_LIMIT_DEG)
    share = float(within.mean())
    return ReplayResult(pos_err, rot_err, within, share, share >= cfg.min_frame_share)
