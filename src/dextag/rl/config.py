"""Configuration of a teacher training run, and its translation into rsl_rl's nested dict.

`TrainConfig` is what `dextag train` resolves and saves as `RUN/config.json`; `rsl_rl_cfg(cfg)` builds
rsl_rl's `train_cfg` from it (the only place that knows rsl_rl's dict layout).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from dextag.envs.obs import critic_has_t_ref, obs_spec
from dextag.errors import DextagError
from dextag.rl.budgets import Budget, resolve_budget

TASK_SUFFIX_PICKUP = "-pickup"
OBJECT_TASKS = ("pen", "hammer", "cup", "spoon", "stick")
TASKS = OBJECT_TASKS + tuple(o + TASK_SUFFIX_PICKUP for o in ("pen", "hammer"))


@dataclass
class PPOConfig:
    """rsl_rl PPO hyper-parameters (the paper gives none; rsl_rl's locomotion defaults, entropy lowered)."""

    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.002
    learning_rate: float = 5e-4
    max_grad_norm: float = 1.0
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    # rsl_rl's default clips each value update to +-clip_param around the old prediction, so with returns of
    # O(10-100) the critic needs many iterations to fit; off here. Not shown to matter on its own at CPU
    # budgets (49 k steps on pen-pickup: 74.0 % with clipping, 69.3 % without + reward x0.1, floor 82.6 %)
    use_clipped_value_loss: bool = False


@dataclass
class ModelConfig:
    """Sizes of `rl.models.TactileTCNActor` / `TactileMLPCritic` (defaults: ~1.9 M actor parameters)."""

    actor_hidden: tuple[int, ...] = (1024, 512, 256)
    critic_hidden: tuple[int, ...] = (512, 512, 256)
    tactile_hidden: int = 256
    tactile_latent: int = 64
    tcn_channels: int = 128
    tcn_kernel: int = 3
    tcn_layers: int = 3
    tcn_latent: int = 128
    init_std: float = 0.3  # action noise in normalised joint units ([-1, 1] spans the joint range)
    noise_correlation: float = 0.0  # AR(1) coefficient of the rollout noise per control step (0: white, rsl_rl's)
    obs_normalization: bool = True


MODEL_PRESETS: dict[str, ModelConfig] = {
    "paper": ModelConfig(),  # ~1.64 M actor parameters on the tracking env (paper: 1.9 M)
    "small": ModelConfig(actor_hidden=(128, 128), critic_hidden=(128, 128), tactile_hidden=64, tactile_latent=16,
                         tcn_channels=16, tcn_latent=32),  # wiring tests and smoke runs
}


def model_preset(name: str) -> ModelConfig:
    if name not in MODEL_PRESETS:
        raise DextagError(f"--model: expected one of {', '.join(MODEL_PRESETS)}, found {name!r}")
    return dataclasses.replace(MODEL_PRESETS[name])


@dataclass
class TrainConfig:
    """One PPO teacher run. `task` names the object task (`pen`) or its short-horizon version (`pen-pickup`)."""

    refs: str = ""  # reference HDF5 (retargeted demos: hand_qpos + arm_qpos)
    task: str = "pen"
    variant: str = "full"
    seed: int = 0
    split: str | None = None  # JSON {"train": [...ids], "eval": [...ids]}; None = every reference trains
    budget: str = "cpu"
    num_envs: int | None = None  # None: the budget's
    steps_per_env: int | None = None  # None: the budget's
    device: str = "cpu"
    save_every_s: float = 180.0  # periodic atomic checkpoint interval (wall clock)
    save_every_it: int | None = None  # additionally every N iterations (tests)
    env_factory: str = "dextag.rl.env_factory:make_env"  # "module:function(cfg, mode, ids) -> VecEnv"
    action_mode: str = "absolute"  # env actions: absolute joint targets (paper) | residual on the reference joints
    frame0_fraction: float = 0.0  # share of training episodes started at frame 0, where evaluation starts
    bank_fraction: float = 0.0  # share started from states the policy reached itself (`envs.state_bank`)
    tool_point_weight: float = 0.0  # reward weight of the pen tip's tracking (`envs.rewards.tool_point`; 0: off)
    tool_point_limit: float = 0.0  # m; > 0: training episodes end when the pen tip is this far from the
    # reference's while it writes (`TerminationLimits.tool_point_functional`); evaluation keeps the paper's limits
    augment_scale: float = 1.0  # SE(2) + scale augmentation ranges x this (0: off; see envs.augment)
    reward_scale: float = 0.1  # env reward x this for the learner: per-step rewards ~0.5, returns O(10)
    init_from: str | None = None  # run (or checkpoint) whose actor + critic weights start this run; fresh optimiser
    ppo: PPOConfig = field(default_factory=PPOConfig)
    model: ModelConfig = field(default_factory=ModelConfig)

    @property
    def object(self) -> str:
        return self.task.removesuffix(TASK_SUFFIX_PICKUP)

    @property
    def pickup_only(self) -> bool:
        return self.task.endswith(TASK_SUFFIX_PICKUP)

    def resolved_budget(self) -> Budget:
        b = resolve_budget(self.budget)
        return dataclasses.replace(b, num_envs=self.num_envs or b.num_envs,
                                   steps_per_env=self.steps_per_env or b.steps_per_env)

    def check(self) -> None:
        if self.task not in TASKS:
            raise DextagError(f"--task: expected one of {', '.join(TASKS)}, found {self.task!r}")
        critic_has_t_ref(self.variant)  # raises with the list of variants
        if not self.augment_scale >= 0:
            raise DextagError(f"--augment-scale: expected >= 0, found {self.augment_scale}")
        if self.action_mode not in ("absolute", "residual"):
            raise DextagError(f"--action-mode: expected absolute or residual, found {self.action_mode!r}")
        if not 0.0 <= self.bank_fraction <= 1.0:
            raise DextagError(f"--bank-fraction: expected a share in [0, 1], found {self.bank_fraction}")
        if self.bank_fraction > 0 and self.augment_scale > 0:
            raise DextagError("--bank-fraction: expected --augment-scale 0 (a banked state is not augmented), "
                              f"found {self.augment_scale}")
        self.resolved_budget()


def config_to_dict(cfg: TrainConfig) -> dict:
    return dataclasses.asdict(cfg)


def config_from_dict(data: dict) -> TrainConfig:
    data = dict(data)
    ppo = PPOConfig(**data.pop("ppo", {}))
    model_d = dict(data.pop("model", {}))
    for key in ("actor_hidden", "critic_hidden"):
        if key in model_d:
            model_d[key] = tuple(model_d[key])
    return TrainConfig(**data, ppo=ppo, model=ModelConfig(**model_d))


def load_config(path: str | Path) -> TrainConfig:
    path = Path(path)
    try:
        return config_from_dict(json.loads(path.read_text())["train"])
    except (OSError, KeyError, TypeError, json.JSONDecodeError) as err:
        raise DextagError(f"{path}: expected a run config written by `dextag train`, found {err}") from None


def term_slices(spec: dict, group: str, names: tuple[str, ...]) -> list[list[int]]:
    """Column ranges `[[start, stop], ...]` of the named terms inside a flat obs group."""
    out, start = [], 0
    for name, shape in spec[group]:
        width = 1
        for s in shape:
            width *= s
        if name in names:
            out.append([start, start + width])
        start += width
    return out


def rsl_rl_cfg(cfg: TrainConfig, run_name: str = "") -> dict:
    """rsl_rl's `train_cfg` dict for `OnPolicyRunner` (pass a deep copy: rsl_rl writes into it)."""
    spec = obs_spec(cfg.variant)
    m = cfg.model
    budget = cfg.resolved_budget()
    critic_tactile = term_slices(spec, "critic", ("t_sim", "t_ref"))
    return {
        "num_steps_per_env": budget.steps_per_env,
        "save_interval": 10**9,  # checkpoints are ours (atomic, time-based): see rl.train
        "logger": "tensorboard",
        "run_name": run_name,
        "obs_groups": {"actor": ["policy", "future"], "critic": ["critic"]},
        "actor": {
            "class_name": "dextag.rl.models:TactileTCNActor",
            "hidden_dims": list(m.actor_hidden),
            "obs_normalization": m.obs_normalization,
            "future_group": "future",
            "tactile_slices": term_slices(spec, "policy", ("t_sim",)),
            "tactile_hidden": m.tactile_hidden,
            "tactile_latent": m.tactile_latent,
            "tcn_channels": m.tcn_channels,
            "tcn_kernel": m.tcn_kernel,
            "tcn_layers": m.tcn_layers,
            "tcn_latent": m.tcn_latent,
            "distribution_cfg": ({"class_name": "GaussianDistribution", "init_std": m.init_std}
                                 if m.noise_correlation == 0.0 else
                                 {"class_name": "dextag.rl.models:CorrelatedGaussianDistribution",
                                  "init_std": m.init_std, "correlation": m.noise_correlation}),
        },
        "critic": {
            "class_name": "dextag.rl.models:TactileMLPCritic",
            "hidden_dims": list(m.critic_hidden),
            "obs_normalization": m.obs_normalization,
            "tactile_slices": critic_tactile,
        },
        "algorithm": {"class_name": "PPO", **dataclasses.asdict(cfg.ppo)},
    }
