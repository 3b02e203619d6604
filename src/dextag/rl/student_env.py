"""The distillation setup: the student's env (the teacher's task with the point cloud) and the teacher that
labels it (`load_teacher`; a residual-action teacher through `ResidualTeacher`)."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict

from dextag.envs.pointcloud import PointCloudEnv
from dextag.rl.env_factory import make_env
from dextag.rl.student_models import term_slice
from dextag.rl.train import load_policy
from dextag.sensors.camera import WristCameraConfig


def make_student_env(teacher_cfg, num_envs: int | None, mode: str = "train", ids=None, seed: int = 0,
                     camera: WristCameraConfig = WristCameraConfig(), refs_path: str | None = None) -> PointCloudEnv:
    """The teacher's task (pickup cut included), references and augmentation in student mode (object-only
    terminations, absolute actions; see `ResidualTeacher` for a residual teacher) with the point cloud.
    `num_envs=None`: the budget's count in train mode, one env per reference in eval mode."""
    env = make_env(teacher_cfg, mode, ids, num_envs=num_envs, student=True, refs_path=refs_path, seed=seed)
    return PointCloudEnv(env, camera, seed)


class ResidualTeacher:
    """A teacher trained with `action_mode="residual"` (target = reference joints of frame t+1 + scale·a with
    the env's per-joint `residual_scales`: `TrackingEnv.residual_to_ctrl`), relabelled into the absolute action
    the student env executes: the same joint target, normalised over the ctrlrange. Its `last_action` input is
    converted the other way (the executed absolute action as a residual on the reference of frame t), so the
    teacher sees what it saw in training; the critic-only history is not needed."""

    def __init__(self, teacher, env):
        self.teacher, self.env = teacher, env  # env: a TrackingEnv (or a PointCloudEnv around one)
        self.last_action = term_slice("policy", "last_action")

    def __call__(self, obs: TensorDict) -> torch.Tensor:
        env = self.env
        policy = obs["policy"].clone()
        executed = env.action_to_ctrl(policy[:, self.last_action])  # the student env runs absolute actions
        policy[:, self.last_action] = (executed - env.reference_joints(0)) / env.residual_scales
        a = self.teacher(obs.clone(recurse=False).update({"policy": policy}))  # shallow: only `policy` changes
        return env.ctrl_to_action(env.residual_to_ctrl(a))


def load_teacher(run: Path, env):
    """The deterministic policy of a teacher run's last checkpoint on the student `env`: TensorDict obs ->
    (N,27) absolute actions (a residual-action teacher relabelled by `ResidualTeacher`)."""
    policy, cfg = load_policy(Path(run), env)
    if cfg.env.action_mode == "residual":
        policy = ResidualTeacher(policy, env)
    return policy
