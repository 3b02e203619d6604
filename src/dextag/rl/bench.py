"""`dextag bench ppo`: end-to-end PPO throughput (env steps/s including the learner) on the tracking env.

The env is built like `dextag bench env` (references holding the home pose unless `--refs`); the
runner is rsl_rl's with the teacher models of `dextag.rl.models`. Timed: `iterations` full PPO
iterations (rollout + GAE + update). Also timed in the same run: the rollout alone (policy inference +
env steps), so the learner's share is visible. The last output line is the JSON result.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import time
from dataclasses import dataclass

import torch
import tyro
from rsl_rl.runners import OnPolicyRunner

from dextag.envs.bench import Args as EnvArgs
from dextag.envs.bench import build
from dextag.errors import DextagError
from dextag.rl.config import TrainConfig, model_preset, rsl_rl_cfg, train_env_config
from dextag.rl.models import parameter_count
from dextag.utils.bench import record


@dataclass
class Args:
    """Benchmark PPO at `envs` worlds."""

    envs: int = 128
    steps_per_env: int = 24
    iterations: int = 3  # timed PPO iterations (after one warm-up iteration)
    model: str = "paper"  # paper | small (dextag.rl.config.MODEL_PRESETS)
    variant: str = "full"
    object: str = "pen"
    backend: str = "cpu"
    refs: str | None = None
    threads: int = 1  # torch intra-op threads for the learner (1 is fastest on a shared 2-core box)
    device: str = "cpu"
    seed: int = 0
    no_record: bool = False


def main(argv: list[str]) -> int:
    args = tyro.cli(Args, args=argv)
    if args.envs < 1 or args.iterations < 1:
        raise DextagError(f"bench ppo:--envs/--iterations: expected >= 1, found {args.envs}/{args.iterations}")
    torch.manual_seed(args.seed)
    env, _, points = build(EnvArgs(envs=args.envs, backend=args.backend, object=args.object, variant=args.variant,
                                   refs=args.refs, seed=args.seed))
    torch.set_num_threads(args.threads)
    env_cfg = dataclasses.replace(train_env_config(), object=args.object, variant=args.variant)
    cfg = TrainConfig(task=args.object, num_envs=args.envs, steps_per_env=args.steps_per_env, device=args.device,
                      env=env_cfg, model=model_preset(args.model))
    with contextlib.redirect_stdout(io.StringIO()):
        runner = OnPolicyRunner(env, rsl_rl_cfg(cfg), log_dir=None, device=args.device)
        runner.learn(num_learning_iterations=1)  # warm-up
        t0 = time.perf_counter()
        runner.learn(num_learning_iterations=args.iterations)
        t_ppo = time.perf_counter() - t0
    steps = args.envs * args.steps_per_env * args.iterations
    policy = runner.get_inference_policy(args.device)
    obs = env.get_observations()
    t0 = time.perf_counter()
    with torch.inference_mode():
        for _ in range(args.steps_per_env * args.iterations):
            obs, _, _, _ = env.step(policy(obs))
    t_roll = time.perf_counter() - t0
    record("ppo", {
        "backend": args.backend, "device": args.device, "envs": args.envs, "steps_per_env": args.steps_per_env,
        "iterations": args.iterations, "model": args.model, "actor_params": parameter_count(runner.alg.actor),
        "critic_params": parameter_count(runner.alg.critic), "tactile_points": points, "threads": args.threads,
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "ppo_steps_per_s": round(steps / t_ppo, 1), "rollout_steps_per_s": round(steps / t_roll, 1),
        "learner_share": round(max(0.0, 1.0 - t_roll / t_ppo), 3),
    }, append=not args.no_record)
    return 0
