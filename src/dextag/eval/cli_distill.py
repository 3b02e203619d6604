"""`dextag distill TEACHER_RUN --budget smoke|cpu|gpu [--out RUN]` or `dextag distill --resume RUN`:
DAgger distillation into the point-cloud student (`dextag.rl.dagger`); `dextag distill --eval RUN`: the
student's completion against its teacher's (`dextag.eval.student`). It trains (rl) and evaluates (eval), so
it lives in the layer above both."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import torch
import tyro

from dextag.errors import DextagError
from dextag.eval.student import evaluate
from dextag.rl.dagger import distill
from dextag.rl.distill_config import DistillConfig, budget_config
from dextag.rl.run_dir import CONFIG_FILE
from dextag.rl.train import split_ids
from dextag.utils.atomic import write_text_atomic


@dataclass
class DistillCommand:
    """Distil a teacher run into the point-cloud student; every field of the distill config is a flag on top of
    the `--budget` preset's."""

    teacher: tyro.conf.Positional[str | None] = None  # teacher run directory (`dextag train`)
    cfg: Annotated[DistillConfig, tyro.conf.arg(name="")] = field(default_factory=DistillConfig)
    budget: str = "cpu"  # smoke | cpu | gpu: the preset the config starts from (rl.distill_config.DISTILL_BUDGETS)
    out: Path | None = None  # run folder (default runs/distill__<teacher>__s<seed>__<time>)
    resume: Path | None = None  # continue this distill run from its last checkpoint
    eval: Path | None = None  # evaluate this distill run: student vs teacher completion (object-only terminations)
    eval_split: str = "train"  # with --split: which references to evaluate (train | eval)
    threads: int | None = 1  # torch intra-op threads (1 is fastest on a shared CPU)
    quiet: bool = False


def _budget(argv: list[str]) -> str:
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--budget", default="cpu")
    return pre.parse_known_args(argv)[0].budget


def main(argv: list[str]) -> int:
    args = tyro.cli(DistillCommand, args=argv, prog="dextag distill",
                    default=DistillCommand(cfg=budget_config(_budget(argv))))
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.eval is not None:
        result = evaluate(args.eval, split_ids(args.cfg.split, args.eval_split))
        tag = f"eval_{args.eval_split}" if args.cfg.split else "eval_all"
        write_text_atomic(args.eval / f"{tag}.json", json.dumps(result, indent=2) + "\n")
        print(f"student completion {result['student']['mean_completion']:.3f} vs teacher "
              f"{result['teacher']['mean_completion']:.3f} (object-only terminations) -> {args.eval / (tag + '.json')}")
        return 0
    if args.resume is not None:
        run = distill(None, args.resume, resume=True, progress=not args.quiet)
    else:
        if not args.teacher or not (Path(args.teacher) / CONFIG_FILE).is_file():
            raise DextagError(f"distill:TEACHER_RUN: expected a `dextag train` run directory, found {args.teacher!r}")
        cfg = dataclasses.replace(args.cfg, teacher=str(args.teacher))
        stamp = time.strftime("%Y%m%d-%H%M%S")
        out = args.out or Path("runs") / f"distill__{Path(args.teacher).name}__s{cfg.seed}__{stamp}"
        run = distill(cfg, out, progress=not args.quiet)
    print(f"run: {run}")
    return 0
