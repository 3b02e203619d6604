"""The student's observations on a real or simulated robot, built exactly as `TrackingEnv` builds them.

`StudentObsBuilder(traj_pos (T,3), traj_quat (T,4), ctrl_low, ctrl_high, wrist_fk)` produces per step k
(the robot is at target frame k):
- `student` (1, 736): q (27), q̇ (27), wrist pos (3), wrist quat (4), last action (27), history 8 ×
  (q, q̇, action) oldest first. After reset the history holds (q₀, 0, a₀) and last action a₀ = the
  action that commands q₀ (the env's reset);
- `student_future` (1, 16, 7): target object frames k+2, …, k+32 (clamped to the last), position minus
  the current wrist position, world quaternion (positions shifted by `path_offset`, zero unless set);
- `student_points` (1, P, 3): the cloud (world) minus the current wrist position.
Actions map to joint targets linearly over [ctrl_low, ctrl_high] (the env's absolute action mode).
The wrist pose comes from the robot (sim) or from `wrist_fk(q) -> (pos, quat)` (hardware).
"""

from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np

from dextag.constants import CRITIC_HISTORY, FUTURE_FRAMES, FUTURE_STRIDE, N_ACTIONS
from dextag.deploy.robot import JOINT_NAMES, PointCloud, RobotState

FUTURE_OFFSETS = np.arange(1, FUTURE_FRAMES + 1) * FUTURE_STRIDE  # 2, 4, ..., 32


class MujocoWristFK:
    """Palm pose from the 27 joint angles on the scene model (arm base placement and mount included)."""

    def __init__(self, model: mujoco.MjModel, palm_body: str = "right_palm_link"):
        self.model, self.data = model, mujoco.MjData(model)
        self.qadr = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
                              for j in JOINT_NAMES])
        self.palm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, palm_body)

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.xpos[self.palm].copy(), self.data.xquat[self.palm].copy()


class StudentObsBuilder:
    def __init__(self, traj_pos: np.ndarray, traj_quat: np.ndarray, ctrl_low: np.ndarray, ctrl_high: np.ndarray,
                 wrist_fk: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None):
        self.traj_pos, self.traj_quat = np.asarray(traj_pos, np.float64), np.asarray(traj_quat, np.float64)
        self.low, self.high = np.asarray(ctrl_low, np.float64), np.asarray(ctrl_high, np.float64)
        self.wrist_fk = wrist_fk
        self.history = np.zeros((CRITIC_HISTORY, 3 * N_ACTIONS))
        self.last_action = np.zeros(N_ACTIONS)
        self.pending: np.ndarray | None = None
        self.path_offset = np.zeros(3)  # m, added to the target positions (`deploy.tip_feedback`)

    @property
    def length(self) -> int:
        return len(self.traj_pos)

    def normalise(self, q: np.ndarray) -> np.ndarray:
        return np.clip(2.0 * (q - self.low) / (self.high - self.low) - 1.0, -1.0, 1.0)

    def action_to_target(self, action: np.ndarray) -> np.ndarray:
        a = np.clip(np.nan_to_num(np.asarray(action, np.float64), nan=0.0), -1.0, 1.0)
        return self.low + 0.5 * (a + 1.0) * (self.high - self.low)

    def reset(self, state: RobotState) -> None:
        a0 = self.normalise(state.qpos)
        self.history[:] = np.concatenate([state.qpos, np.zeros(N_ACTIONS), a0])
        self.last_action = a0
        self.pending = None

    def _wrist(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        if state.wrist_pos is not None and state.wrist_quat is not None:
            return state.wrist_pos, state.wrist_quat
        if self.wrist_fk is None:
            raise ValueError("StudentObsBuilder: the robot reports no wrist pose and no wrist_fk was given")
        return self.wrist_fk(state.qpos)

    def build(self, step: int, state: RobotState, cloud: PointCloud | None) -> dict[str, np.ndarray]:
        if self.pending is not None:  # the env pushes (new state, action) after each step
            self.history = np.concatenate([self.history[1:], np.concatenate([state.qpos, state.qvel,
                                                                             self.pending])[None]])
            self.last_action = self.pending
            self.pending = None
        wrist_pos, wrist_quat = self._wrist(state)
        student = np.concatenate([state.qpos, state.qvel, wrist_pos, wrist_quat, self.last_action,
                                  self.history.reshape(-1)])
        idx = np.minimum(step + FUTURE_OFFSETS, self.length - 1)
        future = np.concatenate([self.traj_pos[idx] + self.path_offset - wrist_pos, self.traj_quat[idx]], axis=-1)
        obs = {"student": student[None].astype(np.float32), "student_future": future[None].astype(np.float32)}
        if cloud is not None:
            obs["student_points"] = (cloud.points - wrist_pos)[None].astype(np.float32)
        return obs

    def record(self, state: RobotState, action: np.ndarray) -> None:
        self.pending = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
