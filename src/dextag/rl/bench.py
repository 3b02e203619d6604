"""`dextag bench ppo`: end-to-end PPO throughput (env steps/s including the learner) on the tracking env.

The env is built like `dextag bench env` (references holding the home pose unless `--refs`); the learner is
`dextag train`'s (`rl.train.TeacherRunner` with a `--preset`'s models, PPO settings and learner threads).
Timed in one run, after a warm-up iteration: `iterations` full PPO iterations (rollout + GAE + update), the
rollout alone (policy inference + env steps), and the bare physics of as many control steps at the same
env count, so `learner_share` and `ppo_over_physics` compare like with like. The last output line is the JSON.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from dataclasses import dataclass

import torch
import tyro

from dextag.envs.bench import Args as EnvArgs
from dextag.envs.bench import build
from dextag.errors import DextagError
from dextag.rl.config import MODEL_PRESETS, rsl_rl_cfg
from dextag.rl.models import parameter_count
from dextag.rl.tasks import make_config
from dextag.rl.train import TeacherRunner
from dextag.utils.bench import record


@dataclass
class Args:
    """Benchmark `dextag train`'s PPO at `envs` worlds."""

    envs: int = 1024
    steps_per_env: int = 24
    iterations: int = 3  # timed PPO iterations (after one warm-up iteration)
    preset: str = "cpu"  # the learner of `dextag train --preset` (PPO settings, model, learner threads)
    model: str | None = None  # network preset instead of the preset's: paper | small (rl.config.MODEL_PRESETS)
    variant: str = "full"
    object: str = "pen"
    backend: str = "cpu"
    refs: str | None = None
    device: str = "cpu"
    seed: int = 0
    no_record: bool = False


def main(argv: list[str]) -> int:
    args = tyro.cli(Args, args=argv)
    if args.envs < 1 or args.iterations < 1 or args.steps_per_env < 1:
        raise DextagError(f"bench ppo:--envs/--iterations/--steps-per-env: expected >= 1, found "
                          f"{args.envs}/{args.iterations}/{args.steps_per_env}")
    if args.model is not None and args.model not in MODEL_PRESETS:
        raise DextagError(f"bench ppo:--model: expected one of {', '.join(MODEL_PRESETS)}, found {args.model!r}")
    torch.manual_seed(args.seed)
    env, backend, points = build(EnvArgs(envs=args.envs, backend=args.backend, object=args.object,
                                         variant=args.variant, refs=args.refs, seed=args.seed))
    cfg = make_config(args.object, args.preset)
    cfg = dataclasses.replace(cfg, num_envs=args.envs, steps_per_env=args.steps_per_env, device=args.device,
                              env=dataclasses.replace(cfg.env, variant=args.variant), save_every_s=1e9)
    if args.model is not None:
        cfg.model = dataclasses.replace(MODEL_PRESETS[args.model], init_std=cfg.model.init_std,
                                        noise_correlation=cfg.model.noise_correlation,
                                        critic_tactile_latent=cfg.model.critic_tactile_latent)
    steps = args.envs * args.steps_per_env * args.iterations
    with tempfile.TemporaryDirectory() as run:
        runner = TeacherRunner(env, rsl_rl_cfg(cfg), run, cfg)
        runner.learn(1, progress=False)  # warm-up
        t0 = time.perf_counter()
        runner.learn(1 + args.iterations, progress=False)
        t_ppo = time.perf_counter() - t0
    policy = runner.get_inference_policy(args.device)
    obs = env.get_observations()
    t0 = time.perf_counter()
    with torch.inference_mode():
        for _ in range(args.steps_per_env * args.iterations):
            obs, _, _, _ = env.step(policy(obs))
    t_roll = time.perf_counter() - t0
    lo, hi = env.ctrl_low.numpy(), env.ctrl_high.numpy()
    g = torch.Generator().manual_seed(args.seed)
    t0 = time.perf_counter()
    for _ in range(args.steps_per_env * args.iterations):
        backend.physics_step(lo + torch.rand(args.envs, 27, generator=g).numpy() * (hi - lo))
    t_phys = time.perf_counter() - t0
    record("ppo", {
        "backend": args.backend, "device": args.device, "envs": args.envs, "steps_per_env": args.steps_per_env,
        "iterations": args.iterations, "preset": args.preset, "model": args.model or "preset",
        "actor_params": parameter_count(runner.alg.actor), "critic_params": parameter_count(runner.alg.critic),
        "ppo_epochs_x_minibatches": f"{cfg.ppo.num_learning_epochs}x{cfg.ppo.num_mini_batches}",
        "learner_threads": cfg.learner_threads or os.cpu_count(), "tactile_points": points,
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "ppo_steps_per_s": round(steps / t_ppo, 1), "rollout_steps_per_s": round(steps / t_roll, 1),
        "physics_ctrl_steps_per_s": round(steps / t_phys, 1),
        "learner_share": round(max(0.0, 1.0 - t_roll / t_ppo), 3), "ppo_over_physics": round(t_phys / t_ppo, 3),
    }, append=not args.no_record)
    return 0
