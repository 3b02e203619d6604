"""Arm inverse kinematics for a palm pose (damped least squares on the MuJoCo Jacobian).

Used to place the hand in scripted scenes (grasp tests, `dextag scene show --pose`); the retargeter has
its own batched torch IK.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dextag.assets import wuji_constants as W
from dextag.assets import xarm7_constants as X


def palm_ik(model: mujoco.MjModel, target_pos, target_quat, q_arm0=None, q_hand=None, iters: int = 200,
            damping: float = 1e-3, tol: float = 1e-5) -> tuple[np.ndarray, float]:
    """Arm joints (7,) rad putting `right_palm_link` at `target_pos (3,)` m, `target_quat (4,)` wxyz (world).

    Starts from `q_arm0` (default: the home pose); returns (q_arm, final error: position m + rotation rad).
    """
    data = mujoco.MjData(model)
    arm_adr = [model.jnt_qposadr[model.joint(j).id] for j in X.ARM_JOINTS]
    arm_dof = [model.jnt_dofadr[model.joint(j).id] for j in X.ARM_JOINTS]
    lo, hi = model.jnt_range[[model.joint(j).id for j in X.ARM_JOINTS]].T
    data.qpos[arm_adr] = X.HOME_QPOS if q_arm0 is None else q_arm0
    if q_hand is not None:
        data.qpos[[model.jnt_qposadr[model.joint(j).id] for j in W.HAND_JOINTS]] = q_hand
    palm = model.body(W.PALM_BODY).id
    target_pos = np.asarray(target_pos, float)
    target_quat = np.asarray(target_quat, float) / np.linalg.norm(target_quat)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    err = np.zeros(6)
    for _ in range(iters):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err[:3] = target_pos - data.xpos[palm]
        qc = np.zeros(4)
        mujoco.mju_negQuat(qc, data.xquat[palm])
        qe = np.zeros(4)
        mujoco.mju_mulQuat(qe, target_quat, qc)
        mujoco.mju_quat2Vel(err[3:], qe, 1.0)
        if np.linalg.norm(err) < tol:
            break
        mujoco.mj_jacBody(model, data, jp, jr, palm)
        jac = np.vstack([jp, jr])[:, arm_dof]
        dq = jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), err)
        data.qpos[arm_adr] = np.clip(data.qpos[arm_adr] + dq, lo, hi)
    return data.qpos[arm_adr].copy(), float(np.linalg.norm(err[:3]) + np.linalg.norm(err[3:]))
