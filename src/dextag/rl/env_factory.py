"""The default env factory of `dextag.rl.train`: a `TrackingEnv` over the run's references.

`make_env(cfg, mode, ids)`: `mode` "train" (the budget's env count, RSI) or "eval" (one env per
reference, frame 0); `ids` the reference ids (None: every reference of `cfg.refs`). Short-horizon tasks
(`<object>-pickup`) cut every reference after its approach + pickup (grasp and lift) segments, using the
demo's phase labels (`data.demo.PHASES`).
"""

from __future__ import annotations

import numpy as np
import torch

from dextag.constants import CONTROL_DT
from dextag.data.demo import PHASES
from dextag.errors import DextagError

PICKUP_PHASES = ("approach", "pickup")  # synth: pickup = close the grasp, then lift


def pickup_end_time(t: np.ndarray, phase: np.ndarray | None, source: str) -> float:
    """Time (s, from the demo's first frame) where the first phase after approach + pickup begins."""
    if phase is None or not np.any(phase):
        raise DextagError(f"{source}: expected phase labels for a pickup task, found none")
    keep = np.isin(phase, [PHASES.index(p) for p in PICKUP_PHASES])
    later = np.nonzero(~keep & (phase > PHASES.index(PICKUP_PHASES[-1])))[0]
    end = int(later[0]) if len(later) else len(t)
    if end < 2:
        raise DextagError(f"{source}: expected approach/pickup frames before phase {PHASES[phase[0]]!r}, found none")
    return float(t[end - 1] - t[0])


def pickup_lengths(path: str, ids: list[str], lengths: torch.Tensor, control_dt: float = CONTROL_DT) -> torch.Tensor:
    """(M,) reference lengths in control frames, cut at the end of the pickup segment of each demo."""
    from dextag.data.store import open_dataset

    ds = open_dataset(path)
    out = lengths.clone()
    for m, demo_id in enumerate(ids):
        d = ds.load(demo_id)
        end_frame = int(round(pickup_end_time(np.asarray(d.t), d.phase, f"{path}:{demo_id}") / control_dt)) + 1
        out[m] = min(int(lengths[m]), max(end_frame, 2))
    return out


def make_env(cfg, mode: str, ids: list[str] | None, num_envs: int | None = None, student: bool = False,
             refs_path: str | None = None, seed: int | None = None):
    """`TrackingEnv` for `cfg` (a `rl.config.TrainConfig`): the run's task, references and augmentation.

    `num_envs` overrides the count (default: the budget's in train mode, one per reference in eval mode).
    `student=True`: the distillation env of the same task: object-only terminations and absolute actions
    (the student has no reference joints to add a residual to); `refs_path`/`seed` override the run's."""
    from dextag.envs.augment import AugmentConfig
    from dextag.envs.rewards import RewardWeights
    from dextag.envs.reference import ReferenceSet
    from dextag.envs.terminations import TerminationLimits
    from dextag.envs.tracking import TrackingEnv, TrackingEnvConfig
    from dextag.rl.budgets import curriculum_schedule

    refs_path = refs_path or cfg.refs
    refs = ReferenceSet.from_file(refs_path, ids=ids, device=cfg.device)
    if refs.object != cfg.object:
        raise DextagError(f"{refs_path}: expected references of object {cfg.object!r} (task {cfg.task}), "
                          f"found {refs.object!r}")
    if cfg.pickup_only:
        refs.lengths = pickup_lengths(refs_path, refs.ids, refs.lengths.cpu()).to(refs.lengths.device)
    budget = cfg.resolved_budget()
    num_envs = num_envs or (budget.num_envs if mode == "train" else refs.num_refs)
    limits = TerminationLimits(table_force_schedule=curriculum_schedule(TerminationLimits.table_force_schedule, budget),
                               tool_point_functional=cfg.tool_point_limit if mode == "train" and not student else 0.0)
    # One backend switch: CUDA devices run MuJoCo Warp on the same MJCF, CPU runs mujoco.batch.
    backend = "warp" if str(cfg.device).startswith("cuda") else "cpu"
    env_cfg = TrackingEnvConfig(object=cfg.object, num_envs=num_envs, variant=cfg.variant, mode=mode,
                                seed=cfg.seed if seed is None else seed, device=cfg.device, print_spec=False,
                                student=student, action_mode="absolute" if student else cfg.action_mode,
                                backend=backend, rsi_frame0_fraction=cfg.frame0_fraction,
                                rsi_bank_fraction=cfg.bank_fraction if not student else 0.0,
                                rewards=RewardWeights(tool_point=cfg.tool_point_weight),
                                reward_scale=cfg.reward_scale, terminations=limits,
                                augment=AugmentConfig().scaled(cfg.augment_scale))
    return TrackingEnv(env_cfg, refs)
