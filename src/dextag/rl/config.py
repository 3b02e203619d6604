"""The config tree of a teacher training run, and its translation into rsl_rl's nested dict.

`TrainConfig` (env + ppo + model + budget) is what `dextag train` resolves and saves as `RUN/config.json`;
`rsl_rl_cfg(cfg)` builds rsl_rl's `train_cfg` from it (the only place that knows rsl_rl's dict layout).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from dextag.envs.augment import AugmentConfig
from dextag.envs.obs import critic_has_t_ref, obs_spec
from dextag.envs.reference import PICKUP_PHASES
from dextag.envs.config import TrackingEnvConfig
from dextag.envs.maniptrans import ManipTransConfig, hand_only_columns
from dextag.errors import DextagError
from dextag.rl.budgets import Budget, resolve_budget
from dextag.rl.imitator import maniptrans_actor_cfg
from dextag.utils.dataclass_io import from_dict, to_dict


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
    # > 0: the critic encodes each tactile map (t_sim, t_ref) with a shared tactile_hidden -> this encoder instead
    # of taking the 2 x 768 raw values into its first layer (0: raw, the first runs' critic)
    critic_tactile_latent: int = 0
    init_std: float = 0.3  # action noise in normalised joint units ([-1, 1] spans the joint range)
    noise_correlation: float = 0.0  # AR(1) coefficient of the rollout noise per control step (0: white, rsl_rl's)
    obs_normalization: bool = True


MODEL_PRESETS: dict[str, ModelConfig] = {
    "paper": ModelConfig(),  # ~1.64 M actor parameters on the tracking env (paper: 1.9 M)
    "small": ModelConfig(actor_hidden=(128, 128), critic_hidden=(128, 128), tactile_hidden=64, tactile_latent=16,
                         tcn_channels=16, tcn_latent=32),  # wiring tests and smoke runs
}


def train_env_config() -> TrackingEnvConfig:
    """The env part of a run's config: the paper's env; the learner sees rewards x 0.1 (returns O(10))."""
    return TrackingEnvConfig(reward_scale=0.1, print_spec=False)


@dataclass
class TrainConfig:
    """One PPO teacher run: the env (task, rewards, terminations, augmentation, resets), the learner and the
    budget. `dextag.rl.tasks` makes one per task and preset; `dextag train` exposes every field as a flag."""

    refs: str = ""  # reference HDF5 (retargeted demos: hand_qpos + arm_qpos)
    task: str = "pen"  # the registered task this config was made from (`dextag.rl.tasks`); names the run
    seed: int = 0
    split: str | None = None  # JSON {"train": [...ids], "eval": [...ids]}; None = every reference trains
    budget: str = "cpu"  # smoke | cpu | gpu | paper | <env steps> (`dextag.rl.budgets`)
    num_envs: int | None = None  # None: the budget's
    steps_per_env: int | None = None  # None: the budget's
    device: str = "cpu"  # cpu (mujoco.batch) | cuda[:i] (MuJoCo Warp on the same MJCF)
    learner_threads: int = 0  # CPU: torch threads of the PPO update (0: every core; the physics is idle then)
    save_every_s: float = 180.0  # periodic atomic checkpoint interval (wall clock)
    save_every_it: int | None = None  # additionally every N iterations (tests)
    init_from: str | None = None  # run (or checkpoint) whose actor + critic weights start this run; fresh optimiser
    env_class: str = "tracking"  # tracking (dextag) | maniptrans (ManipTrans' terminations, imitator / residual stages)
    env_factory: str = "dextag.rl.env_factory:make_env"  # "module:function(cfg, mode, ids) -> VecEnv" (tests)
    env: TrackingEnvConfig = field(default_factory=train_env_config)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    maniptrans: ManipTransConfig = field(default_factory=ManipTransConfig)  # used by env_class maniptrans only

    @property
    def object(self) -> str:
        return self.env.object

    @property
    def variant(self) -> str:
        return self.env.variant

    def resolved_budget(self) -> Budget:
        b = resolve_budget(self.budget)
        b = dataclasses.replace(b, num_envs=self.num_envs or b.num_envs,
                                steps_per_env=self.steps_per_env or b.steps_per_env)
        ratio = self.maniptrans.budget_ratio if self.env_class == "maniptrans" else 1.0
        if ratio != 1.0:  # the paper's per-policy budgets differ by method (ManipTransConfig.budget_ratio)
            b = dataclasses.replace(b, env_steps=max(round(b.env_steps * ratio), b.num_envs * b.steps_per_env))
        return b

    def check(self) -> None:
        critic_has_t_ref(self.variant)  # raises with the list of variants
        if self.env_class not in ENV_CLASSES:
            raise DextagError(f"--env-class: expected one of {', '.join(ENV_CLASSES)}, found {self.env_class!r}")
        self.resolved_budget()
        dataclasses.replace(self.env, num_envs=1).validate()
        if self.env_class == "maniptrans":
            self.maniptrans.validate()


ENV_CLASSES = ("tracking", "maniptrans")
CONFIG_FORMAT = "dextag-train/2"
# `dextag train` flags of the first config format (one flat level) -> their field in today's tree
_V1_FIELDS = {"variant": ("env", "variant"), "action_mode": ("env", "action_mode"),
              "frame0_fraction": ("env", "rsi_frame0_fraction"),
              "reward_scale": ("env", "reward_scale"), "tool_point_weight": ("env", "rewards", "tool_point"),
              "tool_point_limit": ("env", "terminations", "tool_point_functional")}


def config_to_dict(cfg: TrainConfig) -> dict:
    return to_dict(cfg)


def config_from_dict(data: dict, where: str = "config") -> TrainConfig:
    return from_dict(TrainConfig, data, where)


def _from_v1(flat: dict, where: str) -> TrainConfig:
    """A run config saved before the config tree (one flat level of train flags) in today's tree."""
    flat = dict(flat)
    if flat.get("env_factory") == "dextag.envs.maniptrans:make_env":
        raise DextagError(f"{where}: a ManipTrans run of the first config format cannot be rebuilt "
                          "(its env factory is gone); retrain it with `dextag experiment scaling`")
    env = to_dict(train_env_config())
    tree = {"env": env, "ppo": flat.pop("ppo", {}), "model": flat.pop("model", {})}
    for old, path in _V1_FIELDS.items():
        if old in flat:
            node = tree
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = flat.pop(old)
    # the state bank (training starts from the policy's own states) was measured not to help and removed:
    # evaluation never used it; a resumed run trains without it
    flat.pop("bank_fraction", None)
    task = flat.get("task", "pen")
    env["object"] = task.removesuffix("-pickup")
    env["phases"] = list(PICKUP_PHASES) if task.endswith("-pickup") else []
    if "augment_scale" in flat:
        env["augment"] = to_dict(AugmentConfig().scaled(float(flat.pop("augment_scale"))))
    return from_dict(TrainConfig, {**flat, **tree}, where)


def load_config(path: str | Path) -> TrainConfig:
    """The TrainConfig of a run's `config.json` (today's tree, or the first format's flat flags)."""
    path = Path(path)
    try:
        payload = json.loads(path.read_text())
        train = payload["train"]
    except (OSError, KeyError, TypeError, json.JSONDecodeError) as err:
        raise DextagError(f"{path}: expected a run config written by `dextag train`, found {err!r}") from None
    if payload.get("format") == CONFIG_FORMAT:
        return config_from_dict(train, str(path))
    if "format" in payload:
        raise DextagError(f"{path}:format: expected {CONFIG_FORMAT!r}, found {payload['format']!r}")
    return _from_v1(train, str(path))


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
    train_cfg = {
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
            "tactile_hidden": m.tactile_hidden,
            "tactile_latent": m.critic_tactile_latent,
        },
        "algorithm": {"class_name": "PPO", **dataclasses.asdict(cfg.ppo)},
    }
    if cfg.env_class == "maniptrans":  # the imitator, or the residual over a frozen imitator (`rl.imitator`)
        mt = cfg.maniptrans
        train_cfg["actor"] = maniptrans_actor_cfg(train_cfg["actor"], mt.stage, mt.imitator_run, mt.residual_gain,
                                                  hand_only_columns(cfg.variant))
    return train_cfg
