"""`TrackingEnvConfig`: one tracking env's configuration (the `env` branch of a run's config tree).

Defaults are the paper's setup (50 Hz, full tactile guidance); `dextag.rl.tasks` makes the task and preset
variants. Fields marked `Runtime` are set by whoever builds the env (the run's seed, device, env count,
train/eval mode) and are not flags of `dextag train`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, TypeVar

import torch
import tyro

from dextag.constants import CONTROL_SUBSTEPS, N_ACTIONS, N_ARM_JOINTS, SIM_DT
from dextag.data.demo import PHASES
from dextag.envs import augment as aug_lib
from dextag.envs import rewards as R
from dextag.envs import terminations as TERM
from dextag.envs.obs import check_variant
from dextag.errors import DextagError

T = TypeVar("T")
Runtime = Annotated[T, tyro.conf.Suppress]  # set by the env's builder, not a flag


@dataclass
class TrackingEnvConfig:
    """One tracking env. Defaults: the paper's setup (50 Hz, full tactile guidance)."""

    object: str = "pen"
    # leading phases each reference keeps (`data.demo.PHASES` names; empty: the whole demo): pickup tasks cut
    # after ("approach", "pickup") with the phase labels the references carry
    phases: tuple[str, ...] = ()
    num_envs: Runtime[int] = 64
    variant: str = "full"  # full | prox_only | sim_only | geom_gated | no_tactile
    mode: Runtime[str] = "train"  # train (random reference + start frame) | eval (reference env_id % M from frame 0)
    student: Runtime[bool] = False  # distillation: terminate on object mismatch only
    backend: Runtime[str] = "cpu"  # cpu (mujoco.batch) | warp
    substeps: int = CONTROL_SUBSTEPS
    sim_dt: float = SIM_DT
    action_mode: str = "absolute"  # absolute: a in [-1,1] over ctrlrange | residual: ref joints + scale * a
    residual_scale: float = 0.5  # rad per unit action on the hand joints (residual mode)
    # rad per unit action on the arm joints: the wrist follows a tracker and needs cm-size corrections (0.1 rad
    # at the shoulder ~ 6 cm at the hand), the fingers need the large ones, and exploration noise on the arm
    # at the hand's scale knocks every grasp apart
    residual_scale_arm: float = 0.1
    reward_scale: float = 1.0  # multiplies the returned reward (the learner's scale; terms and metrics are unscaled)
    rsi_max_start: float = 0.9  # training starts uniformly in the first 90 % of a reference
    rsi_frame0_fraction: float = 0.0  # share of training starts put at frame 0 (where evaluation starts)
    # optional redraw of training starts whose fingertips sit deeper than this in the object (off by default:
    # on the clean synthetic pen references 55 % of starts exceed 5 mm and redrawing biases RSI toward the
    # approach; measured 2026-12-13)
    rsi_max_penetration: float = 0.005  # m
    rsi_retries: int = 0
    tactile_input: bool = True  # the actor observes the simulated map (ManipTrans' baseline observes none: zeros)
    augment: aug_lib.AugmentConfig = field(default_factory=aug_lib.AugmentConfig)
    augment_in_eval: bool = False
    augment_arm_ik: bool = True  # re-solve the arm joints for the augmented start wrist (see augment.arm_joint_offset)
    rewards: R.RewardWeights = field(default_factory=R.RewardWeights)
    terminations: TERM.TerminationLimits = field(default_factory=TERM.TerminationLimits)
    table_force_step_offset: Runtime[int] = 0  # curriculum step at construction (resume)
    seed: Runtime[int] = 0
    device: Runtime[str] = "cpu"
    torch_threads: int = 1  # CPU: intra-op threads for the env's small tensors (0 = leave torch's setting)
    print_spec: Runtime[bool] = True

    def validate(self) -> None:
        check_variant(self.variant)
        for name, value, allowed in (("mode", self.mode, ("train", "eval")),
                                     ("action_mode", self.action_mode, ("absolute", "residual")),
                                     ("backend", self.backend, ("cpu", "warp"))):
            if value not in allowed:
                raise DextagError(f"env config:{name}: expected one of {', '.join(allowed)}, found {value!r}")
        aug = self.augment
        if aug.enabled and not (aug.yaw >= 0 and aug.shift >= 0 and 0 < aug.scale[0] <= aug.scale[1]):
            raise DextagError("env config:augment: expected yaw >= 0, shift >= 0 and 0 < scale[0] <= scale[1], "
                              f"found yaw {aug.yaw}, shift {aug.shift}, scale {aug.scale}")
        bad = [p for p in self.phases if p not in PHASES]
        if bad:
            raise DextagError(f"env config:phases: expected names among {', '.join(PHASES)}, found {bad[0]!r}")
        if self.num_envs < 1:
            raise DextagError(f"env config:num_envs: expected >= 1, found {self.num_envs}")


def residual_scales(cfg: TrackingEnvConfig) -> Tensor:
    """(27,) rad per unit residual action: arm joints, then hand joints."""
    return torch.cat([torch.full((N_ARM_JOINTS,), cfg.residual_scale_arm), torch.full((N_ACTIONS - N_ARM_JOINTS,),
                                                                                     cfg.residual_scale)])
