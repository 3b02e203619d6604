"""A toy env with the student obs groups (shapes from envs.obs) and a known linear teacher."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from dextag.envs.obs import group_shape, obs_spec

N_ACT, P = 27, 32


class ToyStudentEnv:
    def __init__(self, num_envs: int = 16, length: int = 20, seed: int = 0):
        self.num_envs, self.num_actions, self.device = num_envs, N_ACT, torch.device("cpu")
        self.length = length
        self.g = torch.Generator().manual_seed(seed)
        self.spec = obs_spec()
        self.pos = torch.zeros(num_envs, 3)
        self.goal = torch.rand(num_envs, 3, generator=self.g)
        self.t = torch.zeros(num_envs, dtype=torch.long)
        self.episode_length_buf = self.t

    def get_observations(self) -> TensorDict:
        n = self.num_envs
        student = torch.zeros(n, group_shape(self.spec, "student")[0])
        student[:, :3] = self.pos
        future = torch.zeros(n, 16, 7)
        future[:, :, :3] = (self.goal - self.pos)[:, None]
        future[:, :, 3] = 1.0
        points = self.goal[:, None, :] + 0.01 * torch.randn(n, P, 3, generator=self.g) - self.pos[:, None]
        return TensorDict({"student": student, "student_future": future, "student_points": points,
                           "policy": torch.cat([self.pos, self.goal], -1)}, batch_size=[n])

    def step(self, actions):
        a = actions.clamp(-1, 1)
        self.pos = self.pos + 0.1 * a[:, :3]
        self.t += 1
        err = (self.goal - self.pos).norm(dim=-1)
        done = (self.t >= self.length) | (err > 2.0)
        extras = {"time_outs": self.t >= self.length, "log": {}}
        if done.any():
            extras["log"]["episode/completion"] = (self.t[done].float() / self.length).mean()
            ids = done.nonzero().squeeze(-1)
            self.t[ids] = 0
            self.pos[ids] = 0
            self.goal[ids] = torch.rand(len(ids), 3, generator=self.g)
        return self.get_observations(), -err, done, extras


def teacher(obs: TensorDict) -> torch.Tensor:
    """Move towards the goal: the first 3 actions are 2 x (goal - pos), the rest 0.1."""
    pos, goal = obs["policy"][:, :3], obs["policy"][:, 3:]
    a = torch.full((pos.shape[0], N_ACT), 0.1)
    a[:, :3] = (2.0 * (goal - pos)).clamp(-1, 1)
    return a
