"""Where a sim attempt starts the robot: the `home` keyframe, or where a demonstration started, relative to
the object.

A student is trained from the first frames of retargeted demonstrations (and states along them), so its
approach starts with the palm placed by a human relative to the object. `demo_relative_start` puts the
palm in the same pose relative to the target's start object pose: it picks the reference whose first
object orientation is closest to the target's, carries that reference's frame-0 palm pose over by the
rigid motion between the two object poses, and solves the arm IK for it (hand joints as in the reference).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import torch

from dextag.assets import wuji_constants as W
from dextag.assets import xarm7_constants as X
from dextag.assets.ik import palm_ik
from dextag.data.store import open_dataset
from dextag.errors import DextagError
from dextag.geometry import quat_angle, quat_apply, quat_conj, quat_mul

IK_TOLERANCE = 0.01  # position m + rotation rad: a start further from the demo's palm pose is refused


def _t(x) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x, np.float64))


def palm_pose(model: mujoco.MjModel, q_arm: np.ndarray, q_hand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World palm position (3,) and quaternion (4,) wxyz for arm and hand joints (forward kinematics)."""
    data = mujoco.MjData(model)
    for names, q in ((X.ARM_JOINTS, q_arm), (W.HAND_JOINTS, q_hand)):
        data.qpos[[model.jnt_qposadr[model.joint(j).id] for j in names]] = q
    mujoco.mj_kinematics(model, data)
    body = model.body(W.PALM_BODY).id
    return data.xpos[body].copy(), data.xquat[body].copy()


def demo_relative_start(model: mujoco.MjModel, object_pos, object_quat, refs_path: Path,
                        demo_id: str | None = None) -> tuple[np.ndarray, str]:
    """(27,) arm + hand joints that place the palm relative to the object (`object_pos` (3,), `object_quat`
    (4,) wxyz, world) as the closest-oriented reference of `refs_path` (or the reference `demo_id`) did at its
    first frame; and that reference's id."""
    ds = open_dataset(refs_path)
    if demo_id is not None and demo_id not in ds.demo_ids:
        raise DextagError(f"{refs_path}:{demo_id}: expected a demo id of the references, found none such")
    best = None
    for demo_id in [demo_id] if demo_id is not None else ds.demo_ids:
        d = ds.load(demo_id)
        if not d.is_reference:
            raise DextagError(f"{refs_path}:{demo_id}:arm_qpos: expected retargeted references (`dextag retarget`), "
                              f"found none")
        angle = float(quat_angle(_t(d.object_quat[0]), _t(object_quat)))
        if best is None or angle < best[0]:
            best = (angle, demo_id, d)
    if best is None:
        raise DextagError(f"{refs_path}: expected at least one reference demo, found none")
    _, demo_id, d = best
    q_arm, q_hand = d.arm_qpos[0], d.hand_qpos[0]
    palm_pos, palm_quat = palm_pose(model, q_arm, q_hand)
    motion = quat_mul(_t(object_quat), quat_conj(_t(d.object_quat[0])))  # reference object -> target object
    pos = _t(object_pos) + quat_apply(motion, _t(palm_pos) - _t(d.object_pos[0]))
    quat = quat_mul(motion, _t(palm_quat))
    arm, err = palm_ik(model, pos.numpy(), quat.numpy(), q_arm0=q_arm, q_hand=q_hand)
    if err > IK_TOLERANCE:
        raise DextagError(f"{refs_path}:{demo_id}: expected the arm to reach the demo's start palm pose at the "
                          f"target, found an IK error of {err:.3f} (m + rad)")
    return np.concatenate([arm, q_hand]), demo_id
