"""Open-loop replay: command the retargeted reference joints and see how far pure kinematics gets.

Every reference runs once from frame 0 (evaluation mode, no augmentation) with the action that commands
its next frame's 27 joints. The per-reference Trajectory Completion, the termination reasons and the mean
per-step rewards are the floor a learned policy must beat.

    python -m dextag.eval.replay --refs REFS.h5 [--out results/replay_pen.json] [--variant full]
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass

import torch
import tyro

from dextag.envs.config import TrackingEnvConfig
from dextag.envs.reference import ReferenceSet
from dextag.envs.tracking import TrackingEnv
from dextag.errors import DextagError
from dextag.eval.rollout import rollout
from dextag.utils.atomic import write_text_atomic


def replay(env) -> dict:
    """Run every env's reference once (env in eval mode, num_envs >= references). Returns a summary dict.

    Keys: `completion` {ref_id: float}, `mean_completion`, `termination` {reason: count}, `reward`
    {term: mean per step over the episodes}, `steps`. The loop is `eval.rollout.rollout` with the
    reference action; the per-term reward means are collected on each step.
    """
    if env.cfg.mode != "eval":
        raise DextagError("replay: expected an env in eval mode, found mode " + repr(env.cfg.mode))
    m = env.refs.num_refs
    sums: dict[str, float] = {}
    count = 0
    running = torch.arange(env.num_envs) < m  # envs beyond the references replay duplicates; only the first M count

    def add_terms(env, still_running):  # terms of the step just taken, over the envs that ran it
        nonlocal running, count
        for k, v in env.last_reward_terms.items():
            sums[k] = sums.get(k, 0.0) + float(v.cpu()[running].sum())
        count += int(running.sum())
        running = still_running.clone()

    result = rollout(env, lambda obs: env.reference_action(), on_step=add_terms)
    comp = torch.as_tensor(result.completion)
    return {
        "completion": {rid: float(c) for rid, c in zip(result.ids, comp.tolist())},
        "mean_completion": float(torch.nanmean(comp)) if m else math.nan,
        "termination": result.termination,
        "reward": {k: v / max(count, 1) for k, v in sums.items()},
        "steps": int(result.steps.max()) if m else 0,
    }


@dataclass
class Args:
    """Open-loop replay of a reference set on the tracking env."""

    refs: str
    out: str | None = None  # JSON summary (atomic); printed either way
    variant: str = "full"
    backend: str = "cpu"
    seed: int = 0


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(Args, args=argv)
    refs = ReferenceSet.from_file(args.refs)
    cfg = TrackingEnvConfig(object=refs.object, num_envs=refs.num_refs, variant=args.variant, mode="eval",
                            backend=args.backend, seed=args.seed)
    summary = replay(TrackingEnv(cfg, refs))
    summary["refs"] = args.refs
    text = json.dumps(summary, indent=1)
    if args.out:
        write_text_atomic(args.out, text + "\n")
    print(json.dumps({"mean_completion": summary["mean_completion"], "references": refs.num_refs}))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except DextagError as err:  # the CLI's one-line error, exit 2
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
