"""Evaluate a teacher training run: deterministic rollouts of every reference of a split from frame 0.

`evaluate_run(run, split)` writes `RUN/eval/<split>.json` (summary, per-reference rows, replay floor)
and `RUN/eval/<split>.csv` (one row per reference), and optionally videos under `RUN/eval/videos/`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from dextag.constants import CONTROL_DT
from dextag.errors import DextagError
from dextag.eval.metrics import summarize
from dextag.eval.report import plot_progress, write_csv
from dextag.eval.rollout import rollout
from dextag.eval.rollout_file import ROLLOUT_DIR, RolloutRecorder
from dextag.eval.video import TactileVideo
from dextag.rl.config import load_config
from dextag.rl.run_dir import CONFIG_FILE
from dextag.rl.train import load_policy, resolve_factory, split_ids
from dextag.utils.atomic import write_text_atomic

SPLITS = ("train", "eval", "all")


def eval_env(run: Path, split: str, refs: str | None = None):
    """(env in eval mode over the split's references, TrainConfig) of a run; `refs` instead of the run's file
    (the same references regenerated elsewhere)."""
    if split not in SPLITS:
        raise DextagError(f"--split: expected one of {', '.join(SPLITS)}, found {split!r}")
    cfg = load_config(Path(run) / CONFIG_FILE)
    if refs is not None:
        cfg = dataclasses.replace(cfg, refs=str(refs))
    if split != "all" and cfg.split is None and split == "eval":
        raise DextagError(f"{run}: --split eval needs a run trained with --split FILE, found none")
    ids = None if split == "all" else split_ids(cfg.split, split)
    return resolve_factory(cfg.env_factory)(cfg, "eval", ids), cfg


def video_references(result, replay, count: int) -> list[int]:
    """Reference indices to film: first those the policy picks up and the replay does not, then the rest."""
    def rank(i: int) -> tuple:
        gained = result.pickup is not None and result.pickup[i] == 1 and (replay is None or replay.pickup[i] != 1)
        return (not gained, i)
    return sorted(range(len(result.ids)), key=rank)[:count]


def evaluate_run(run: Path, split: str = "train", video: int = 0, floor: bool = True, refs: str | None = None,
                 rollouts: int = 16) -> dict:
    """Evaluate the run's last checkpoint on `split`; returns the JSON summary it writes. The first `rollouts`
    episodes are saved for playback (`dextag view RUN`) under RUN/eval/rollouts/<split>/."""
    run = Path(run)
    env, cfg = eval_env(run, split, refs)
    policy, _ = load_policy(run, env, device=cfg.device)
    # test doubles (the toy env of the experiment tests) have no robot state to record
    recorder = RolloutRecorder(env, rollouts) if rollouts > 0 and hasattr(env.state, "qpos") else None
    result = rollout(env, policy, on_step=recorder)
    out_dir = run / "eval"
    summary = {"run": str(run), "split": split, "task": cfg.task, "variant": cfg.variant, "seed": cfg.seed,
               "references": len(result.ids), "pickups": result.pickups,
               "pickup_references": int(np.isfinite(result.pickup).sum()),  # references with a pickup that lift
               "summary": summarize(result.rows()), "termination": result.termination, "per_reference": result.rows()}
    if recorder is not None:  # for playback in `dextag view RUN`
        summary["rollouts"] = [str(p) for p in recorder.write(out_dir / ROLLOUT_DIR / split, result.ids,
                                                              result.ended_by, env.refs.object)]
    replay = None
    if floor:  # the open-loop replay of the same references, same loop: the floor a policy must beat
        replay = rollout(env, lambda obs: env.reference_action())
        summary["replay_floor"] = {"summary": summarize(replay.rows()), "pickups": replay.pickups,
                                   "per_reference": replay.rows()}
    if video > 0:  # the deterministic policy again, filming the pickups the replay misses first
        hook = TactileVideo(env, video_references(result, replay, min(video, env.refs.num_refs)))
        rollout(env, policy, on_step=hook)
        summary["videos"] = [str(p) for p in hook.write(out_dir / "videos", result.ids, fps=1.0 / CONTROL_DT)]
    out_dir.mkdir(parents=True, exist_ok=True)
    floor_mean = summary.get("replay_floor", {}).get("summary", {}).get("completion", {}).get("mean")
    plot_progress(run, out_dir / "learning_curve.png", floor=floor_mean,
                  final=summary["summary"]["completion"]["mean"])
    summary = finite_or_none(summary)
    write_text_atomic(out_dir / f"{split}.json", json.dumps(summary, indent=1) + "\n")
    rows = result.rows()
    write_csv(out_dir / f"{split}.csv", tuple(rows[0]), rows)
    close = getattr(env, "close", None)
    if close is not None:
        close()
    return summary


def finite_or_none(obj):
    """The same structure with NaN / inf floats as None (strict JSON)."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
