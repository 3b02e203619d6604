"""The paper's simulation experiments as resumable job sets, each ending in a markdown report.

- `ablation`: the five reward variants × seeds on one task (paper Table "Tactile reward ablation":
  Comp. %, Obj., Hand, mean ± std over seeds), plus the contact-pattern agreement per variant and the
  open-loop replay floor. Each run is evaluated on its training references from frame 0.
- `splits`: random train/eval splits of the references at ratios (1:9, 5:5, 9:1) × split seeds
  (paper Table "Generalizable retargeter": train / eval completion, mean ± std over splits).

Outputs under `--out`: `jobs/*.json` (one per finished run; what makes a rerun resume), `runs/*`,
`splits/*.json`, `<exp>.csv`, `report.md`, PNG plots.
"""

from __future__ import annotations

import dataclasses
import json
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import tyro

from dextag.data.store import open_dataset
from dextag.envs.obs import VARIANTS
from dextag.errors import DextagError
from dextag.eval.jobs import Job, run_jobs
from dextag.rl.config import TrainConfig, config_to_dict
from dextag.rl.tasks import DEFAULT_PRESET
from dextag.utils.atomic import write_text_atomic

PAPER_ORDER = ("full", "prox_only", "geom_gated", "no_tactile")  # the paper's completion ordering (pen, hammer)
LABELS = {"full": "Ours (full)", "prox_only": "Prox-only", "sim_only": "Sim-only", "geom_gated": "Geom-gated",
          "no_tactile": "w/o tactile"}


@dataclass
class ExperimentArgs:
    """Options shared by the experiments: the teacher config of every run (any `dextag train` flag) and the
    job pool."""

    train: Annotated[TrainConfig, tyro.conf.arg(name="")] = field(default_factory=TrainConfig)
    preset: str = DEFAULT_PRESET
    """Recipe of every run (`dextag train --preset`): cpu | paper | smoke."""
    out: str | None = None  # default results/<experiment>_<task>
    workers: int = 1  # local process pool size (runs in parallel)
    ray: str | None = None  # Ray address: "auto"/"host:port" (a cluster) or "local" (start one here); dispatch runs there
    threads: int = 1  # torch threads per run


@dataclass
class AblationArgs(ExperimentArgs):
    """Tactile reward ablation: every variant × `seeds` on one task; table Comp./Obj./Hand + agreement."""

    seeds: int = 5
    variants: tuple[str, ...] = VARIANTS
    summary: str | None = None  # JSON file whose `<task>` entry gets the pickups per seed and variant (merged)
    report_only: bool = False  # report the finished runs only: train nothing (e.g. while seeds are still missing)


@dataclass
class SplitsArgs(ExperimentArgs):
    """Train/eval splits of the references at `ratios`, `splits` random partitions each (variant full)."""

    ratios: str = "1:9,5:5,9:1"
    splits: int = 5  # partitions per ratio; split k uses seed `--seed` * 1000 + k and trains with seed + k
    student: bool = False  # also distil each split's teacher into a student (the paper's controller table)
    distill_budget: str = "cpu"  # DAgger preset of each student (rl.distill_config.DISTILL_BUDGETS) ...
    distill_iterations: int = 6  # ... with this many iterations


def _train_dict(a: ExperimentArgs, variant: str, seed: int, split: str | None) -> dict:
    """One run of the experiment: the base config with its variant, seed and split."""
    cfg = dataclasses.replace(a.train, seed=seed, split=split, env=dataclasses.replace(a.train.env, variant=variant))
    cfg.check()
    return config_to_dict(cfg)


def _job(out: Path, name: str, train: dict, splits: tuple[str, ...], tags: dict) -> Job:
    return Job(name=name, train=train, eval_splits=splits, run_dir=str(out / "runs" / name),
               result_path=str(out / "jobs" / f"{name}.json"), tags=tags)


def ablation_jobs(a: AblationArgs, out: Path) -> list[Job]:
    variants = tuple(a.variants)
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        raise DextagError(f"--variants: expected some of {', '.join(VARIANTS)}, found {', '.join(bad)}")
    return [_job(out, f"{v}__s{s}", _train_dict(a, v, s, None), ("all",), {"variant": v, "seed": s})
            for v in variants for s in range(a.seeds)]


def parse_ratios(text: str) -> list[tuple[int, int]]:
    out = []
    for part in text.split(","):
        try:
            a, b = (int(x) for x in part.split(":"))
        except ValueError:
            a = b = -1
        if a <= 0 or b <= 0:
            raise DextagError(f"--ratios: expected 'train:eval' pairs like 1:9,5:5,9:1, found {part!r}")
        out.append((a, b))
    return out


def reference_ids(refs: str) -> list[str]:
    """Ids of the retargeted demos (references) of a dataset, in file order."""
    ds = open_dataset(refs)
    ids = []
    for demo_id in ds.demo_ids:
        d = ds.load(demo_id)
        if d.arm_qpos is not None and d.hand_qpos is not None:
            ids.append(demo_id)
    if len(ids) < 2:
        raise DextagError(f"{refs}: expected >= 2 references for train/eval splits, found {len(ids)}")
    return ids


def split_references(ids: list[str], ratio: tuple[int, int], seed: int) -> dict[str, list[str]]:
    """A random train/eval partition at `ratio`; both sides non-empty."""
    shuffled = list(ids)
    random.Random(seed).shuffle(shuffled)
    n_train = min(len(ids) - 1, max(1, round(len(ids) * ratio[0] / sum(ratio))))
    return {"train": sorted(shuffled[:n_train]), "eval": sorted(shuffled[n_train:])}


def splits_jobs(a: SplitsArgs, out: Path, ids: list[str]) -> list[Job]:
    jobs, seed = [], a.train.seed
    for r in parse_ratios(a.ratios):
        for k in range(a.splits):
            name = f"r{r[0]}-{r[1]}__k{k}"
            split_file = out / "splits" / f"{name}.json"
            if not split_file.exists():  # written once: a resumed experiment keeps its partitions
                write_text_atomic(split_file, json.dumps(split_references(ids, r, seed * 1000 + k), indent=1))
            jobs.append(_job(out, name, _train_dict(a, "full", seed + k, str(split_file)), ("train", "eval"),
                             {"ratio": f"{r[0]}:{r[1]}", "split": k}))
    return jobs


def run(jobs: list[Job], a: ExperimentArgs) -> list[dict]:
    return run_jobs(jobs, workers=a.workers, ray_address=a.ray, threads=a.threads)
