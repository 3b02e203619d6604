"""Range checks of a `TrainConfig`'s values (the types are tyro's), run before anything is built: each bad value is
one line naming the flag (`--seed`) and, for a saved run, the config file it came from."""

from __future__ import annotations

import math
import re

import torch

from dextag.errors import DextagError
from dextag.rl.config import TrainConfig

MAX_SEED = 2**32 - 1024  # numpy's seed range, less room for torchrun's seed + rank


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_device(device: str, where: str = "--device") -> None:
    m = re.fullmatch(r"cpu|cuda(?::(\d+))?", str(device))
    if not m:
        raise DextagError(f"{where}: expected cpu, cuda or cuda:<index>, found {device!r}")
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise DextagError(f"{where}: expected a machine with CUDA for {device!r}, found none (use --device cpu)")
        index = int(m.group(1) or 0)
        if index >= torch.cuda.device_count():
            raise DextagError(f"{where}: expected a CUDA device index below {torch.cuda.device_count()}, found {index}")


def check_train_values(cfg: TrainConfig, where: str = "") -> None:
    """`DextagError` for the first out-of-range value of `cfg` (module docstring)."""
    prefix = f"{where}:" if where else ""

    def require(ok: bool, flag: str, expected: str, value) -> None:
        if not ok:
            raise DextagError(f"{prefix}{flag}: expected {expected}, found {value!r}")

    require(isinstance(cfg.seed, int) and 0 <= cfg.seed <= MAX_SEED, "--seed", f"an integer in 0..{MAX_SEED}", cfg.seed)
    for flag, value in (("--num-envs", cfg.num_envs), ("--steps-per-env", cfg.steps_per_env),
                        ("--save-every-it", cfg.save_every_it)):
        require(value is None or (isinstance(value, int) and value >= 1), flag, "an integer >= 1 (or unset)", value)
    require(isinstance(cfg.learner_threads, int) and cfg.learner_threads >= 0, "--learner-threads",
            "an integer >= 0 (0: every core)", cfg.learner_threads)
    require(_finite(cfg.save_every_s) and cfg.save_every_s >= 0, "--save-every-s", "seconds >= 0 (0: every iteration)",
            cfg.save_every_s)
    m, p = cfg.model, cfg.ppo
    require(_finite(m.noise_correlation) and 0 <= m.noise_correlation < 1, "--model.noise-correlation",
            "an AR(1) coefficient in [0, 1)", m.noise_correlation)
    require(_finite(m.init_std) and m.init_std > 0, "--model.init-std", "a standard deviation > 0", m.init_std)
    require(_finite(p.learning_rate) and p.learning_rate > 0, "--ppo.learning-rate", "a rate > 0", p.learning_rate)
    require(_finite(p.gamma) and 0 < p.gamma <= 1, "--ppo.gamma", "a discount in (0, 1]", p.gamma)
    require(_finite(p.lam) and 0 <= p.lam <= 1, "--ppo.lam", "a GAE lambda in [0, 1]", p.lam)
    require(_finite(p.clip_param) and p.clip_param > 0, "--ppo.clip-param", "a clip range > 0", p.clip_param)
    for flag, value in (("--ppo.num-learning-epochs", p.num_learning_epochs),
                        ("--ppo.num-mini-batches", p.num_mini_batches)):
        require(isinstance(value, int) and value >= 1, flag, "an integer >= 1", value)
    check_device(cfg.device, f"{prefix}--device")
