"""DAgger distillation of a teacher run into the tactile-free point-cloud student (paper §Distillation).

Student inputs (the deploy contract, `STUDENT_INPUTS`):
- `student` (N, 736): joint angles, joint velocities, wrist pose, last action, 8-step
  proprioception-action history (`envs.obs`); normalised inside the model (running mean/std buffers),
- `student_future` (N, 16, 7): future target object poses only (no hand reference),
- `student_points` (N, P, 3): wrist-camera point cloud, world frame minus the current wrist position,
  encoded by a PointNet (shared per-point MLP + max pool).
Output: 27 actions in the env's normalised joint-target space.

Loop (`Distiller.learn`, one iteration): roll out `steps_per_iter` steps where each env executes the
teacher's action with probability β (else the student's), record (student obs, teacher action) for
every step into an aggregated FIFO dataset, then fit the student by MSE for `epochs` passes; β decays
geometrically per iteration (β₀ = 1: the first iteration is behaviour cloning). Episodes terminate on
object mismatch only (`TrackingEnvConfig.student=True`); the same SE(2)+scale augmentation as the
teacher applies (the env's). Checkpoints (atomic, weights-only): student, normaliser, optimiser,
iteration, env steps; `--resume` continues from the last one.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
from tensordict import TensorDict
from tqdm import tqdm

from dextag.constants import FUTURE_FRAMES, N_ACTIONS, N_ARM_JOINTS
from dextag.envs.obs import STUDENT_FUTURE_DIM, group_shape, obs_spec
from dextag.errors import DextagError
from dextag.sensors.camera import WristCamera, WristCameraConfig, to_point_cloud
from dextag.utils.atomic import atomic_path, write_text_atomic

STUDENT_GROUPS = ("student", "student_future", "student_points")
POINTS_GROUP = "student_points"
CONFIG_FILE = "distill_config.json"
PROGRESS_FILE = "progress.csv"
LAST = "last.pt"


def _term_slice(group: str, term: str) -> slice:
    """Columns of `term` in the flat obs `group`."""
    from dextag.rl.config import term_slices

    return slice(*term_slices(obs_spec(), group, (term,))[0])


# --- the student network -------------------------------------------------------------------------------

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
        self.last_action = _term_slice("student", "last_action") if cfg.delta_on_last_action else None

    def update_normalization(self, student: torch.Tensor, future: torch.Tensor) -> None:
        self.proprio_norm.update(student)
        self.future_norm.update(future)

    def forward(self, student: torch.Tensor, student_future: torch.Tensor, student_points: torch.Tensor) -> torch.Tensor:
        f = self.future_enc(self.future_norm(student_future).flatten(1))
        out = self.head(torch.cat([self.proprio_norm(student), f, self.points(student_points)], dim=-1))
        return out if self.last_action is None else out + student[:, self.last_action]

    def act(self, obs: TensorDict) -> torch.Tensor:
        return self(obs["student"], obs["student_future"], obs[POINTS_GROUP])


# --- the env with the wrist point cloud ---------------------------------------------------------------

class PointCloudEnv:
    """Wraps a `TrackingEnv` on the CPU backend: adds group `student_points` (N,P,3) to its observations.

    Points: ray-cast wrist camera (`sensors.camera`) in each world's current state, world frame minus the
    wrist position. Everything else (step semantics, extras, completion bookkeeping) is the env's.
    """

    def __init__(self, env, camera: WristCameraConfig = WristCameraConfig(), seed: int = 0):
        self.env, self.camera_cfg = env, camera
        batch = getattr(env.backend, "batch", None)
        if batch is None:
            raise DextagError("distill:backend: expected the CPU backend (mujoco.batch ray casting), found "
                              f"{type(env.backend).__name__}")
        self.camera = WristCamera(env.backend.sim.model, camera)
        self.generator = torch.Generator().manual_seed(seed)
        self.num_envs, self.num_actions, self.device = env.num_envs, env.num_actions, env.device

    def __getattr__(self, name):  # episode_length_buf, completion_log, reference_completion, cfg, ...
        return getattr(self.env, name)

    def _with_points(self, obs: TensorDict) -> TensorDict:
        s = self.env.state
        dist, dirs, origin = self.camera.cast_batch(self.env.backend.batch, s.wrist_pos.double().numpy(),
                                                    s.wrist_quat.double().numpy())
        pc = to_point_cloud(dist, dirs, origin, self.camera_cfg, self.generator)
        obs[POINTS_GROUP] = pc.points - s.wrist_pos[:, None, :].to(pc.points)
        return obs

    def get_observations(self) -> TensorDict:
        return self._with_points(self.env.get_observations())

    def step(self, actions: torch.Tensor):
        obs, rew, done, extras = self.env.step(actions)
        return self._with_points(obs), rew, done, extras


def make_student_env(teacher_cfg, num_envs: int | None, mode: str = "train", ids=None, seed: int = 0,
                     camera: WristCameraConfig = WristCameraConfig(), refs_path: str | None = None) -> PointCloudEnv:
    """The teacher's task (pickup cut included), references and augmentation in student mode (object-only
    terminations, absolute actions; see `ResidualTeacher` for a residual teacher) with the point cloud.
    `num_envs=None`: the budget's count in train mode, one env per reference in eval mode."""
    from dextag.rl.env_factory import make_env

    env = make_env(teacher_cfg, mode, ids, num_envs=num_envs, student=True, refs_path=refs_path, seed=seed)
    return PointCloudEnv(env, camera, seed)


class ResidualTeacher:
    """A teacher trained with `action_mode="residual"` (target = reference joints of frame t+1 + scale·a with
    the env's per-joint `residual_scales`, as its `_ctrl`), relabelled into the absolute action the student
    env executes: the same joint target, normalised over the ctrlrange. Its `last_action` input is converted
    the other way (the executed absolute action as a residual on the reference of frame t), so the teacher
    sees what it saw in training; the critic-only history is not needed."""

    def __init__(self, teacher, env):
        self.teacher, self.env = teacher, env
        self.last_action = _term_slice("policy", "last_action")

    def __call__(self, obs: TensorDict) -> torch.Tensor:
        e = getattr(self.env, "env", self.env)  # PointCloudEnv -> TrackingEnv
        ref_now = e._targets(e.refs.frame(e.ref_idx, e.t))["joint_pos"]
        policy = obs["policy"].clone()
        executed = e._ctrl(policy[:, self.last_action])  # the student env runs absolute actions
        policy[:, self.last_action] = (executed - ref_now) / e.residual_scales
        a = self.teacher(obs.clone(recurse=False).update({"policy": policy}))  # shallow: only `policy` changes
        ref = e._targets(e.refs.frame(e.ref_idx, e.t + 1))["joint_pos"]
        q = torch.maximum(torch.minimum(ref + e.residual_scales * a, e.ctrl_high), e.ctrl_low)
        return e._normalise(q)


# --- configuration -----------------------------------------------------------------------------------

# name -> (iterations, num_envs, steps_per_iter): `--budget`. cpu: sized for <= 1 h on the shared 2-core box
# (40 iterations: 27 min with 3-4 jobs sharing it, 2026-12-17).
DISTILL_BUDGETS = {"smoke": (2, 8, 8), "cpu": (40, 64, 32), "gpu": (300, 1024, 48)}
# The CPU presets' student: 128 points from a 48x36 ray image and a narrower PointNet cost a sixth of the
# default's fit time per update (0.17 vs 1.1 s for 256 samples, one thread), so ten times more updates fit in
# the budget. On the pen-pickup teacher this recipe gave 86.5 % with the weighted fit (`joint_loss_scales`)
# and 63.2 % with the plain MSE (results/distill_pen_cpu/weighted_fit).
CPU_STUDENT = {"camera": {"width": 48, "height": 36, "n_points": 128},
               "model": {"point_hidden": (32, 64), "point_latent": 128}}
PRESET_FIT = {
    "smoke": {"updates_per_iter": 12, "batch_size": 256, **CPU_STUDENT},
    "cpu": {"updates_per_iter": 120, "batch_size": 256, "learning_rate": 1e-3, "learning_rate_final": 1e-4,
            "buffer_size": 100_000, **CPU_STUDENT},
    "gpu": {},
}

@dataclass
class DistillConfig:
    teacher: str = ""  # teacher run directory (`dextag train`)
    seed: int = 0
    iterations: int = 20
    num_envs: int = 32
    steps_per_iter: int = 32  # rollout steps per env per iteration
    beta0: float = 1.0  # probability of executing the teacher's action at iteration 0
    beta_decay: float = 0.8  # beta_i = beta0 * beta_decay ** i
    epochs: int = 4  # passes over the aggregated dataset per iteration (when updates_per_iter is 0)
    updates_per_iter: int = 0  # > 0: this many random minibatches per iteration instead (cost stays flat)
    batch_size: int = 512
    learning_rate: float = 5e-4
    learning_rate_final: float | None = None  # linear decay to this by the last iteration (None: constant)
    buffer_size: int = 50_000  # aggregated (obs, teacher action) pairs kept (FIFO)
    split: str | None = None  # split JSON (train ids); None: every reference
    # share of rollout episodes started at frame 0 (None: the teacher's RSI setting). Eval and deployment start
    # at frame 0, so the approach from the first frame is where the student must be good.
    frame0_fraction: float | None = None
    augment_scale: float | None = None  # SE(2) + scale augmentation of the rollouts (None: the teacher's)
    # the fit loss weighs each joint's error in radians by 1 / scale^2 (None: plain MSE on the normalised
    # actions). Normalised over the ctrlrange, an xArm joint (+-6.28 rad) counts 40x less than a finger joint
    # (+-1 rad) for the same error in radians, yet moves the hand ~5x more per radian (0.5 m vs 0.1 m lever).
    joint_loss_scales: tuple[float, float] | None = (0.1, 0.5)  # rad: (arm, hand), the residual teacher's scales
    # a distill run (or student checkpoint) whose student weights, normalisers included, start this one (fresh
    # optimiser, beta schedule and buffer): e.g. a pickup student carried on to the whole task
    init_from: str | None = None
    save_every_it: int = 5
    camera: WristCameraConfig = field(default_factory=WristCameraConfig)
    model: StudentModelConfig = field(default_factory=StudentModelConfig)

    def beta(self, iteration: int) -> float:
        return self.beta0 * self.beta_decay ** iteration

    def lr(self, iteration: int) -> float:
        if self.learning_rate_final is None:
            return self.learning_rate
        frac = iteration / max(self.iterations - 1, 1)
        return self.learning_rate + (self.learning_rate_final - self.learning_rate) * min(frac, 1.0)

    def check(self) -> None:
        if not 0.0 <= self.beta0 <= 1.0 or not 0.0 <= self.beta_decay <= 1.0:
            raise DextagError(f"distill:beta: expected beta0, beta_decay in [0, 1], found {self.beta0}, {self.beta_decay}")
        for name in ("iterations", "num_envs", "steps_per_iter", "epochs", "batch_size", "buffer_size"):
            if getattr(self, name) < 1:
                raise DextagError(f"distill:{name}: expected >= 1, found {getattr(self, name)}")
        sizes = {"camera.n_points": self.camera.n_points, "camera.width": self.camera.width,
                 "camera.height": self.camera.height, "model.point_latent": self.model.point_latent,
                 **{f"model.point_hidden[{i}]": h for i, h in enumerate(self.model.point_hidden)}}
        for name, v in sizes.items():
            if v < 1:
                raise DextagError(f"distill:{name}: expected >= 1, found {v}")
        if self.frame0_fraction is not None and not 0.0 <= self.frame0_fraction <= 1.0:
            raise DextagError(f"distill:frame0_fraction: expected a share in [0, 1], found {self.frame0_fraction}")
        if self.augment_scale is not None and self.augment_scale < 0:
            raise DextagError(f"distill:augment_scale: expected >= 0, found {self.augment_scale}")
        if self.joint_loss_scales is not None and not all(v > 0 for v in self.joint_loss_scales):
            raise DextagError(f"distill:joint_loss_scales: expected two scales > 0 (arm, hand), found {self.joint_loss_scales}")
        for name in ("learning_rate", "learning_rate_final"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise DextagError(f"distill:{name}: expected > 0, found {v}")
        if self.init_from is not None and not Path(self.init_from).exists():
            raise DextagError(f"distill:init_from: expected a distill run or student checkpoint, found nothing at "
                              f"{self.init_from}")


def action_loss_weights(half_range: torch.Tensor, joint_scales: tuple[float, float] | None) -> torch.Tensor:
    """(27,) weights of the squared error of normalised actions: error in radians (x half ctrlrange) over the
    joint's scale (arm, hand), squared, then divided by their mean (the loss stays ~1 in size). None: ones."""
    if joint_scales is None:
        return torch.ones_like(half_range)
    arm, hand = joint_scales
    scale = torch.cat([torch.full((N_ARM_JOINTS,), float(arm)), torch.full((len(half_range) - N_ARM_JOINTS,), float(hand))])
    w = (half_range / scale.to(half_range)).square()
    return w / w.mean()


def budget_config(budget: str, **overrides) -> DistillConfig:
    """A DistillConfig with the iterations / envs / steps and fit settings of a preset. `overrides`: fields,
    with `camera` / `model` given as dicts of their fields (merged into the preset's)."""
    if budget not in DISTILL_BUDGETS:
        raise DextagError(f"distill:--budget: expected one of {', '.join(DISTILL_BUDGETS)}, found {budget!r}")
    it, n, steps = DISTILL_BUDGETS[budget]
    fields = {"iterations": it, "num_envs": n, "steps_per_iter": steps, **PRESET_FIT[budget]}
    for key, value in overrides.items():
        fields[key] = {**fields.get(key, {}), **value} if key in ("camera", "model") else value
    camera = dataclasses.replace(WristCameraConfig(), **fields.pop("camera", {}))
    model = dataclasses.replace(StudentModelConfig(), **fields.pop("model", {}))
    return DistillConfig(**fields, camera=camera, model=model)


def config_to_dict(cfg: DistillConfig) -> dict:
    return dataclasses.asdict(cfg)


def config_from_dict(d: dict) -> DistillConfig:
    d = dict(d)
    cam = d.pop("camera", {})
    cam = {k: tuple(v) if isinstance(v, list) else v for k, v in cam.items()}
    model = {k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("model", {}).items()}
    model.setdefault("delta_on_last_action", False)  # runs saved before the option predict the action itself
    d.setdefault("joint_loss_scales", None)  # ... and fit the plain MSE
    if d["joint_loss_scales"] is not None:
        d["joint_loss_scales"] = tuple(d["joint_loss_scales"])
    return DistillConfig(**d, camera=WristCameraConfig(**cam), model=StudentModelConfig(**model))


def build_student(env_obs: TensorDict, cfg: StudentModelConfig) -> StudentPolicy:
    spec = obs_spec()
    want = {"student": group_shape(spec, "student"), "student_future": (FUTURE_FRAMES, STUDENT_FUTURE_DIM)}
    for g, shape in want.items():
        if tuple(env_obs[g].shape[1:]) != shape:
            raise DextagError(f"distill:obs:{g}: expected per-env shape {shape}, found {tuple(env_obs[g].shape[1:])}")
    return StudentPolicy(env_obs["student"].shape[-1], tuple(env_obs["student_future"].shape[1:]), cfg)


# --- the DAgger loop -----------------------------------------------------------------------------------

class Distiller:
    """Owns the student, the aggregated dataset and the run directory; `learn()` is the visible loop.

    `teacher`: TensorDict obs → (N,27) actions (deterministic). `env`: VecEnv-like with the student groups.
    """

    def __init__(self, env, teacher, cfg: DistillConfig, run: Path | None = None):
        cfg.check()
        self.env, self.teacher, self.cfg, self.run = env, teacher, cfg, (Path(run) if run is not None else None)
        torch.manual_seed(cfg.seed)
        self.generator = torch.Generator().manual_seed(cfg.seed)
        obs = env.get_observations()
        self.student = build_student(obs, cfg.model)
        self.optimizer = torch.optim.Adam(self.student.parameters(), lr=cfg.learning_rate)
        self.iteration, self.env_steps = 0, 0
        self.buffer: dict[str, torch.Tensor] = {}
        # the env's ctrlrange when it has one (TrackingEnv); the toy test envs fit the plain MSE
        high, low = getattr(env, "ctrl_high", None), getattr(env, "ctrl_low", None)
        self.loss_weights = (action_loss_weights(((high - low) / 2).float().cpu(), cfg.joint_loss_scales)
                             if high is not None else torch.ones(env.num_actions))
        self.completions: list[float] = []

    # dataset --------------------------------------------------------------------------------------
    def _add(self, obs: TensorDict, target: torch.Tensor) -> None:
        new = {g: obs[g].detach().float() for g in STUDENT_GROUPS}
        new["target"] = target.detach().float()
        for k, v in new.items():
            self.buffer[k] = v if k not in self.buffer else torch.cat([self.buffer[k], v])[-self.cfg.buffer_size:]

    def _batches(self, n: int):
        if self.cfg.updates_per_iter > 0:
            for _ in range(self.cfg.updates_per_iter):
                yield torch.randint(0, n, (min(self.cfg.batch_size, n),), generator=self.generator)
            return
        for _ in range(self.cfg.epochs):
            perm = torch.randperm(n, generator=self.generator)
            yield from (perm[i:i + self.cfg.batch_size] for i in range(0, n, self.cfg.batch_size))

    def _fit(self) -> float:
        n = len(self.buffer["target"])
        losses = []
        for idx in self._batches(n):
            pred = self.student(*(self.buffer[g][idx] for g in STUDENT_GROUPS))
            loss = ((pred - self.buffer["target"][idx]).square() * self.loss_weights).mean()
            self.optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(self.student.parameters(), 1.0)
            self.optimizer.step()
            losses.append(loss.item())
        return float(np.mean(losses))

    # loop -------------------------------------------------------------------------------------------
    def learn(self, progress: bool = True) -> None:
        cfg = self.cfg
        obs = self.env.get_observations()
        bar = tqdm(total=cfg.iterations, initial=self.iteration, desc="distill", disable=not progress, unit="it")
        while self.iteration < cfg.iterations:
            t0 = time.perf_counter()
            beta = cfg.beta(self.iteration)
            for group in self.optimizer.param_groups:
                group["lr"] = cfg.lr(self.iteration)
            comps, mismatch = [], []
            for _ in range(cfg.steps_per_iter):
                with torch.no_grad():
                    a_teacher = self.teacher(obs)
                    self.student.update_normalization(obs["student"], obs["student_future"])
                    a_student = self.student.act(obs)
                self._add(obs, a_teacher)
                use_teacher = torch.rand(self.env.num_envs, 1, generator=self.generator) < beta
                obs, _, _, extras = self.env.step(torch.where(use_teacher, a_teacher, a_student))
                mismatch.append((a_student - a_teacher).square().mean().item())
                c = extras.get("log", {}).get("episode/completion")
                if c is not None and not (isinstance(c, float) and math.isnan(c)):
                    comps.append(float(c))
            self.env_steps += cfg.steps_per_iter * self.env.num_envs
            loss = self._fit()
            self.iteration += 1
            wall = time.perf_counter() - t0
            row = {"iteration": self.iteration, "env_steps": self.env_steps, "beta": round(beta, 4),
                   "loss": loss, "action_mse_rollout": float(np.mean(mismatch)),
                   "completion": float(np.mean(comps)) if comps else float("nan"),
                   "steps_per_s": cfg.steps_per_iter * self.env.num_envs / wall, "buffer": len(self.buffer["target"])}
            self._append_progress(row)
            bar.set_postfix(loss=f"{loss:.4f}", beta=f"{beta:.2f}", comp=f"{row['completion']:.2f}")
            bar.update(1)
            if self.run is not None and (self.iteration % cfg.save_every_it == 0 or self.iteration == cfg.iterations):
                self.save()
        bar.close()

    # run directory --------------------------------------------------------------------------------------
    def state(self) -> dict:
        return {"student_state_dict": self.student.state_dict(), "optimizer_state_dict": self.optimizer.state_dict(),
                "iterations": self.iteration, "env_steps": self.env_steps}

    def save(self) -> Path:
        folder = self.run / "checkpoints"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"student_{self.iteration:06d}.pt"
        for target in (path, folder / LAST):
            with atomic_path(target) as tmp:
                torch.save(self.state(), tmp)
        return path

    def restore(self, path: Path) -> None:
        state = load_student_checkpoint(path)
        self.student.load_state_dict(state["student_state_dict"])
        self.optimizer.load_state_dict(state["optimizer_state_dict"])
        self.iteration, self.env_steps = int(state["iterations"]), int(state["env_steps"])

    def _append_progress(self, row: dict) -> None:
        if self.run is None:
            return
        path = self.run / PROGRESS_FILE
        new = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)


def load_student_checkpoint(path: Path) -> dict:
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoints" / LAST
    if not path.is_file():
        raise DextagError(f"{path}: expected a student checkpoint written by `dextag distill`, found no file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise DextagError(f"{path}: expected a weights-only checkpoint, found {type(err).__name__}") from None
    for key in ("student_state_dict", "iterations", "env_steps"):
        if key not in state:
            raise DextagError(f"{path}: expected checkpoint key {key!r}, found keys {sorted(state)}")
    return state


def load_student(run: Path) -> tuple[StudentPolicy, DistillConfig]:
    """The student of a distill run (last checkpoint) and its config, without building an env."""
    run = Path(run)
    cfg = load_config(run)
    state = load_student_checkpoint(run)
    sd = state["student_state_dict"]
    proprio = sd["proprio_norm.mean"].shape[0]
    future_dim = sd["future_norm.mean"].shape[0]
    frames = sd["future_enc.0.weight"].shape[1] // future_dim
    student = StudentPolicy(proprio, (frames, future_dim), cfg.model)
    student.load_state_dict(sd)
    return student.eval(), cfg


def load_config(run: Path) -> DistillConfig:
    path = Path(run) / CONFIG_FILE
    try:
        return config_from_dict(json.loads(path.read_text()))
    except (OSError, json.JSONDecodeError, TypeError) as err:
        raise DextagError(f"{path}: expected a config written by `dextag distill`, found {err}") from None


def rollout_completion(env, policy, max_steps: int | None = None) -> torch.Tensor:
    """Eval-mode env (one env per reference, frame 0): step `policy` until every env finished one episode.
    Returns (M,) completion per reference (object-only terminations in student mode)."""
    obs = env.get_observations()
    finished = torch.zeros(env.num_envs, dtype=torch.bool)
    steps = max_steps or int(env.max_episode_length) + 1
    for _ in range(steps):
        with torch.no_grad():
            obs, _, done, _ = env.step(policy(obs))
        finished |= done.bool()
        if finished.all():
            break
    return env.reference_completion()


def evaluate(run: Path, ids=None, refs_path: str | None = None, progress: bool = False) -> dict:
    """Student and teacher completion on the same references, same student-mode env (object-only
    terminations). Writes RUN/eval_<tag>.json and returns it."""
    from dextag.rl.config import load_config as load_teacher_config
    from dextag.rl.train import load_policy

    run = Path(run)
    student, cfg = load_student(run)
    teacher_cfg = load_teacher_config(Path(cfg.teacher) / "config.json")
    result = {"teacher": str(cfg.teacher), "refs": refs_path or teacher_cfg.refs}
    for who in ("student", "teacher"):
        env = make_student_env(teacher_cfg, None, "eval", ids, cfg.seed, cfg.camera, refs_path)
        if who == "student":
            policy = student.act
        else:
            policy = load_policy(Path(cfg.teacher), env)[0]
            if getattr(teacher_cfg, "action_mode", "absolute") == "residual":
                policy = ResidualTeacher(policy, env)
        comp = rollout_completion(env, policy)
        result[who] = {"mean_completion": float(torch.nanmean(comp)), "per_reference": dict(zip(env.refs.ids, comp.tolist()))}
    return result


def distill_split(teacher_run: Path, split: str, out: Path, cfg: DistillConfig, progress: bool = False) -> dict:
    """The controller-split experiment for one split (paper Table "Generalizable controller"): distil the
    split's teacher on its train references, then the student's (and teacher's) completion on the train
    and on the eval references. The hook `dextag experiment splits --student` calls per split."""
    from dextag.rl.train import split_ids

    cfg = dataclasses.replace(cfg, teacher=str(teacher_run), split=str(split))
    run = Path(out)
    if (run / "checkpoints" / LAST).is_file():
        distill(cfg, run, resume=True, progress=progress)  # finishes an interrupted run; no-op when complete
    else:
        (run / CONFIG_FILE).unlink(missing_ok=True)  # a run that died before its first checkpoint restarts
        distill(cfg, run, progress=progress)
    result = {}
    for which in ("train", "eval"):
        r = evaluate(run, split_ids(split, which))
        result[which] = {"student": r["student"]["mean_completion"], "teacher": r["teacher"]["mean_completion"]}
    write_text_atomic(run / "split_result.json", json.dumps(result, indent=2) + "\n")
    return result


def distill(cfg: DistillConfig, run: Path, resume: bool = False, progress: bool = True, env=None, teacher=None) -> Path:
    """Distil `cfg.teacher` into a student in `run`. `env`/`teacher` override the defaults (tests)."""
    run = Path(run)
    if resume:
        cfg = load_config(run)
    elif (run / CONFIG_FILE).exists():
        raise DextagError(f"{run}: a distill run already exists here; use --resume or another --out")
    cfg.check()
    run.mkdir(parents=True, exist_ok=True)
    if not resume:
        write_text_atomic(run / CONFIG_FILE, json.dumps(config_to_dict(cfg), indent=2) + "\n")
    if env is None or teacher is None:
        from dextag.rl.config import load_config as load_teacher_config
        from dextag.rl.train import load_policy, split_ids

        teacher_cfg = load_teacher_config(Path(cfg.teacher) / "config.json")
        # the rollouts' start-frame and augmentation settings: the teacher's unless this config sets them
        rollout = {k: getattr(cfg, k) for k in ("frame0_fraction", "augment_scale") if getattr(cfg, k) is not None}
        env = env or make_student_env(dataclasses.replace(teacher_cfg, **rollout), cfg.num_envs, "train",
                                      split_ids(cfg.split, "train"), cfg.seed, cfg.camera)
        if teacher is None:
            teacher = load_policy(Path(cfg.teacher), env)[0]
            if getattr(teacher_cfg, "action_mode", "absolute") == "residual":
                teacher = ResidualTeacher(teacher, env)
    d = Distiller(env, teacher, copy.deepcopy(cfg), run)
    if cfg.init_from and not resume:
        try:
            d.student.load_state_dict(load_student_checkpoint(Path(cfg.init_from))["student_state_dict"])
        except RuntimeError as err:  # a different architecture or observation size
            (run / CONFIG_FILE).unlink(missing_ok=True)  # leave no half-made run behind
            if not any(run.iterdir()):
                run.rmdir()
            first = str(err).strip().splitlines()[0]
            raise DextagError(f"{cfg.init_from}: expected a student of the same architecture ({first})") from None
    if resume:
        d.restore(run)
        if (run / PROGRESS_FILE).exists():  # keep only rows up to the restored iteration
            rows = list(csv.DictReader(open(run / PROGRESS_FILE)))
            kept = [r for r in rows if int(r["iteration"]) <= d.iteration]
            with atomic_path(run / PROGRESS_FILE) as tmp, open(tmp, "w", newline="") as f:
                if kept:
                    w = csv.DictWriter(f, fieldnames=list(kept[0]))
                    w.writeheader()
                    w.writerows(kept)
    try:
        d.learn(progress=progress)
    except KeyboardInterrupt:
        d.save()
        raise
    return run
