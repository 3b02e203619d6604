"""Independent train + evaluate jobs, dispatched in-process, on a local process pool, or through Ray.

A `Job` is one teacher run (`rl.config.TrainConfig`) and the splits to evaluate it on. `run_job` is
resumable: a finished job's result JSON is read back; a run folder without a result is resumed from
its last checkpoint. `run_jobs(jobs, workers, ray_address)` returns the results in job order, whichever
way they ran, so every report is built the same way.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import multiprocessing as mp
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from dextag.errors import DextagError
from dextag.eval.teacher import evaluate_run
from dextag.rl.config import config_from_dict
from dextag.rl.run_dir import CONFIG_FILE, LAST, checkpoint_dir
from dextag.rl.train import resume, train
from dextag.utils.atomic import write_text_atomic


@dataclass
class Job:
    name: str  # unique within the experiment; also the run folder's name
    train: dict  # rl.config.config_to_dict(TrainConfig)
    eval_splits: tuple[str, ...]  # e.g. ("train",) or ("train", "eval")
    run_dir: str
    result_path: str
    tags: dict  # experiment coordinates (variant, seed, ratio, split index, ...)


def run_job(job: Job, threads: int = 1) -> dict:
    """Train (or resume) and evaluate one job; returns and saves its result (with `tags`)."""
    result_path = Path(job.result_path)
    if result_path.exists():
        return json.loads(result_path.read_text())
    torch.set_num_threads(threads)
    run = Path(job.run_dir)
    start = time.perf_counter()
    progress = sys.stderr.isatty()
    if (run / CONFIG_FILE).exists() and (checkpoint_dir(run) / LAST).exists():
        resume(run, progress=progress)
    else:
        if (run / CONFIG_FILE).exists():  # killed before its first checkpoint: start over
            (run / CONFIG_FILE).unlink()
        train(config_from_dict(job.train), run, progress=progress)
    train_s = time.perf_counter() - start
    evals = {split: evaluate_run(run, split) for split in job.eval_splits}
    result = {"name": job.name, "tags": job.tags, "run": str(run), "train_s": train_s,
              "eval": {s: {"summary": e["summary"], "pickups": e.get("pickups"),
                           "replay_floor": e.get("replay_floor", {}).get("summary"),
                           "floor_pickups": e.get("replay_floor", {}).get("pickups"),
                           "per_reference": e["per_reference"]} for s, e in evals.items()}}
    write_text_atomic(result_path, json.dumps(result, indent=1) + "\n")
    return result


def _run_job_dict(job_dict: dict, threads: int) -> dict:  # picklable entry for pools and Ray
    return run_job(Job(**job_dict), threads)


def run_jobs(jobs: list[Job], workers: int = 1, ray_address: str | None = None, threads: int = 1) -> list[dict]:
    """Run every job; results in job order. `ray_address` ("auto" or "host:port") uses a Ray cluster."""
    payload = [dataclasses.asdict(j) for j in jobs]
    if ray_address:
        try:
            import ray
        except ImportError:
            raise DextagError("--ray: expected the `ray` package (pip install 'dextag[ray]'), found it missing") from None
        ray.init(address=ray_address, ignore_reinit_error=True)
        remote = ray.remote(num_cpus=threads)(_run_job_dict)
        return ray.get([remote.remote(p, threads) for p in payload])
    if workers <= 1:
        return [_run_job_dict(p, threads) for p in payload]
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        return list(pool.map(_run_job_dict, payload, [threads] * len(payload)))
