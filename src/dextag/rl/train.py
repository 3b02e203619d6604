"""PPO teacher training: rsl_rl's OnPolicyRunner with dextag's run directory.

`train(cfg, run)` builds the env through `cfg.env_factory`, runs `TeacherRunner.learn` and returns the
run path. `TeacherRunner` is rsl_rl's runner with the same rollout -> returns -> update -> log loop,
plus: a live progress bar (steps/s, mean reward, completion), a learning-curve CSV, atomic
checkpoints every `save_every_s` seconds and at exit (Ctrl-C / SIGTERM included), a step count
that continues across `--resume`, and a rollout storage of the models' split inputs (`model_inputs`: the tactile
column split and log1p once per env step, not per PPO minibatch and epoch; no student-only obs groups).
Multi-GPU: launch with `torchrun --nproc_per_node G -m dextag.cli train … --device cuda:<LOCAL_RANK>`; rsl_rl's runner reads WORLD_SIZE/RANK itself (rank 0 writes).
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import io
import json
import math
import os
import random
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict
from tqdm import tqdm

from dextag.data.references import check_references
from dextag.errors import DextagError
from dextag.rl.config import CONFIG_FORMAT, TrainConfig, config_to_dict, load_config, rsl_rl_cfg
from dextag.rl.config_values import check_train_values
from dextag.rl.run_dir import (CONFIG_FILE, append_progress, check_run_folder, has_checkpoint, load_checkpoint,
                               save_checkpoint, truncate_progress)
from dextag.utils.atomic import write_text_atomic

PROGRESS_FIELDS = ("iteration", "env_steps", "wall_s", "steps_per_s", "mean_reward", "mean_episode_length",
                   "completion", "value_loss", "surrogate_loss", "entropy", "action_std")


def resolve_factory(spec: str):
    """`"module:function"` -> the env factory `(cfg: TrainConfig, mode: str, ids: list[str] | None) -> VecEnv`."""
    module, _, name = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise DextagError(f"env_factory: expected 'module:function', could not load {spec!r} ({err})") from None


def split_ids(split: str | None, which: str) -> list[str] | None:
    """Reference ids of `which` ("train"/"eval") in a split JSON file; None (all references) without a file."""
    if split is None:
        return None
    path = Path(split)
    try:
        data = json.loads(path.read_text())
        ids = [str(i) for i in data[which]]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as err:
        raise DextagError(f"{path}: expected JSON {{\"train\": [ids], \"eval\": [ids]}}, found {err!r}") from None
    if not ids:
        raise DextagError(f"{path}:{which}: expected at least one reference id, found none")
    return ids


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


class TeacherRunner(OnPolicyRunner):
    """OnPolicyRunner whose `learn` shows progress, checkpoints atomically and continues step counts."""

    def __init__(self, env, train_cfg: dict, run: Path, cfg: TrainConfig):
        with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints the full model twice
            super().__init__(env, train_cfg, log_dir=str(run), device=cfg.device)
        self.run, self.train_config = Path(run), cfg
        # the rollout stores what the actor and critic read, in the form their `split_inputs` give: the column
        # split and log1p of the tactile maps run once per env step instead of once per PPO minibatch and epoch, and
        # the obs groups only the student reads are not kept (same numbers into the same layers: the same losses)
        self.obs_groups = sorted({g for groups in self.cfg["obs_groups"].values() for g in groups})
        self.alg.storage = RolloutStorage("rl", env.num_envs, self.cfg["num_steps_per_env"], self._observations(),
                                          [env.num_actions], self.device)
        self.iterations_done, self.env_steps = 0, 0

    def _observations(self) -> TensorDict:
        return self.model_inputs(self.env.get_observations())

    def model_inputs(self, obs: TensorDict) -> TensorDict:
        """The env's `obs` as the actor and critic read it: their `split_inputs`, or the raw groups for a model
        without them."""
        obs = obs.to(self.device)
        out: dict[str, torch.Tensor] = {}
        for model in (self.alg.actor, self.alg.critic):
            split = getattr(model, "split_inputs", None)
            out.update(split(obs) if split is not None else {g: obs[g] for g in self.obs_groups})
        return TensorDict(out, batch_size=obs.batch_size, device=obs.device)

    # --- checkpoints ------------------------------------------------------------------------------
    def state(self) -> dict:
        state = self.alg.save()
        state.update(iterations=self.iterations_done, env_steps=self.env_steps, iter=self.iterations_done,
                     infos=None)
        return state

    def checkpoint(self) -> Path | None:
        if self.logger.disable_logs:  # multi-GPU: rank 0 writes
            return None
        return save_checkpoint(self.run, self.state(), self.iterations_done)

    def restore(self, path: Path) -> None:
        state = load_checkpoint(path, map_location=self.device)
        self.alg.load(state, None, strict=True)
        self.iterations_done, self.env_steps = int(state["iterations"]), int(state["env_steps"])
        self.current_learning_iteration = self.iterations_done
        self.logger.tot_timesteps = self.env_steps
        self._truncate_progress()
        if hasattr(self.env, "common_step_counter"):  # the table-force curriculum continues where it was
            self.env.common_step_counter = self.iterations_done * self.cfg["num_steps_per_env"]

    # --- the loop ----------------------------------------------------------------------------------
    def learn(self, total_iterations: int, progress: bool = True) -> None:  # type: ignore[override]
        cfg = self.train_config
        obs = self._observations()
        self.alg.train_mode()
        if self.is_distributed:
            self.alg.broadcast_parameters()
        with contextlib.redirect_stdout(io.StringIO()):
            self.logger.init_logging_writer()
        steps_per_it = self.cfg["num_steps_per_env"] * self.env.num_envs * self.gpu_world_size
        bar = tqdm(total=total_iterations, initial=self.iterations_done, unit="it", disable=not progress,
                   dynamic_ncols=True, desc=f"train {cfg.task}/{cfg.variant}/s{cfg.seed}")
        last_save = time.monotonic()
        try:
            while self.iterations_done < total_iterations:
                it = self.iterations_done
                start = time.time()
                completions: list[float] = []
                with torch.inference_mode():
                    for _ in range(self.cfg["num_steps_per_env"]):
                        actions = self.alg.act(obs)
                        obs, rewards, dones, extras = self.env.step(actions.to(self.env.device))
                        obs = self.model_inputs(obs)
                        rewards, dones = rewards.to(self.device), dones.to(self.device)
                        self.alg.process_env_step(obs, rewards, dones, extras)
                        self.logger.process_env_step(rewards, dones, extras, None)
                        c = extras.get("log", {}).get("episode/completion")
                        if c is not None and bool(dones.any()):
                            completions.append(float(c))
                    collect_time = time.time() - start
                    start = time.time()
                    self.alg.compute_returns(obs)
                with learner_threads(cfg.learner_threads, self.device):
                    loss = self.alg.update()
                learn_time = time.time() - start
                self.current_learning_iteration = it
                with contextlib.redirect_stdout(io.StringIO()):
                    self.logger.log(it=it, start_it=0, total_it=total_iterations, collect_time=collect_time,
                                    learn_time=learn_time, loss_dict=loss, learning_rate=self.alg.learning_rate,
                                    action_std=self.alg.get_policy().output_std, rnd_weight=None)
                self.iterations_done, self.env_steps = it + 1, self.env_steps + steps_per_it
                row = self._progress_row(collect_time + learn_time, steps_per_it, completions, loss)
                self._append_progress(row)
                bar.update(1)
                bar.set_postfix(sps=f"{row['steps_per_s']:.0f}", rew=f"{row['mean_reward']:.2f}",
                                comp=f"{row['completion']:.3f}")
                periodic = cfg.save_every_it is not None and self.iterations_done % cfg.save_every_it == 0
                if periodic or time.monotonic() - last_save > cfg.save_every_s:
                    self.checkpoint()
                    last_save = time.monotonic()
        finally:  # normal end, Ctrl-C or SIGTERM: the last complete iteration is saved
            bar.close()
            self.checkpoint()
            if self.logger.writer is not None:
                self.logger.writer.flush()
                self.logger.stop_logging_writer()

    def _progress_row(self, wall: float, steps: int, completions: list[float], loss: dict) -> dict:
        rew = self.logger.rewbuffer
        lens = self.logger.lenbuffer
        return {
            "iteration": self.iterations_done,
            "env_steps": self.env_steps,
            "wall_s": round(wall, 4),
            "steps_per_s": steps / max(wall, 1e-9),
            "mean_reward": float(np.mean(rew)) if rew else math.nan,
            "mean_episode_length": float(np.mean(lens)) if lens else math.nan,
            "completion": float(np.mean(completions)) if completions else math.nan,
            "value_loss": loss.get("value", math.nan),
            "surrogate_loss": loss.get("surrogate", math.nan),
            "entropy": loss.get("entropy", math.nan),
            "action_std": float(self.alg.get_policy().output_std.detach().mean()),
        }

    def _truncate_progress(self) -> None:
        """Drop learning-curve rows newer than the restored checkpoint (a hard kill can leave some)."""
        truncate_progress(self.run, self.iterations_done, PROGRESS_FIELDS)

    def _append_progress(self, row: dict) -> None:
        if self.logger.disable_logs:
            return
        append_progress(self.run, {k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()},
                        PROGRESS_FIELDS)


@contextlib.contextmanager
def learner_threads(n: int, device) -> Iterator[None]:
    """Torch intra-op threads for the PPO update on a CPU (0: every core): the physics threads are idle then,
    while during the rollout the env keeps torch to its own setting (`TrackingEnvConfig.torch_threads`)."""
    if str(device) != "cpu":
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(n or os.cpu_count() or 1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM (kill, job schedulers) takes the same path as Ctrl-C, so the exit checkpoint is written."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def default_run_dir(cfg: TrainConfig) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{cfg.task}__{cfg.variant}__s{cfg.seed}__{stamp}"


def write_config(run: Path, cfg: TrainConfig, train_cfg: dict) -> None:
    budget = cfg.resolved_budget()
    payload = {"format": CONFIG_FORMAT, "train": config_to_dict(cfg), "rsl_rl": train_cfg,
               "budget": {"name": budget.name, "env_steps": budget.env_steps, "num_envs": budget.num_envs,
                          "steps_per_env": budget.steps_per_env, "iterations": budget.iterations}}
    write_text_atomic(run / CONFIG_FILE, json.dumps(payload, indent=2) + "\n")


def _rank() -> int:
    """Global rank under torchrun (0 without it)."""
    return int(os.environ.get("RANK", "0"))


def _per_rank(cfg: TrainConfig) -> TrainConfig:
    """Under torchrun (WORLD_SIZE > 1): `--device cuda` becomes `cuda:<LOCAL_RANK>`, seed + rank per process."""
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return cfg
    device = f"cuda:{os.environ.get('LOCAL_RANK', '0')}" if cfg.device == "cuda" else cfg.device
    return dataclasses.replace(cfg, device=device, seed=cfg.seed + _rank())


def build_runner(cfg: TrainConfig, run: Path, mode: str = "train") -> TeacherRunner:
    """The env (train references) and a fresh runner; the rsl_rl dict is deep-copied inside rsl_rl's runner."""
    cfg = _per_rank(cfg)
    seed_everything(cfg.seed)
    env = resolve_factory(cfg.env_factory)(cfg, mode, split_ids(cfg.split, "train"))
    return TeacherRunner(env, rsl_rl_cfg(cfg, run_name=run.name), run, cfg)


def train(cfg: TrainConfig, run: Path | None = None, progress: bool = True) -> Path:
    """Train a new run in `run` (default `runs/<task>__<variant>__s<seed>__<time>`); returns its path."""
    cfg.check()
    check_train_values(cfg)
    run = Path(run) if run is not None else default_run_dir(cfg)
    # everything that can fail on bad input (references, env, init weights) before the run folder exists, and a
    # checkpoint at once: no folder is left that can neither be resumed nor restarted
    check_run_folder(run)
    _check_refs(cfg)
    runner = build_runner(cfg, run)
    if cfg.init_from:
        init_weights(runner, Path(cfg.init_from))
    if _rank() == 0:  # torchrun: rank 0 owns the run folder
        run.mkdir(parents=True, exist_ok=True)
        write_config(run, cfg, rsl_rl_cfg(cfg, run_name=run.name))
        save_checkpoint(run, runner.state(), 0, periodic=False)
    with _sigterm_as_interrupt():
        runner.learn(cfg.resolved_budget().iterations, progress=progress)
    return run


def _check_refs(cfg: TrainConfig) -> None:
    """The references dextag's env reads, checked before anything is built (a test env factory reads its own)."""
    if cfg.env_factory == TrainConfig.env_factory:
        check_references(cfg.refs)


def init_weights(runner: TeacherRunner, source: Path) -> None:
    """Start `runner` from the actor + critic (normalisers and action std included) of `source`'s checkpoint:
    fine-tuning, e.g. pen-pickup -> pen (same obs and actions); optimiser, counters and curriculum start fresh."""
    try:
        runner.alg.load(load_checkpoint(source, map_location=runner.device), {"actor": True, "critic": True}, strict=True)
    except (KeyError, RuntimeError) as err:
        raise DextagError(f"--init-from {source}: expected a checkpoint of the same model and observation sizes, "
                          f"found {type(err).__name__}: {str(err).splitlines()[0]}") from None


def resume(run: Path, progress: bool = True) -> Path:
    """Continue `run` from its last checkpoint with its saved config, up to the budget's iteration count."""
    run = Path(run)
    cfg = load_config(run / CONFIG_FILE)
    cfg.check()
    check_train_values(cfg, str(run / CONFIG_FILE))
    _check_refs(cfg)
    runner = build_runner(cfg, run)
    if has_checkpoint(run):
        runner.restore(run)
    else:  # killed before its first checkpoint: start it again from iteration 0, same config
        print(f"{run}: no checkpoint yet, training restarts from iteration 0", file=sys.stderr)
        runner._truncate_progress()
        if cfg.init_from:
            init_weights(runner, Path(cfg.init_from))
        if _rank() == 0:
            save_checkpoint(run, runner.state(), 0, periodic=False)
    with _sigterm_as_interrupt():
        runner.learn(cfg.resolved_budget().iterations, progress=progress)
    return run


def load_policy(run: Path, env, device: str = "cpu"):
    """(deterministic inference policy, TrainConfig) of a run's last checkpoint on an env with its obs groups."""
    run = Path(run)
    cfg = load_config(run / CONFIG_FILE)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = OnPolicyRunner(env, rsl_rl_cfg(cfg), log_dir=None, device=device)
    state = load_checkpoint(run, map_location=device)
    runner.alg.load(state, {"actor": True}, strict=True)
    return runner.get_inference_policy(device), cfg

