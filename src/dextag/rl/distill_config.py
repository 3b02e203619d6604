"""Configuration of a DAgger distillation run (`DistillConfig`), its `--budget` presets and its JSON form.

`budget_config(budget, **overrides)` is what `dextag distill` resolves and saves as
`RUN/distill_config.json` (`rl.run_dir.DISTILL_CONFIG_FILE`); `load_distill_config(run)` reads it back.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import tyro

from dextag.errors import DextagError
from dextag.rl.run_dir import DISTILL_CONFIG_FILE
from dextag.rl.student_models import StudentModelConfig
from dextag.sensors.camera import WristCameraConfig
from dextag.utils.dataclass_io import from_dict

# name -> (iterations, num_envs, steps_per_iter): `--budget`. cpu: sized for <= 1 h on the shared 2-core box
# (40 iterations: 27 min with 3-4 jobs sharing it, 2026-12-17).
DISTILL_BUDGETS = {"smoke": (2, 8, 8), "cpu": (40, 64, 32), "gpu": (300, 1024, 48)}
# The CPU presets' student: 128 points from a 48x36 ray image and a narrower PointNet cost a sixth of the
# default's fit time per update (0.17 vs 1.1 s for 256 samples, one thread), so ten times more updates fit in
# the budget. On the pen-pickup teacher this recipe gave 86.5 % with the weighted fit (`joint_loss_scales`)
# and 63.2 % with the plain MSE (results/distill_pen_cpu/weighted_fit).
CPU_STUDENT = {"camera": {"width": 48, "height": 36, "n_points": 128},
               "model": {"point_hidden": (32, 64), "point_latent": 128}}
PRESET_FIT = {
    "smoke": {"updates_per_iter": 12, "batch_size": 256, **CPU_STUDENT},
    "cpu": {"updates_per_iter": 120, "batch_size": 256, "learning_rate": 1e-3, "learning_rate_final": 1e-4,
            "buffer_size": 100_000, **CPU_STUDENT},
    "gpu": {},
}


@dataclass
class DistillConfig:
    """One DAgger run (`dextag distill`: every field is a flag; `--budget` picks the preset it starts from)."""

    teacher: Annotated[str, tyro.conf.Suppress] = ""  # teacher run directory: `dextag distill`'s positional argument
    seed: int = 0
    iterations: int = 20
    num_envs: int = 32
    steps_per_iter: int = 32  # rollout steps per env per iteration
    beta0: float = 1.0  # probability of executing the teacher's action at iteration 0
    beta_decay: float = 0.8  # beta_i = beta0 * beta_decay ** i
    epochs: int = 4  # passes over the aggregated dataset per iteration (when updates_per_iter is 0)
    updates_per_iter: int = 0  # > 0: this many random minibatches per iteration instead (cost stays flat)
    batch_size: int = 512
    learning_rate: float = 5e-4
    learning_rate_final: float | None = None  # linear decay to this by the last iteration (None: constant)
    buffer_size: int = 50_000  # aggregated (obs, teacher action) pairs kept (FIFO)
    split: str | None = None  # split JSON (train ids); None: every reference
    # the fit loss weighs each joint's error in radians by 1 / scale^2 (None: plain MSE on the normalised
    # actions). Normalised over the ctrlrange, an xArm joint (+-6.28 rad) counts 40x less than a finger joint
    # (+-1 rad) for the same error in radians, yet moves the hand ~5x more per radian (0.5 m vs 0.1 m lever).
    joint_loss_scales: tuple[float, float] | None = (0.1, 0.5)  # rad: (arm, hand), the residual teacher's scales
    # a distill run (or student checkpoint) whose student weights, normalisers included, start this one (fresh
    # optimiser, beta schedule and buffer): e.g. a pickup student carried on to the whole task
    init_from: str | None = None
    save_every_it: int = 5
    camera: WristCameraConfig = field(default_factory=WristCameraConfig)
    model: StudentModelConfig = field(default_factory=StudentModelConfig)

    def beta(self, iteration: int) -> float:
        return self.beta0 * self.beta_decay ** iteration

    def lr(self, iteration: int) -> float:
        if self.learning_rate_final is None:
            return self.learning_rate
        frac = iteration / max(self.iterations - 1, 1)
        return self.learning_rate + (self.learning_rate_final - self.learning_rate) * min(frac, 1.0)

    def check(self) -> None:
        if not 0.0 <= self.beta0 <= 1.0 or not 0.0 <= self.beta_decay <= 1.0:
            raise DextagError(f"distill:beta: expected beta0, beta_decay in [0, 1], found {self.beta0}, {self.beta_decay}")
        for name in ("iterations", "num_envs", "steps_per_iter", "epochs", "batch_size", "buffer_size"):
            if getattr(self, name) < 1:
                raise DextagError(f"distill:{name}: expected >= 1, found {getattr(self, name)}")
        sizes = {"camera.n_points": self.camera.n_points, "camera.width": self.camera.width,
                 "camera.height": self.camera.height, "model.point_latent": self.model.point_latent,
                 **{f"model.point_hidden[{i}]": h for i, h in enumerate(self.model.point_hidden)}}
        for name, v in sizes.items():
            if v < 1:
                raise DextagError(f"distill:{name}: expected >= 1, found {v}")
        if self.joint_loss_scales is not None and not all(v > 0 for v in self.joint_loss_scales):
            raise DextagError(f"distill:joint_loss_scales: expected two scales > 0 (arm, hand), found {self.joint_loss_scales}")
        for name in ("learning_rate", "learning_rate_final"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise DextagError(f"distill:{name}: expected > 0, found {v}")
        if self.init_from is not None and not Path(self.init_from).exists():
            raise DextagError(f"distill:init_from: expected a distill run or student checkpoint, found nothing at "
                              f"{self.init_from}")


def budget_config(budget: str, **overrides) -> DistillConfig:
    """A DistillConfig with the iterations / envs / steps and fit settings of a preset. `overrides`: fields,
    with `camera` / `model` given as dicts of their fields (merged into the preset's)."""
    if budget not in DISTILL_BUDGETS:
        raise DextagError(f"distill:--budget: expected one of {', '.join(DISTILL_BUDGETS)}, found {budget!r}")
    it, n, steps = DISTILL_BUDGETS[budget]
    fields = {"iterations": it, "num_envs": n, "steps_per_iter": steps, **PRESET_FIT[budget]}
    for key, value in overrides.items():
        fields[key] = {**fields.get(key, {}), **value} if key in ("camera", "model") else value
    camera = dataclasses.replace(WristCameraConfig(), **fields.pop("camera", {}))
    model = dataclasses.replace(StudentModelConfig(), **fields.pop("model", {}))
    return DistillConfig(**fields, camera=camera, model=model)


def config_to_dict(cfg: DistillConfig) -> dict:
    return dataclasses.asdict(cfg)


# fields of older distill configs: removed options (measured not to help: 80.9 vs 86.5 % with half the rollouts
# from frame 0; 63.8 vs 86.5 % with augmented rollouts, results/distill_pen_cpu) and the defaults they had then
_REMOVED = ("frame0_fraction", "augment_scale")
_OLD_DEFAULTS = {"joint_loss_scales": None, "model": {"delta_on_last_action": False}}


def config_from_dict(d: dict, where: str = "distill config") -> DistillConfig:
    d = {k: v for k, v in d.items() if k not in _REMOVED}
    d.setdefault("joint_loss_scales", _OLD_DEFAULTS["joint_loss_scales"])  # runs saved before the weighted fit
    d["model"] = {**_OLD_DEFAULTS["model"], **d.get("model", {})}  # ... and before the delta head
    return from_dict(DistillConfig, d, where)


def load_distill_config(run: Path) -> DistillConfig:
    path = Path(run) / DISTILL_CONFIG_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise DextagError(f"{path}: expected a config written by `dextag distill`, found {err}") from None
    return config_from_dict(data, str(path))
