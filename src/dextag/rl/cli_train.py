"""`dextag train`: train a tactile-guided PPO teacher (see `dextag.rl.train`; tasks and presets in
`dextag.rl.tasks`, budgets in `dextag.rl.budgets`).

    dextag train --task pen-pickup --refs R.h5 [--preset cpu|paper|smoke] [--baseline maniptrans] [FIELD flags]
    dextag train --resume RUN

`--task`, `--preset` and `--baseline` pick the starting config; every field of the config tree is then a
flag on top of it (`--env.rewards.tactile-prox 0.5`, `--env.terminations.table-force-schedule 0 500 ...`,
`--ppo.num-learning-epochs 3`, `--model.init-std 0.2`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import torch
import tyro

from dextag.errors import DextagError
from dextag.rl.config import TrainConfig
from dextag.rl.run_dir import CONFIG_FILE
from dextag.rl.tasks import BASELINES, DEFAULT_PRESET, PRESETS, TASKS, config_from_argv
from dextag.rl.train import resume, train


@dataclass
class TrainCommand:
    """Train one teacher policy: the task's config under a preset, with any field of the tree overridden."""

    cfg: Annotated[TrainConfig, tyro.conf.arg(name="")] = field(default_factory=TrainConfig)
    preset: str = DEFAULT_PRESET
    """Recipe: cpu (measured to learn on a CPU budget) | paper (the paper's settings and budget) | smoke."""
    baseline: str | None = None
    """A baseline method on the same task: maniptrans (`dextag.rl.tasks.MANIPTRANS_FIELDS` says what changes)."""
    out: str | None = None
    """Run folder (default runs/<task>__<variant>__s<seed>__<time>)."""
    quiet: bool = False
    """No progress bar."""
    threads: int | None = None
    """Torch intra-op threads (1 is fastest on a shared, oversubscribed CPU)."""


@dataclass
class ResumeCommand:
    """Continue RUN from its last checkpoint with its saved config (no other options)."""

    resume: str
    quiet: bool = False
    threads: int | None = None


RESUME_FLAGS = ("--resume", "--quiet", "--threads")


def main(argv: list[str]) -> int:
    if any(a == "--resume" or a.startswith("--resume=") for a in argv):
        given = [a.split("=")[0] for a in argv if a.startswith("--") and a.split("=")[0] not in RESUME_FLAGS]
        if given:
            raise DextagError(f"--resume: expected no other options (the run's config is reused), found {', '.join(given)}")
        args = tyro.cli(ResumeCommand, args=argv, prog="dextag train")
        if not Path(args.resume, CONFIG_FILE).is_file():
            raise DextagError(f"{args.resume}: expected a run folder of `dextag train` (with {CONFIG_FILE}), found "
                              f"{'no such folder' if not Path(args.resume).exists() else 'none'}")
        if args.threads is not None and args.threads < 1:
            raise DextagError(f"--threads: expected an integer >= 1, found {args.threads}")
        if args.threads:
            torch.set_num_threads(args.threads)
        run = resume(args.resume, progress=not args.quiet)
    else:
        base = config_from_argv(argv)
        cmd = tyro.cli(TrainCommand, args=argv, prog="dextag train", default=TrainCommand(cfg=base),
                       description=f"{__doc__}\nTasks: {', '.join(TASKS)}. Presets: {', '.join(PRESETS)}. "
                                   f"Baselines: {', '.join(BASELINES)}.")
        if cmd.threads:
            torch.set_num_threads(cmd.threads)
        if cmd.threads is not None and cmd.threads < 1:
            raise DextagError(f"--threads: expected an integer >= 1, found {cmd.threads}")
        if not cmd.cfg.refs:
            raise DextagError("--refs: expected a reference HDF5 file (retargeted demos), found nothing")
        run = train(cmd.cfg, cmd.out, progress=not cmd.quiet)
    print(f"run: {run}")
    return 0
