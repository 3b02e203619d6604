"""DAgger distillation of a teacher run into the tactile-free point-cloud student (paper §Distillation).

Loop (`Distiller.learn`, one iteration): roll out `steps_per_iter` steps where each env executes the
teacher's action with probability β (else the student's), record (student obs, teacher action) for
every step into an aggregated FIFO dataset, then fit the student by MSE for `epochs` passes; β decays
geometrically per iteration (β₀ = 1: the first iteration is behaviour cloning). Episodes terminate on
object mismatch only (`TrackingEnvConfig.student=True`); the same SE(2)+scale augmentation as the
teacher applies (the env's). Checkpoints (atomic, weights-only, `rl.run_dir`): student, normaliser,
optimiser, iteration, env steps; `resume=True` continues from the last one. The network is
`rl.student_models`, the env and teacher `rl.student_env`, the config `rl.distill_config`.
"""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
from tensordict import TensorDict
from tqdm import tqdm

from dextag.constants import N_ARM_JOINTS
from dextag.errors import DextagError
from dextag.rl.config import load_config as load_teacher_config
from dextag.rl.distill_config import DistillConfig, config_to_dict, load_distill_config
from dextag.rl.run_dir import (CONFIG_FILE, DISTILL_CONFIG_FILE, append_progress, load_student_checkpoint,
                               save_checkpoint, truncate_progress)
from dextag.rl.student_env import load_teacher, make_student_env
from dextag.rl.student_models import STUDENT_GROUPS, StudentPolicy, build_student, student_from_state
from dextag.rl.train import split_ids
from dextag.utils.atomic import write_text_atomic


def action_loss_weights(half_range: torch.Tensor, joint_scales: tuple[float, float] | None) -> torch.Tensor:
    """(27,) weights of the squared error of normalised actions: error in radians (x half ctrlrange) over the
    joint's scale (arm, hand), squared, then divided by their mean (the loss stays ~1 in size). None: ones."""
    if joint_scales is None:
        return torch.ones_like(half_range)
    arm, hand = joint_scales
    scale = torch.cat([torch.full((N_ARM_JOINTS,), float(arm)), torch.full((len(half_range) - N_ARM_JOINTS,), float(hand))])
    w = (half_range / scale.to(half_range)).square()
    return w / w.mean()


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
            if self.run is not None:
                append_progress(self.run, row)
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
        return save_checkpoint(self.run, self.state(), self.iteration, keep=None, prefix="student")

    def restore(self, path: Path) -> None:
        state = load_student_checkpoint(path)
        self.student.load_state_dict(state["student_state_dict"])
        self.optimizer.load_state_dict(state["optimizer_state_dict"])
        self.iteration, self.env_steps = int(state["iterations"]), int(state["env_steps"])


def load_student(run: Path) -> tuple[StudentPolicy, DistillConfig]:
    """The student of a distill run (last checkpoint) and its config, without building an env."""
    cfg = load_distill_config(run)
    return student_from_state(load_student_checkpoint(run)["student_state_dict"], cfg.model), cfg


def distill(cfg: DistillConfig, run: Path, resume: bool = False, progress: bool = True, env=None, teacher=None) -> Path:
    """Distil `cfg.teacher` into a student in `run`. `env`/`teacher` override the defaults (tests)."""
    run = Path(run)
    if resume:
        cfg = load_distill_config(run)
    elif (run / DISTILL_CONFIG_FILE).exists():
        raise DextagError(f"{run}: a distill run already exists here; use --resume or another --out")
    cfg.check()
    run.mkdir(parents=True, exist_ok=True)
    if not resume:
        write_text_atomic(run / DISTILL_CONFIG_FILE, json.dumps(config_to_dict(cfg), indent=2) + "\n")
    if env is None or teacher is None:
        teacher_cfg = load_teacher_config(Path(cfg.teacher) / CONFIG_FILE)
        # the rollouts start and are augmented as the teacher's training episodes were
        env = env or make_student_env(teacher_cfg, cfg.num_envs, "train",
                                      split_ids(cfg.split, "train"), cfg.seed, cfg.camera)
        if teacher is None:
            teacher = load_teacher(Path(cfg.teacher), env)
    d = Distiller(env, teacher, copy.deepcopy(cfg), run)
    if cfg.init_from and not resume:
        try:
            d.student.load_state_dict(load_student_checkpoint(Path(cfg.init_from))["student_state_dict"])
        except RuntimeError as err:  # a different architecture or observation size
            (run / DISTILL_CONFIG_FILE).unlink(missing_ok=True)  # leave no half-made run behind
            if not any(run.iterdir()):
                run.rmdir()
            first = str(err).strip().splitlines()[0]
            raise DextagError(f"{cfg.init_from}: expected a student of the same architecture ({first})") from None
    if resume:
        d.restore(run)
        truncate_progress(run, d.iteration)  # keep only rows up to the restored iteration
    try:
        d.learn(progress=progress)
    except KeyboardInterrupt:
        d.save()
        raise
    return run
