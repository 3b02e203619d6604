"""`SimRobot`: the `Robot` interface on a MuJoCo scene, for sim-in-the-loop tests of the deploy runtime.

Injectable imperfections (`SimRobotConfig`): command latency (whole control periods), Gaussian noise on
joint readings, and an initial-placement offset of the object (xy in m, yaw in rad) — the paper's
manual-placement error. Each `send` advances the physics by one control period
(`substeps` × timestep); the robot's clock is the simulation time, so the loop runs with
`clock=robot.time` and no sleeping. `SimPointCloud` is the matching point-cloud provider (ray-cast
wrist camera, `dextag.sensors.camera`).
"""

from __future__ import annotations

import collections
import copy
from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from dextag.assets.scene import sync_act
from dextag.constants import CONTROL_SUBSTEPS
from dextag.deploy.robot import JOINT_NAMES, N_JOINTS, PointCloud, RobotState
from dextag.sensors.camera import WristCamera, WristCameraConfig, to_point_cloud


@dataclass(frozen=True)
class SimRobotConfig:
    substeps: int = CONTROL_SUBSTEPS
    latency_steps: int = 0  # a command takes effect this many control periods after `send`
    joint_noise_std: float = 0.0  # rad on qpos readings (qvel: 10x)
    placement_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # dx m, dy m, dyaw rad of the object start
    seed: int = 0
    palm_body: str = "right_palm_link"
    object_joint: str = "object_free"
    object_body: str = "object"
    home_key: str = "home"
    # MuJoCo's soft contacts let a held object creep: a student's pen slid ~1 mm/s in its grasp until it fell
    # (12 mm over 14 s of writing). > 0 runs that many noslip iterations per step (static friction without creep,
    # closer to a real grasp); 0 is the training physics
    noslip_iterations: int = 0


class SimRobot:
    joint_names = JOINT_NAMES

    def __init__(self, model: mujoco.MjModel, cfg: SimRobotConfig = SimRobotConfig()):
        if cfg.noslip_iterations:  # a copy: the caller's model keeps its options
            model = copy.copy(model)
            model.opt.noslip_iterations = cfg.noslip_iterations
        self.model, self.cfg = model, cfg
        self.data = mujoco.MjData(model)
        self.rng = np.random.default_rng(cfg.seed)
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINT_NAMES]
        if min(jid) < 0:
            missing = [j for j, i in zip(JOINT_NAMES, jid) if i < 0]
            raise ValueError(f"SimRobot: model lacks joints {missing}")
        self.qadr = model.jnt_qposadr[jid]
        self.dadr = model.jnt_dofadr[jid]
        self.act = np.array([int(np.flatnonzero(model.actuator_trnid[:, 0] == j)[0]) for j in jid])
        oj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, cfg.object_joint)
        self.obj_qadr = int(model.jnt_qposadr[oj])
        self.palm_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, cfg.palm_body)
        self.pending: collections.deque[np.ndarray] = collections.deque()
        self.held = False
        self.n_sent = 0

    # --- episode setup -------------------------------------------------------------------------
    def reset(self, object_pos=None, object_quat=None, qpos=None) -> None:
        """Home keyframe (if any), then the object at (object_pos, object_quat) + the placement offset."""
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, self.cfg.home_key)
        if key >= 0:
            mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        else:
            mujoco.mj_resetData(self.model, self.data)
        if qpos is not None:
            self.data.qpos[self.qadr] = qpos
        a = self.obj_qadr
        pos = self.data.qpos[a:a + 3].copy() if object_pos is None else np.asarray(object_pos, np.float64)
        quat = self.data.qpos[a + 3:a + 7].copy() if object_quat is None else np.asarray(object_quat, np.float64)
        dx, dy, dyaw = self.cfg.placement_offset
        yaw_q = np.array([np.cos(dyaw / 2), 0.0, 0.0, np.sin(dyaw / 2)])
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, yaw_q, quat)
        self.data.qpos[a:a + 3] = pos + [dx, dy, 0.0]
        self.data.qpos[a + 3:a + 7] = q
        self.data.ctrl[self.act] = self.data.qpos[self.qadr]
        sync_act(self.model, self.data.ctrl, self.data.act)  # command filters (if any) start at the targets
        mujoco.mj_forward(self.model, self.data)
        self.pending.clear()
        self.held = False

    # --- Robot ----------------------------------------------------------------------------------
    def connect(self) -> None:
        pass

    def time(self) -> float:
        return float(self.data.time)

    def read(self) -> RobotState:
        q = self.data.qpos[self.qadr].copy()
        qd = self.data.qvel[self.dadr].copy()
        if self.cfg.joint_noise_std > 0:
            q += self.rng.normal(0, self.cfg.joint_noise_std, N_JOINTS)
            qd += self.rng.normal(0, 10 * self.cfg.joint_noise_std, N_JOINTS)
        return RobotState(qpos=q, qvel=qd, stamp=self.time(), wrist_pos=self.data.xpos[self.palm_id].copy(),
                          wrist_quat=self.data.xquat[self.palm_id].copy())

    def send(self, q_target: np.ndarray) -> None:
        q = np.asarray(q_target, np.float64)
        if q.shape != (N_JOINTS,) or not np.isfinite(q).all():
            raise ValueError(f"SimRobot.send: expected ({N_JOINTS},) finite rad, found {q.shape}")
        self.pending.append(q.copy())
        if len(self.pending) > self.cfg.latency_steps:
            self.data.ctrl[self.act] = self.pending.popleft()
        self.n_sent += 1
        mujoco.mj_step(self.model, self.data, nstep=self.cfg.substeps)

    def hold(self) -> None:
        self.pending.clear()
        self.data.ctrl[self.act] = self.data.qpos[self.qadr]
        self.held = True

    def close(self) -> None:
        pass

    # --- ground truth for metrics and videos ------------------------------------------------------
    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        a = self.obj_qadr
        return self.data.qpos[a:a + 3].copy(), self.data.qpos[a + 3:a + 7].copy()


class SimPointCloud:
    """`PointCloudProvider` for a `SimRobot` whose model carries the wrist camera."""

    def __init__(self, robot: SimRobot, cfg: WristCameraConfig = WristCameraConfig(), seed: int = 0):
        self.robot, self.cfg = robot, cfg
        self.camera = WristCamera(robot.model, cfg)
        self.generator = torch.Generator().manual_seed(seed)

    def get(self) -> PointCloud | None:
        dist, dirs, origin = self.camera.cast_data(self.robot.data)
        pc = to_point_cloud(dist, dirs, origin, self.cfg, self.generator)
        return PointCloud(points=pc.points[0].numpy().astype(np.float64), stamp=self.robot.time())
