"""The env factory of `dextag.rl.train`: the run's env config (`TrainConfig.env`) over its references.

`make_env(cfg, mode, ids)`: `mode` "train" (the budget's env count, RSI, the config's terminations) or
"eval" (one env per reference from frame 0, judged by the paper's limits); `ids` the reference ids (None:
every reference of `cfg.refs`). Every method (dextag and its baselines) is built here, so they share the
learner's reward scale, the compressed table-force curriculum and the backend choice.
"""

from __future__ import annotations

import dataclasses

from dextag.envs.maniptrans import ManipTransEnv
from dextag.envs.reference import ReferenceSet
from dextag.envs.terminations import TerminationLimits
from dextag.envs.tracking import TrackingEnv
from dextag.errors import DextagError
from dextag.rl.budgets import curriculum_schedule
from dextag.rl.config import ENV_CLASSES, TrainConfig

ENV_CLASS = dict(zip(ENV_CLASSES, (TrackingEnv, ManipTransEnv), strict=True))  # `TrainConfig.env_class` -> class


def make_env(cfg: TrainConfig, mode: str, ids: list[str] | None, num_envs: int | None = None, student: bool = False,
             refs_path: str | None = None, seed: int | None = None):
    """The env of `cfg`'s task on its references.

    `num_envs` overrides the count (default: the budget's in train mode, one per reference in eval mode).
    `student=True`: the distillation env of the same task: object-only terminations and absolute actions
    (the student has no reference joints to add a residual to); `refs_path`/`seed` override the run's."""
    refs_path = refs_path or cfg.refs
    refs = ReferenceSet.from_file(refs_path, ids=ids, device=cfg.device)
    if refs.object != cfg.object:
        raise DextagError(f"{refs_path}: expected references of object {cfg.object!r} (task {cfg.task}), "
                          f"found {refs.object!r}")
    budget = cfg.resolved_budget()
    training = mode == "train" and not student
    # training uses the config's limits; evaluation and students the paper's (the completion metric)
    limits = cfg.env.terminations if training else TerminationLimits()
    limits = dataclasses.replace(limits, table_force_schedule=curriculum_schedule(limits.table_force_schedule, budget))
    env_cfg = dataclasses.replace(
        cfg.env, num_envs=num_envs or (budget.num_envs if mode == "train" else refs.num_refs), mode=mode,
        seed=cfg.seed if seed is None else seed, device=cfg.device, student=student, terminations=limits,
        # one backend switch: CUDA devices run MuJoCo Warp on the same MJCF, CPU runs mujoco.batch
        backend="warp" if str(cfg.device).startswith("cuda") else "cpu",
        action_mode="absolute" if student else cfg.env.action_mode)
    if cfg.env_class == "maniptrans":  # its stage (imitator: ghost object) and training terminations
        return ManipTransEnv(env_cfg, refs, maniptrans=cfg.maniptrans)
    return ENV_CLASS[cfg.env_class](env_cfg, refs)
