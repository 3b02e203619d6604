"""`dextag distill TEACHER_RUN --budget smoke|cpu|gpu [--out RUN]` or `dextag distill --resume RUN`:
DAgger distillation into the point-cloud student (`dextag.rl.dagger`); `dextag distill --eval RUN`: the
student's completion against its teacher's (`dextag.eval.student`). It trains (rl) and evaluates (eval), so
it lives in the layer above both."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import torch
import tyro

from dextag.errors import DextagError
from dextag.eval.student import evaluate
from dextag.rl.dagger import distill
from dextag.rl.distill_config import budget_config
from dextag.rl.run_dir import CONFIG_FILE
from dextag.rl.train import split_ids
from dextag.utils.atomic import write_text_atomic


@dataclass
class Args:
    teacher: tyro.conf.Positional[str | None] = None  # teacher run directory (`dextag train`)
    budget: str = "cpu"  # smoke | cpu | gpu (iterations x envs x steps, see rl.distill_config.DISTILL_BUDGETS)
    out: Path | None = None  # run folder (default runs/distill__<teacher>__s<seed>__<time>)
    resume: Path | None = None  # continue this distill run from its last checkpoint
    seed: int = 0
    split: str | None = None  # JSON {"train": [...], "eval": [...]}: distil on the train references
    beta0: float = 1.0
    beta_decay: float = 0.8
    iterations: int | None = None  # override the budget's
    num_envs: int | None = None
    steps_per_iter: int | None = None
    updates_per_iter: int | None = None  # minibatch updates per iteration (0: full epochs over the dataset)
    batch_size: int | None = None
    learning_rate: float | None = None
    learning_rate_final: float | None = None  # linear decay to this over the iterations
    buffer_size: int | None = None  # aggregated samples kept (FIFO)
    augment_scale: float | None = None  # SE(2) + scale augmentation of the rollouts (default: the teacher's)
    frame0_fraction: float | None = None  # share of episodes started at frame 0 (default: the teacher's)
    joint_loss_scales: tuple[float, float] | None = None  # rad (arm, hand): the fit weighs errors by 1/scale^2
    init_from: str | None = None  # a distill run whose student starts this one (same architecture)
    # student size and camera (the fit cost is mostly the PointNet: points x per-point widths)
    n_points: int | None = None  # points per cloud (camera.n_points)
    camera_size: tuple[int, int] | None = None  # ray-cast image width, height
    point_hidden: tuple[int, ...] | None = None  # PointNet per-point hidden widths
    point_latent: int | None = None  # PointNet output width
    eval: Path | None = None  # evaluate this distill run: student vs teacher completion (object-only terminations)
    eval_split: str = "train"  # with --split: which references to evaluate (train | eval)
    threads: int | None = 1  # torch intra-op threads (1 is fastest on a shared CPU)
    quiet: bool = False


def _overrides(args: Args) -> dict:
    """DistillConfig fields given on the command line (None: the budget preset's / the default);
    `camera` and `model` as dicts of their fields."""
    top = ("iterations", "num_envs", "steps_per_iter", "updates_per_iter", "batch_size", "learning_rate",
           "learning_rate_final", "buffer_size", "joint_loss_scales", "frame0_fraction",
           "augment_scale", "init_from")
    out = {k: getattr(args, k) for k in top if getattr(args, k) is not None}
    camera = {"n_points": args.n_points}
    if args.camera_size is not None:
        camera["width"], camera["height"] = args.camera_size
    model = {"point_hidden": args.point_hidden, "point_latent": args.point_latent}
    for key, fields in (("camera", camera), ("model", model)):
        given = {k: v for k, v in fields.items() if v is not None}
        if given:
            out[key] = given
    return out


def main(argv: list[str]) -> int:
    args = tyro.cli(Args, args=argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.eval is not None:
        result = evaluate(args.eval, split_ids(args.split, args.eval_split))
        tag = f"eval_{args.eval_split}" if args.split else "eval_all"
        write_text_atomic(args.eval / f"{tag}.json", json.dumps(result, indent=2) + "\n")
        print(f"student completion {result['student']['mean_completion']:.3f} vs teacher "
              f"{result['teacher']['mean_completion']:.3f} (object-only terminations) -> {args.eval / (tag + '.json')}")
        return 0
    if args.resume is not None:
        run = distill(None, args.resume, resume=True, progress=not args.quiet)
    else:
        if not args.teacher or not (Path(args.teacher) / CONFIG_FILE).is_file():
            raise DextagError(f"distill:TEACHER_RUN: expected a `dextag train` run directory, found {args.teacher!r}")
        cfg = budget_config(args.budget, teacher=str(args.teacher), seed=args.seed, split=args.split,
                            beta0=args.beta0, beta_decay=args.beta_decay, **_overrides(args))
        out = args.out or Path("runs") / f"distill__{Path(args.teacher).name}__s{args.seed}__{time.strftime('%Y%m%d-%H%M%S')}"
        run = distill(cfg, out, progress=not args.quiet)
    print(f"run: {run}")
    return 0
