"""A toy rsl_rl VecEnv with the tracking env's obs-group names and shapes (envs.obs.obs_spec).

A point in 3-D follows a reference path. `policy` carries the current target offset in its first
columns and a fake t_sim (last 768 columns); `future` carries the upcoming offsets; `critic` has the
flat layout of the real critic. An episode fails when the tracking error exceeds `fail_dist`, so the
same completion bookkeeping as `TrackingEnv` applies: `completion_log`, `reference_completion()`,
eval mode starting env i at frame 0 of reference i % M.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from dextag.envs.obs import group_shape, obs_spec
from dextag.errors import DextagError

N_ACT = 27


@dataclass
class ToyConfig:
    num_envs: int = 16
    num_refs: int = 4
    length: int = 40
    variant: str = "full"
    mode: str = "train"
    fail_dist: float = 0.3
    seed: int = 0
    name: str = "toy"
    extra: dict = field(default_factory=dict)


class ToyTrackingEnv(VecEnv):
    def __init__(self, cfg: ToyConfig, device: str = "cpu"):
        self.cfg, self.device = cfg, device
        self.num_envs, self.num_actions = cfg.num_envs, N_ACT
        self.max_episode_length = cfg.length
        self.spec = obs_spec(cfg.variant)
        g = torch.Generator().manual_seed(cfg.seed)
        t = torch.linspace(0, 1, cfg.length + 40)
        freq = 1 + torch.rand(cfg.num_refs, 1, 3, generator=g) * 2
        self.paths = 0.5 * torch.sin(freq * t[None, :, None] * 3.0)  # (M, T+40, 3)
        self.lengths = torch.full((cfg.num_refs,), cfg.length)
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.ref_idx = torch.arange(self.num_envs) % cfg.num_refs
        self.pos = self.paths[self.ref_idx, 0].clone()
        self.last_action = torch.zeros(self.num_envs, N_ACT)
        self.refs = SimpleNamespace(ids=[f"toy_{i}" for i in range(cfg.num_refs)], num_refs=cfg.num_refs,
                                    frame=self._ref_frame, leading_phases=self._no_phases)
        self.t = self.episode_length_buf
        self.tactile_map = torch.zeros(self.num_envs, 768)
        self.last_reward_terms: dict = {}
        self.last_terminations: dict = {}
        self.completion_log: list[tuple[int, float]] = []
        self._last_completion = torch.full((cfg.num_refs,), float("nan"))
        self.global_step = 0

    def _ref_frame(self, ref, t, names=None):
        """Reference tactile map of frames t (N,) of references ref (N,): contact in the second half."""
        contact = (t.float() / self.lengths[ref] > 0.5).float()[:, None]
        return {"tactile": contact.expand(len(ref), 768) * 0.5}

    def reset(self) -> TensorDict:
        ids = torch.arange(self.num_envs)
        if self.cfg.mode == "eval":
            self.ref_idx[:] = ids % self.cfg.num_refs
        self.episode_length_buf[:] = 0
        self.pos = self.paths[self.ref_idx, 0].clone()
        return self.get_observations()

    def reference_action(self) -> torch.Tensor:
        a = torch.zeros(self.num_envs, N_ACT)
        a[:, :3] = ((self._target(1) - self.pos) / 0.1).clamp(-1, 1)
        return a

    def _target(self, offset: int = 0) -> torch.Tensor:
        idx = (self.episode_length_buf + offset).clamp(max=self.paths.shape[1] - 1)
        return self.paths[self.ref_idx, idx]

    @staticmethod
    def _no_phases(names):
        raise DextagError("references: expected phase labels, found none (toy paths have none)")

    @property
    def state(self) -> SimpleNamespace:
        """The read-outs evaluation uses: the point as the object, its distance to the path as every tip's."""
        return SimpleNamespace(object_pos=self.pos, fingertip_dist=torch.zeros(self.num_envs, 5))

    def get_observations(self) -> TensorDict:
        n = self.num_envs
        err = self._target() - self.pos
        ref_now = torch.zeros(n, 56)
        ref_now[:, :3] = err
        future = torch.zeros(n, 16, 56)
        for k in range(16):
            future[:, k, :3] = self._target(2 * (k + 1)) - self.pos
        state = torch.zeros(n, 127)
        state[:, :3] = self.pos
        t_sim = (err.norm(dim=-1, keepdim=True) < 0.05).float().expand(n, 768) * 0.5
        self.tactile_map = t_sim
        policy = torch.cat([ref_now, state, t_sim], -1)
        critic_parts = [policy, future.flatten(1)]
        if any(name == "t_ref" for name, _ in self.spec["critic"]):
            critic_parts.append(torch.zeros(n, 768))
        critic_parts.append(torch.zeros(n, 648))
        critic = torch.cat(critic_parts, -1)
        assert policy.shape[1:] == group_shape(self.spec, "policy")
        assert critic.shape[1:] == group_shape(self.spec, "critic")
        return TensorDict({"policy": policy, "future": future, "critic": critic}, batch_size=[n])

    def step(self, actions: torch.Tensor):
        a = actions.clamp(-1, 1)
        self.pos = self.pos + 0.1 * a[:, :3]
        self.last_action = a
        self.episode_length_buf += 1
        self.global_step += 1
        err = (self._target() - self.pos).norm(dim=-1)
        rew = torch.exp(-10 * err) - 0.01 * a.square().mean(-1)
        failed = err > self.cfg.fail_dist
        time_out = self.episode_length_buf >= self.lengths[self.ref_idx]
        done = failed | time_out
        ids = done.nonzero().squeeze(-1)
        comp = (self.episode_length_buf[ids].float() / self.lengths[self.ref_idx[ids]]).clamp(max=1)
        for i, c in zip(ids.tolist(), comp.tolist()):
            self.completion_log.append((int(self.ref_idx[i]), c))
            self._last_completion[self.ref_idx[i]] = c
        self.last_reward_terms = {"object_pos": rew, "object_rot": rew, "wrist_pos": rew, "wrist_rot": rew,
                                  "hand_joints": rew}
        self.last_terminations = {"tracking_error": failed}
        extras = {"time_outs": time_out & ~failed, "log": {"reward/object_pos": rew.mean()}}
        if len(ids):
            extras["log"]["episode/completion"] = comp.mean()
        if len(ids):
            if self.cfg.mode == "train":
                self.ref_idx[ids] = torch.randint(0, self.cfg.num_refs, (len(ids),))
            self.episode_length_buf[ids] = 0
            self.pos[ids] = self.paths[self.ref_idx[ids], 0]
        return self.get_observations(), rew, done.long(), extras

    def reference_completion(self) -> torch.Tensor:
        return self._last_completion.clone()


def make_env(cfg, mode: str, ids=None) -> ToyTrackingEnv:
    """`TrainConfig.env_factory` for tests: `rl_toy_env:make_env` (with tests/rl on PYTHONPATH)."""
    budget = cfg.resolved_budget()
    num_refs = len(ids) if ids else 4
    n = budget.num_envs if mode == "train" else num_refs
    return ToyTrackingEnv(ToyConfig(num_envs=n, num_refs=num_refs, variant=cfg.variant, mode=mode, seed=cfg.seed))
