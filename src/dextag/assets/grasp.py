"""Scripted pinch grasps used by the physical-plausibility test and `dextag scene show --pose grasp`.

A `PinchGrasp` holds thumb and index/middle joint targets at which the thumb pad and the index/middle pads
face each other across the object (found offline by a grid search over the thumb's 4 and the index's 3
flexion joints, pads = distal capsule end spheres). The script: hand pre-shaped open 8 cm above the
object, descend, close past contact (the position servos then squeeze with force ≈ kp x overshoot,
capped by the official efforts), lift `lift_height`, hold. Ring and little stay curled away.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dextag.assets import wuji_constants as W
from dextag.assets.ik import palm_ik

PAD_CENTRE = (-0.00105, 0.0, 0.0215)  # distal capsule end sphere, link4 frame (m)


@dataclass(frozen=True)
class PinchGrasp:
    """Joint targets (rad) of a pinch and the grasp frame. thumb (4,), index = middle (j1, j3, j4)."""

    thumb: tuple[float, float, float, float]
    index: tuple[float, float, float]
    open_delta: float = 0.45  # rad subtracted from the thumb/index flexion joints while approaching
    close_delta: float = 0.35  # rad added past contact: the squeeze
    grasp_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, object frame point the pinch centres on
    axis_world: tuple[float, float, float] = (0.0, 1.0, 0.0)  # pinch line (thumb -> index) in the world
    lift_height: float = 0.12  # m

    def hand_qpos(self, delta: float = 0.0) -> np.ndarray:
        """(20,) rad: the pinch with flexion joints offset by `delta` (negative = more open), clipped."""
        q = np.zeros(20)
        q[0:4] = self.thumb
        q[2:4] += delta
        q[0] += 0.5 * delta
        for f in (2, 3):
            j1, j3, j4 = self.index
            q[(f - 1) * 4:(f - 1) * 4 + 4] = (j1, 0.0, j3 + delta, j4 + delta)
        for f in (4, 5):
            q[(f - 1) * 4:(f - 1) * 4 + 4] = (1.5, 0.0, 1.4, 1.4)
        lo = np.array([W.JOINT_RANGE[j][0] for j in W.HAND_JOINTS])
        hi = np.array([W.JOINT_RANGE[j][1] for j in W.HAND_JOINTS])
        return np.clip(q, lo, hi)


def pinch_frame(model_hand: mujoco.MjModel, q_hand: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Palm-frame pinch midpoint (3,) m, pinch direction u (3,) (thumb pad -> index pad) and an 'up' (3,).

    `up` points from the midpoint towards the palm, orthogonal to u: the grasp keeps it vertical.
    """
    data = mujoco.MjData(model_hand)
    data.qpos[:] = q_hand
    mujoco.mj_kinematics(model_hand, data)
    pads = []
    for f in (1, 2):
        b = model_hand.body(f"right_finger{f}_link4").id
        pads.append(data.xpos[b] + data.xmat[b].reshape(3, 3) @ np.array(PAD_CENTRE))
    mid = (pads[0] + pads[1]) / 2
    u = (pads[1] - pads[0]) / np.linalg.norm(pads[1] - pads[0])
    up = np.array([0.0, 0.0, 0.05]) - mid
    up -= u * (up @ u)
    return mid, u, up / np.linalg.norm(up)


def grasp_palm_pose(model_hand, grasp: PinchGrasp, q_contact: np.ndarray, target_world: np.ndarray):
    """World palm (pos (3,), quat (4,) wxyz) putting the pinch midpoint at `target_world`, pinch along `axis_world`."""
    mid, u, up = pinch_frame(model_hand, q_contact)
    a = np.asarray(grasp.axis_world, float)
    a /= np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    palm_basis = np.column_stack([u, up, np.cross(u, up)])
    world_basis = np.column_stack([a, z, np.cross(a, z)])
    rot = world_basis @ palm_basis.T  # palm -> world
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.ravel())
    return target_world - rot @ mid, quat


@dataclass
class GraspResult:
    t: np.ndarray  # (T,) s
    object_pos: np.ndarray  # (T,3) m world
    rest_pos: np.ndarray  # (3,) m
    hold_start: float  # s, when the lift ended
    ik_error: float


def run_grasp(model: mujoco.MjModel, model_hand: mujoco.MjModel, grasp: PinchGrasp, hold: float = 2.0,
              record_qpos: bool = False) -> tuple[GraspResult, list[np.ndarray]]:
    """Simulate the script on a scene model from keyframe `home`; returns the object track (+ key qpos)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    rest = data.xpos[obj].copy()
    target = rest + data.xmat[obj].reshape(3, 3) @ np.asarray(grasp.grasp_offset)
    q_contact, q_open, q_close = grasp.hand_qpos(), grasp.hand_qpos(-grasp.open_delta), grasp.hand_qpos(grasp.close_delta)
    palm_pos, palm_quat = grasp_palm_pose(model_hand, grasp, q_contact, target)
    up = np.array([0.0, 0.0, 1.0])
    q_pre, e1 = palm_ik(model, palm_pos + 0.08 * up, palm_quat, q_hand=q_open)
    q_grasp, e2 = palm_ik(model, palm_pos, palm_quat, q_arm0=q_pre, q_hand=q_open)
    q_lift, e3 = palm_ik(model, palm_pos + grasp.lift_height * up, palm_quat, q_arm0=q_grasp, q_hand=q_close)
    data.qpos[:7], data.qpos[7:27] = q_pre, q_open
    data.ctrl[:7], data.ctrl[7:] = q_pre, q_open
    dt = model.opt.timestep
    t, track, keys = [], [], []

    def phase(duration, arm0, arm1, hand0, hand1):
        n = max(1, int(round(duration / dt)))
        for i in range(n):
            s = (i + 1) / n
            s = s * s * (3 - 2 * s)
            data.ctrl[:7] = arm0 + (arm1 - arm0) * s
            data.ctrl[7:] = hand0 + (hand1 - hand0) * s
            mujoco.mj_step(model, data)
            t.append(data.time)
            track.append(data.xpos[obj].copy())
        if record_qpos:
            keys.append(data.qpos.copy())

    phase(0.3, q_pre, q_pre, q_open, q_open)
    phase(1.0, q_pre, q_grasp, q_open, q_open)
    phase(0.8, q_grasp, q_grasp, q_open, q_close)
    phase(0.2, q_grasp, q_grasp, q_close, q_close)
    phase(1.0, q_grasp, q_lift, q_close, q_close)
    hold_start = data.time
    phase(hold, q_lift, q_lift, q_close, q_close)
    result = GraspResult(np.array(t), np.array(track), rest, hold_start, max(e1, e2, e3))
    return result, keys
