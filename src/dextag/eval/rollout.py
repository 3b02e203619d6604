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

from dextag import tactile
from dextag.envs.rewards import obj_hand_aggregates

from dextag.constants import LIFT_HEIGHT
from dextag.envs.reference import PICKUP_PHASES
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
    # lift success: the object rose `pickup_lift` above its start and the episode tracked the reference to the
    # end of its pickup phase (`pickup`: NaN without phase labels); the highest lift (m)
    pickup: np.ndarray | None = None
    lift: np.ndarray | None = None
    # (M,5) m: mean distal-pad-to-object distance of each finger over the frames the reference's glove map shows
    # that finger touching (NaN: never)
    tip_dist_on_contact: np.ndarray | None = None
    # finger contact agreement: F1 of the simulated map's fingertip gates against the glove's, over the
    # reference's contact frames (NaN: none). r_tac (`agreement`) reads ~0.99 for every policy: the maps are mostly
    # zeros; this asks whether the robot touches with the fingers the human touched with.
    contact_f1: np.ndarray | None = None

    def rows(self) -> list[dict]:
        n = len(self.ids)
        ended_by = self.ended_by or [""] * n
        pickup = self.pickup if self.pickup is not None else np.full(n, np.nan)
        lift = self.lift if self.lift is not None else np.full(n, np.nan)
        tips = self.tip_dist_on_contact if self.tip_dist_on_contact is not None else np.full((n, 5), np.nan)
        f1 = self.contact_f1 if self.contact_f1 is not None else np.full(n, np.nan)
        return [{"ref": rid, "completion": float(c), "pickup": float(p), "obj": float(o), "hand": float(h),
                 "agreement": float(a), "contact_f1": float(f), "steps": int(s), "ended_by": e,
                 "lift_mm": round(1000 * float(lf), 1),
                 **{f"tip{i + 1}_contact_mm": round(1000 * float(d), 1) for i, d in enumerate(tip)}}
                for rid, c, p, o, h, a, f, s, e, lf, tip in zip(self.ids, self.completion, pickup, self.obj, self.hand,
                                                                self.agreement, f1, self.steps, ended_by, lift, tips)]

    @property
    def pickups(self) -> int:
        return int(np.nansum(self.pickup)) if self.pickup is not None else 0


def rollout(env, act: Callable, on_step: Callable | None = None) -> RolloutResult:
    """Run reference i in env i until its first episode ends. `on_step(env, running (N,) bool)` after each step."""
    if env.cfg.mode != "eval":
        raise DextagError(f"evaluation: expected an env in eval mode, found mode {env.cfg.mode!r}")
    m = env.refs.num_refs
    if env.num_envs < m:
        raise DextagError(f"evaluation: expected num_envs >= {m} references, found {env.num_envs}")
    n = env.num_envs
    active = torch.zeros(n, dtype=torch.bool)
    active[:m] = True
    sums = {k: torch.zeros(n, dtype=torch.float64) for k in ("Obj", "Hand", "agree", "steps", "contact")}
    lift = torch.zeros(n, dtype=torch.float64)
    tip_sum, tip_count = torch.zeros(n, 5, dtype=torch.float64), torch.zeros(n, 5, dtype=torch.float64)
    gate_hits = {k: torch.zeros(n, dtype=torch.float64) for k in ("tp", "fp", "fn")}  # finger gates, sim vs glove
    comp = torch.full((n,), math.nan, dtype=torch.float64)
    reasons: dict[str, int] = {}
    ended_by = ["end"] * m
    with torch.inference_mode():  # reset inside too: the env's buffers become inference tensors here
        obs = env.reset()
        z0 = env.state.object_pos[:, 2].double().cpu()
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
                lift = torch.maximum(lift, torch.where(cont, env.state.object_pos[:, 2].double().cpu() - z0, 0.0))
                ref_fingers = tactile.fingertip_gates(ref_map).cpu()  # (N,5): the glove's finger gates
                touching = ref_fingers & cont[:, None]
                tip_sum += torch.where(touching, env.state.fingertip_dist.double().cpu(), 0.0)
                tip_count += touching.double()
                for k, v in finger_gate_hits(tactile.fingertip_gates(env.tactile_map.reshape(ref_map.shape)).cpu(),
                                             ref_fingers, contact).items():
                    gate_hits[k] += v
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
        pickup=pickups(env.refs, steps.numpy(), ended_by, lift[:m].numpy()),
        lift=lift[:m].numpy(),
        tip_dist_on_contact=torch.where(tip_count > 0, tip_sum / tip_count.clamp_min(1), math.nan)[:m].numpy(),
        contact_f1=contact_f1(gate_hits)[:m].numpy(),
    )


def finger_gate_hits(sim: torch.Tensor, ref: torch.Tensor, frames: torch.Tensor) -> dict[str, torch.Tensor]:
    """(N,5) bool finger gates of the simulated and the reference map, (N,) frames to count -> (N,) counts of
    fingers touching in both (tp), only in simulation (fp), only in the reference (fn)."""
    on = frames[:, None]
    return {"tp": (sim & ref & on).sum(1).double(), "fp": (sim & ~ref & on).sum(1).double(),
            "fn": (~sim & ref & on).sum(1).double()}


def contact_f1(hits: dict[str, torch.Tensor]) -> torch.Tensor:
    """F1 = 2 tp / (2 tp + fp + fn) per env; NaN where no finger touched in either map."""
    denom = 2 * hits["tp"] + hits["fp"] + hits["fn"]
    return torch.where(denom > 0, 2 * hits["tp"] / denom.clamp_min(1), math.nan)


def pickups(refs, steps: np.ndarray, ended_by: list[str], lift: np.ndarray) -> np.ndarray:
    """(M,) 1.0 where the episode lifted the object (at least `LIFT_HEIGHT`, or 80 % of the reference's own lift
    if that is lower) and tracked the reference to the end of its pickup phase; 0.0 where not; NaN where the
    reference has no phase labels or does not lift the object itself."""
    try:
        end = refs.leading_phases(PICKUP_PHASES).cpu().numpy()
    except DextagError:
        return np.full(len(steps), np.nan)
    z = refs.object_pos[..., 2].cpu().numpy()
    frames = np.arange(z.shape[1])[None]
    ref_lift = np.where(frames < end[:, None], z - z[:, :1], -np.inf).max(axis=1)
    # tracked through the segment's last frame (end - 1): a later termination, or the time-out at that frame
    carried = (steps > end - 1) | ((steps == end - 1) & np.array([e == "end" for e in ended_by]))
    lifted = lift >= np.minimum(LIFT_HEIGHT, 0.8 * ref_lift)
    return np.where(ref_lift > 0.2 * LIFT_HEIGHT, (carried & lifted).astype(float), np.nan)
