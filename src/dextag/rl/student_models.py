"""The tactile-free point-cloud student network (paper §Distillation); the teacher's are in `rl.models`.

Student inputs (the deploy contract, `STUDENT_GROUPS`):
- `student` (N, 736): joint angles, joint velocities, wrist pose, last action, 8-step
  proprioception-action history (`envs.obs`); normalised inside the model (running mean/std buffers),
- `student_future` (N, 16, 7): future target object poses only (no hand reference),
- `student_points` (N, P, 3): wrist-camera point cloud, world frame minus the current wrist position
  (`envs.pointcloud`), encoded by a PointNet (shared per-point MLP + max pool).
Output: 27 actions in the env's normalised joint-target space.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
from tensordict import TensorDict

from dextag.constants import FUTURE_FRAMES, N_ACTIONS
from dextag.envs.obs import STUDENT_FUTURE_DIM, group_shape, obs_spec
from dextag.envs.pointcloud import POINTS_GROUP
from dextag.errors import DextagError
from dextag.rl.config import term_slices

STUDENT_GROUPS = ("student", "student_future", POINTS_GROUP)


def term_slice(group: str, term: str) -> slice:
    """Columns of `term` in the flat obs `group` (the default variant's spec)."""
    return slice(*term_slices(obs_spec(), group, (term,))[0])


class RunningNorm(nn.Module):
    """Per-feature running mean/std (buffers, so they export to ONNX and load with the weights)."""

    def __init__(self, dim: int, eps: float = 1e-2):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.zeros(()))
        self.eps = eps

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.reshape(-1, x.shape[-1])
        n, mean, var = x.shape[0], x.mean(0), x.var(0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta.square() * self.count * n / total) / total
        self.count = total

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / torch.sqrt(self.var + self.eps)


def _mlp(dims: list[int], out_act: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
        layers.append(nn.Linear(a, b))
        if out_act or i < len(dims) - 2:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


class PointNetEncoder(nn.Module):
    """(N, P, 3) → (N, latent): shared per-point MLP, then max over points (order invariant)."""

    def __init__(self, hidden: tuple[int, ...] = (64, 128), latent: int = 256):
        super().__init__()
        self.point_mlp = _mlp([3, *hidden, latent])
        self.latent = latent

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.point_mlp(points).amax(dim=1)


@dataclass
class StudentModelConfig:
    hidden: tuple[int, ...] = (512, 256, 128)
    future_latent: int = 128
    point_hidden: tuple[int, ...] = (64, 128)
    point_latent: int = 256
    # the head predicts the change from the last executed action (in the `student` group), not the action:
    # consecutive 50 Hz targets are close, so the fit spends its capacity on the small corrections a grasp needs
    delta_on_last_action: bool = True


class StudentPolicy(nn.Module):
    """forward(student (N,736), student_future (N,16,7), student_points (N,P,3)) → actions (N,27)."""

    def __init__(self, proprio_dim: int, future_shape: tuple[int, int], cfg: StudentModelConfig = StudentModelConfig(),
                 num_actions: int = N_ACTIONS):
        super().__init__()
        self.proprio_dim, self.future_shape = int(proprio_dim), tuple(future_shape)
        self.proprio_norm = RunningNorm(proprio_dim)
        self.future_norm = RunningNorm(future_shape[1])
        self.future_enc = _mlp([future_shape[0] * future_shape[1], 256, cfg.future_latent])
        self.points = PointNetEncoder(cfg.point_hidden, cfg.point_latent)
        self.head = _mlp([proprio_dim + cfg.future_latent + cfg.point_latent, *cfg.hidden, num_actions], out_act=False)
        self.last_action = term_slice("student", "last_action") if cfg.delta_on_last_action else None

    def update_normalization(self, student: torch.Tensor, future: torch.Tensor) -> None:
        self.proprio_norm.update(student)
        self.future_norm.update(future)

    def forward(self, student: torch.Tensor, student_future: torch.Tensor, student_points: torch.Tensor) -> torch.Tensor:
        f = self.future_enc(self.future_norm(student_future).flatten(1))
        out = self.head(torch.cat([self.proprio_norm(student), f, self.points(student_points)], dim=-1))
        return out if self.last_action is None else out + student[:, self.last_action]

    def act(self, obs: TensorDict) -> torch.Tensor:
        return self(obs["student"], obs["student_future"], obs[POINTS_GROUP])


def build_student(env_obs: TensorDict, cfg: StudentModelConfig) -> StudentPolicy:
    """A fresh student for an env's observations (the student groups' shapes checked against `envs.obs`)."""
    spec = obs_spec()
    want = {"student": group_shape(spec, "student"), "student_future": (FUTURE_FRAMES, STUDENT_FUTURE_DIM)}
    for g, shape in want.items():
        if tuple(env_obs[g].shape[1:]) != shape:
            raise DextagError(f"distill:obs:{g}: expected per-env shape {shape}, found {tuple(env_obs[g].shape[1:])}")
    return StudentPolicy(env_obs["student"].shape[-1], tuple(env_obs["student_future"].shape[1:]), cfg)


def student_from_state(state_dict: dict, cfg: StudentModelConfig) -> StudentPolicy:
    """The student whose input sizes a saved state dict gives (no env needed), with those weights, in eval mode."""
    proprio = state_dict["proprio_norm.mean"].shape[0]
    future_dim = state_dict["future_norm.mean"].shape[0]
    frames = state_dict["future_enc.0.weight"].shape[1] // future_dim
    student = StudentPolicy(proprio, (frames, future_dim), cfg)
    student.load_state_dict(state_dict)
    return student.eval()
