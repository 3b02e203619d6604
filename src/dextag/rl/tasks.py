"""The task registry: named factories of `TrainConfig`, the presets that set a run's recipe, and the
ManipTrans-style baseline as a declared set of changes to a task.

- **Tasks** (`TASKS`): one per object (`pen`, `hammer`, `cup`, `spoon`, `stick`: the whole demo), the
  short-horizon `<object>-pickup` tasks, which keep each reference's approach + pickup (grasp and lift)
  frames, cut with the phase labels the references carry (`TrackingEnvConfig.phases`), and `pen-writing`
  (the whole pen demo judged at its tip while it writes).
- **Presets** (`PRESETS`): `cpu` (the default of `dextag train`) is the recipe measured to learn on a CPU
  budget; `paper` is the paper's settings at its budget; `smoke` checks the wiring in seconds.
- **Baselines** (`BASELINES`): `maniptrans` changes exactly the fields in `MANIPTRANS_FIELDS`; everything
  else (learner reward scale, curriculum compression, backend, budget) is the task's.

`make_config(task, preset, baseline)` composes them; `dextag train` then applies its flags on top.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Callable

from dextag.assets.objects import OBJECTS
from dextag.envs.augment import AugmentConfig
from dextag.envs.maniptrans import imitator_weights, maniptrans_weights
from dextag.envs.reference import PICKUP_PHASES
from dextag.errors import DextagError
from dextag.rl.config import MODEL_PRESETS, TrainConfig, train_env_config

PICKUP_SUFFIX = "-pickup"
PICKUP_OBJECTS = ("pen", "hammer")


def object_task(name: str) -> TrainConfig:
    """`<object>` (the whole demo) or `<object>-pickup` (approach + pickup) with the paper's env."""
    obj = name.removesuffix(PICKUP_SUFFIX)
    phases = PICKUP_PHASES if name.endswith(PICKUP_SUFFIX) else ()
    return TrainConfig(task=name, env=dataclasses.replace(train_env_config(), object=obj, phases=phases))


def pen_writing() -> TrainConfig:
    """The whole pen demo judged at the pen's tip while it writes: the tool-point reward (weight 4) and a
    training-only limit of 3 cm on the tip while writing (evaluation keeps the paper's limits). Measured on word
    variants of one demo (results/pen_letters): 59.9 / 84.2 % on train / held-out words and the tip 17.4 mm from
    the letters, vs 37.9 / 37.7 % and 22.9 mm with the reward alone and 35.8 / 43.5 %, 37.3 mm with neither."""
    cfg = object_task("pen")
    env = dataclasses.replace(cfg.env, rewards=dataclasses.replace(cfg.env.rewards, tool_point=4.0),
                              terminations=dataclasses.replace(cfg.env.terminations, tool_point_functional=0.03))
    return dataclasses.replace(cfg, task="pen-writing", env=env)


TASKS: dict[str, Callable[[], TrainConfig]] = {
    **{name: (lambda name=name: object_task(name)) for name in OBJECTS + tuple(o + PICKUP_SUFFIX for o in PICKUP_OBJECTS)},
    "pen-writing": pen_writing,
}


def paper(cfg: TrainConfig) -> TrainConfig:
    """The paper's settings: absolute joint targets, white exploration noise, SE(2) + scale augmentation,
    the paper-size networks at its 614 M-step budget."""
    env = dataclasses.replace(cfg.env, action_mode="absolute", augment=AugmentConfig())
    return dataclasses.replace(cfg, budget="paper", env=env, model=dataclasses.replace(MODEL_PRESETS["paper"]))


def cpu(cfg: TrainConfig) -> TrainConfig:
    """The CPU recipe: residual actions on the reference joints, small correlated exploration noise, no
    augmentation, a stronger tactile-gated pull onto the object (proximity weight 1.0, and a finger the glove says
    touches no longer tracks the demo's noisy fingertip position), small networks whose critic encodes the tactile
    maps, and a learner sized to 2 cores (2 PPO epochs of 4 minibatches over 1024 envs x 24 steps, every core
    during the update) at the `cpu` budget. Measured on pen-pickup at paper noise, 12 references, seed 0
    (results/paper_noise): at 2 M env steps 7/12 pens lifted with the pull vs 3/12 without it, 0/12 for the
    open-loop replay; the paper's settings learned no pickup at CPU budgets. The pickups need the glove's information
    in the references (results/paper_noise/ABLATION.md, 2 M steps): on references retargeted without it 0/12 for
    `full` and `no_tactile`; on the default ones 5/12 and 6/12."""
    rewards = dataclasses.replace(cfg.env.rewards, tactile_prox=1.0, fingertip_pos_on_contact=0.0)
    env = dataclasses.replace(cfg.env, action_mode="residual", augment=AugmentConfig().scaled(0.0), rewards=rewards)
    model = dataclasses.replace(MODEL_PRESETS["small"], init_std=0.1, noise_correlation=0.9, critic_tactile_latent=16)
    ppo = dataclasses.replace(cfg.ppo, num_learning_epochs=2, num_mini_batches=4)
    return dataclasses.replace(cfg, budget="cpu", env=env, model=model, ppo=ppo, learner_threads=0)


def smoke(cfg: TrainConfig) -> TrainConfig:
    """The CPU recipe at the `smoke` budget: a run that checks the wiring and learns nothing."""
    return dataclasses.replace(cpu(cfg), budget="smoke")


PRESETS: dict[str, Callable[[TrainConfig], TrainConfig]] = {"cpu": cpu, "paper": paper, "smoke": smoke}
DEFAULT_PRESET = "cpu"

# every field the ManipTrans-style baseline changes (dotted paths into TrainConfig): the rest is the task's
MANIPTRANS_FIELDS = ("env_class", "env.variant", "env.rewards", "env.rsi_max_start", "env.tactile_input", "maniptrans")


def maniptrans(cfg: TrainConfig, imitator_run: str | None = None) -> TrainConfig:
    """ManipTrans' residual policy on dextag's task (`dextag.envs.maniptrans`): no tactile rewards or input, its
    reward weights and contact term, RSI over 98 % of a sequence, its training terminations (`env_class`), on top
    of the frozen hand imitator of `imitator_run` (`maniptrans_imitator`; None: `--maniptrans.imitator-run`)."""
    env = dataclasses.replace(cfg.env, variant="no_tactile", rewards=maniptrans_weights(), rsi_max_start=0.98,
                              tactile_input=False)
    mt = dataclasses.replace(cfg.maniptrans, stage="residual", imitator_run=imitator_run or cfg.maniptrans.imitator_run)
    return dataclasses.replace(cfg, env_class="maniptrans", env=env, maniptrans=mt)


def maniptrans_imitator(cfg: TrainConfig) -> TrainConfig:
    """ManipTrans' hand imitator for `cfg` (a `maniptrans` config): the hand alone (ghost object, hand reward terms,
    no object inputs), at `maniptrans.imitator_budget` (None: the run's budget)."""
    mt = dataclasses.replace(cfg.maniptrans, stage="imitator", imitator_run=None)
    env = dataclasses.replace(cfg.env, rewards=imitator_weights())
    return dataclasses.replace(cfg, task=f"{cfg.task}-imitator", env=env, maniptrans=mt,
                               budget=cfg.maniptrans.imitator_budget or cfg.budget)


BASELINES: dict[str, Callable[[TrainConfig], TrainConfig]] = {"maniptrans": maniptrans}


def _pick(table: dict, name: str, what: str):
    if name not in table:
        raise DextagError(f"--{what}: expected one of {', '.join(table)}, found {name!r}")
    return table[name]


def make_config(task: str, preset: str = DEFAULT_PRESET, baseline: str | None = None) -> TrainConfig:
    """The registered `task` under `preset`, optionally turned into a baseline."""
    cfg = _pick(PRESETS, preset, "preset")(_pick(TASKS, task, "task")())
    return _pick(BASELINES, baseline, "baseline")(cfg) if baseline else cfg


def config_from_argv(argv: list[str]) -> TrainConfig:
    """The starting config named by the `--task/--preset/--baseline` flags of a command line (the field flags
    are applied on top of it by tyro)."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--task", default="pen")
    pre.add_argument("--preset", default=DEFAULT_PRESET)
    pre.add_argument("--baseline", default=None)
    known, _ = pre.parse_known_args(argv)
    return make_config(known.task, known.preset, known.baseline)
