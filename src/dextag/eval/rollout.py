"""Deterministic evaluation rollouts: every reference once from frame 0, per-reference metrics.

`rollout(env, act)` drives a `TrackingEnv` in eval mode (env i tracks reference i, from frame 0, no
augmentation) with `act(obs) -> (N,27)` until each env's first episode ends, and returns per-reference
Trajectory Completion, the paper's average per-step `Obj` and `Hand` rewards, and the contact-pattern
agreement: the mean tactile similarity r_tac between the simulated and the reference map over the
reference's contact frames (reference map non-zero), an automatic proxy for grasp naturalness.
The same loop with `act = lambda obs: env.reference_action()` gives the open-loop replay floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from dextag.errors import DextagError

Tensor = torch.Tensor


@dataclass
class RolloutResult:
    """Per-reference metrics, each (M,) in reference order `ids`."""

    ids: list[str]
    completion: np.ndarray  # in [0, 1]
    obj: np.ndarray  # mean per-step Obj reward (object pos + rot terms, unweighted)
    hand: np.ndarray  # mean per-step Hand reward (wrist pos + wrist rot + hand joints)
    agreement: np.ndarray  # mean r_tac over the reference's contact frames; NaN without contact frames
    steps: np.ndarray  # control steps of the episode
    termination: dict[str, int] = field(default_factory=dict)  # reason -> episodes ended by it
    ended_by: list[str] = field(default_factory=list)  # per reference: its termination reasons ("+"), or "end"

    def rows(self) -> list[dict]:
        ended_by = self.ended_by or [""] * len(self.ids)
        return [{"ref": rid, "completion": float(c), "obj": float(o), "hand": float(h), "agreement": float(a),
                 "steps": int(s), "ended_by": e}
                for rid, c, o, h, a, s, e in zip(self.ids, self.completion, self.obj, self.hand, self.agreement,
                                                 self.steps, ended_by)]


def rollout(env, act: Callable, on_step: Callable | None = None) -> RolloutResult:
    """Run reference i in env i until its first episode ends. `on_step(env, running (N,) bool)` after each step."""
    from dextag import tactile
    from dextag.envs.rewards import obj_hand_aggregates

    if env.cfg.mode != "eval":
        raise DextagError(f"evaluation: expected an env in eval mode, found mode {env.cfg.mode!r}")
    m = env.refs.num_refs
    if env.num_envs < m:
        raise DextagError(f"evaluation: expected num_envs >= {m} references, found {env.num_envs}")
    n = env.num_envs
    active = torch.zeros(n, dtype=torch.bool)
    active[:m] = True
    sums = {k: torch.zeros(n, dtype=torch.float64) for k in ("Obj", "Hand", "agree", "steps", "contact")}
    comp = torch.full((n,), math.nan, dtype=torch.float64)
    reasons: dict[str, int] = {}
    ended_by = ["end"] * m
    with torch.inference_mode():  # reset inside too: the env's buffers become inference tensors here
        obs = env.reset()
        while active.any():
            obs, _, done, _ = env.step(act(obs))
            done = done.bool().cpu()
            was = active.clone()
            agg = obj_hand_aggregates(env.last_reward_terms)
            sums["Obj"] += torch.where(was, agg["Obj"].double().cpu(), 0.0)
            sums["Hand"] += torch.where(was, agg["Hand"].double().cpu(), 0.0)
            sums["steps"] += was.double()
            # the frame just compared: env.t (for envs that did not reset this step)
            cont = was & ~done
            if cont.any():
                ref_map = env.refs.frame(env.ref_idx, env.t, names=("tactile",))["tactile"]
                contact = (ref_map.amax(-1) > 0).cpu() & cont
                sim = tactile.similarity_reward(env.tactile_map.reshape(-1, 24, 32), ref_map.reshape(-1, 24, 32))
                sums["agree"] += torch.where(contact, sim.double().cpu(), 0.0)
                sums["contact"] += contact.double()
            why: dict[int, list[str]] = {}
            for k, v in env.last_terminations.items():
                hit = v.cpu() & done & was
                reasons[k] = reasons.get(k, 0) + int(hit.sum())
                for i in hit[:m].nonzero().flatten().tolist():
                    why.setdefault(i, []).append(k)
            for i, ks in why.items():
                ended_by[i] = "+".join(ks)
            ended = was & done
            if ended.any():  # env i tracks reference i: its first episode's completion
                first = ended[:m]
                comp[:m][first] = env.reference_completion().cpu().double()[first]
            active &= ~done
            if on_step is not None:
                on_step(env, active)
    steps = sums["steps"][:m]
    contact = sums["contact"][:m]
    return RolloutResult(
        ids=list(env.refs.ids),
        completion=comp[:m].numpy(),
        obj=(sums["Obj"][:m] / steps.clamp_min(1)).numpy(),
        hand=(sums["Hand"][:m] / steps.clamp_min(1)).numpy(),
        agreement=torch.where(contact > 0, sums["agree"][:m] / contact.clamp_min(1), math.nan).numpy(),
        steps=steps.numpy().astype(np.int64),
        termination=reasons,
        ended_by=ended_by,
    )
