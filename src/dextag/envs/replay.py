"""Open-loop replay: command the retargeted reference joints and see how far pure kinematics gets.

Every reference runs once from frame 0 (evaluation mode, no augmentation) with the action that commands
its next frame's 27 joints. The per-reference Trajectory Completion, the termination reasons and the mean
per-step rewards are the floor a learned policy must beat.

    python -m dextag.envs.replay --refs REFS.h5 [--out results/replay_pen.json] [--variant full]
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import torch
import tyro

from dextag.errors import DextagError


def replay(env) -> dict:
    """Run every env's reference once (env in eval mode, num_envs >= references). Returns a summary dict.

    Keys: `completion` {ref_id: float}, `mean_completion`, `termination` {reason: count}, `reward`
    {term: mean per step over the episodes}, `steps`.
    """
    if env.cfg.mode != "eval":
        raise DextagError("replay: expected an env in eval mode, found mode " + repr(env.cfg.mode))
    m = env.refs.num_refs
    if env.num_envs < m:
        raise DextagError(f"replay: expected num_envs >= {m} references, found {env.num_envs}")
    env.reset()
    active = torch.ones(env.num_envs, dtype=torch.bool)
    active[m:] = False  # envs beyond the references replay duplicates; only the first M count
    reward_sums: dict[str, float] = {}
    reward_steps = 0
    reasons: dict[str, int] = {}
    steps = 0
    while active.any() and steps <= env.max_episode_length + 1:
        before = active.clone()
        _, _, done, extras = env.step(env.reference_action())
        steps += 1
        terms = env.last_reward_terms
        n = int(before.sum())
        for k, v in terms.items():
            reward_sums[k] = reward_sums.get(k, 0.0) + float(v[before].sum())
        reward_steps += n
        for k, v in env.last_terminations.items():
            reasons[k] = reasons.get(k, 0) + int((v & done & before).sum())
        active &= ~done
    comp = env.reference_completion()
    out = {
        "completion": {rid: float(c) for rid, c in zip(env.refs.ids, comp.tolist())},
        "mean_completion": float(torch.nanmean(comp)) if m else math.nan,
        "termination": reasons,
        "reward": {k: v / max(reward_steps, 1) for k, v in reward_sums.items()},
        "steps": steps,
    }
    return out


@dataclass
class Args:
    """Open-loop replay of a reference set on the tracking env."""

    refs: str
    out: str | None = None  # JSON summary (atomic); printed either way
    variant: str = "full"
    backend: str = "cpu"
    seed: int = 0


def main(argv: list[str] | None = None) -> int:
    from dextag.envs.reference import ReferenceSet
    from dextag.envs.tracking import TrackingEnv, TrackingEnvConfig
    from dextag.utils.atomic import write_text_atomic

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
    import sys

    try:
        sys.exit(main(sys.argv[1:]))
    except DextagError as err:  # the CLI's one-line error, exit 2
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
