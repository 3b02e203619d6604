"""`dextag train`: train a tactile-guided PPO teacher (see `dextag.rl.train`, budgets in `dextag.rl.budgets`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
import tyro

from dextag.errors import DextagError
from dextag.rl.budgets import resolve_budget
from dextag.rl.config import TrainConfig, model_preset
from dextag.rl.train import resume, train


@dataclass
class TrainArgs:
    """Train one teacher policy; `--resume RUN` continues RUN with its saved config (no other options)."""

    refs: str = ""  # reference HDF5 (retargeted demos)
    object: str = "pen"  # object task; `--task` overrides it
    task: str | None = None  # pen | hammer | pen-pickup | hammer-pickup | cup | spoon | stick
    variant: str = "full"  # full | prox_only | sim_only | geom_gated | no_tactile
    seed: int = 0
    split: str | None = None  # JSON {"train": [ids], "eval": [ids]}
    budget: str = "cpu"  # smoke | cpu | gpu | paper | <env steps>
    num_envs: int | None = None
    device: str = "cpu"
    action_mode: str = "absolute"  # absolute joint targets (paper) | residual (reference joints + 0.1 rad * a arm, 0.5 hand)
    frame0_fraction: float = 0.0  # share of training episodes started at frame 0 (evaluation's start); rest RSI
    tool_point_weight: float = 0.0  # reward weight of the pen tip's tracking (0: the paper's rewards)
    tool_point_limit: float = 0.0  # m; > 0: training episodes end when the pen tip is this far off while writing
    bank_fraction: float = 0.0  # share started from states the policy reached itself (after the grasp, where a
    # reference start drops the object); needs --augment-scale 0
    augment_scale: float = 1.0  # SE(2) + scale augmentation ranges x this (0: off)
    model: str | None = None  # network sizes: paper (~1.6 M actor parameters) | small; default: the budget's
    init_std: float | None = None  # initial action noise (normalised units); default: the model preset's
    noise_correlation: float = 0.0  # AR(1) coefficient of the exploration noise per control step (0: white)
    reward_scale: float = TrainConfig.reward_scale  # env reward x this for the learner
    init_from: str | None = None  # RUN (or checkpoint) whose actor + critic start this run, e.g. pen-pickup -> pen
    out: str | None = None  # run folder (default runs/<task>__<variant>__s<seed>__<time>)
    resume: str | None = None  # RUN folder to continue
    quiet: bool = False  # no progress bar
    threads: int | None = None  # torch intra-op threads (1 is fastest on a shared, oversubscribed CPU)
    save_every_s: float = TrainConfig.save_every_s  # periodic checkpoint interval, wall-clock seconds
    env_factory: str = TrainConfig.env_factory  # "module:function(cfg, mode, ids) -> VecEnv" (baselines, tests)


def main(argv: list[str]) -> int:
    args = tyro.cli(TrainArgs, args=argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.resume is not None:
        given = [f.name for f in dataclasses.fields(TrainArgs)
                 if f.name not in ("resume", "quiet", "threads") and getattr(args, f.name) != f.default]
        if given:
            raise DextagError(f"--resume {args.resume}: expected no other options (the run's config is reused), "
                              f"found --{', --'.join(given)}")
        run = resume(args.resume, progress=not args.quiet)
    else:
        if not args.refs:
            raise DextagError("--refs: expected a reference HDF5 file (retargeted demos), found nothing")
        model = model_preset(args.model or resolve_budget(args.budget).model)
        if args.init_std is not None:
            model = dataclasses.replace(model, init_std=args.init_std)
        if args.noise_correlation:
            model = dataclasses.replace(model, noise_correlation=args.noise_correlation)
        cfg = TrainConfig(refs=args.refs, task=args.task or args.object, variant=args.variant, seed=args.seed,
                          split=args.split, budget=args.budget, num_envs=args.num_envs, device=args.device,
                          env_factory=args.env_factory, save_every_s=args.save_every_s,
                          model=model, action_mode=args.action_mode, frame0_fraction=args.frame0_fraction,
                          bank_fraction=args.bank_fraction, tool_point_weight=args.tool_point_weight,
                          tool_point_limit=args.tool_point_limit,
                          augment_scale=args.augment_scale,
                          reward_scale=args.reward_scale, init_from=args.init_from)
        run = train(cfg, args.out, progress=not args.quiet)
    print(f"run: {run}")
    return 0
