"""The ManipTrans-style baseline as a configuration of dextag's tracking env (same physics, same data).

ManipTrans (Li et al., CVPR 2025; details in shared/reference/baselines.md §1) differs from DexTaG in
its reward and termination design, not in the simulator. The baseline is dextag's task config with the
fields below changed (`dextag.rl.tasks.maniptrans` lists them; built by the same env factory), plus
`ManipTransEnv` for the termination tightening:

- **Rewards** (`maniptrans_weights()`, ManipTrans' `compute_imitation_reward` weights/kernels where our env
  has the quantity): wrist pos 0.1 · exp(-40 d), wrist rot 0.6 · exp(-θ), per-finger tip terms
  Σ_i w_i exp(-k_i d_i) with w = (0.9, 0.8, 0.75, 0.6, 0.6), k = (100, 90, 80, 60, 60) 1/m
  (thumb -> little; ManipTrans lists pinky before ring, both 0.6/60), object pos 5.0 · exp(-80 d),
  object rot 1.0 · exp(-3 θ), and the **geometric contact reward** 1.0 · exp(-1 / (Σ_i w_i^c |F_i| + 1e-5))
  with w_i^c = clamp((0.03 - d_i^human) / 0.01, 0, 1) from the *reference* (human) fingertip-object
  distance. The level-1/level-2 hand-keypoint terms (0.5 + 0.3) become our hand-joint term (0.8).
  No tactile rewards (variant `no_tactile`: the critic has no t_ref) and the actor's simulated tactile
  map is zeroed (`TrackingEnvConfig.tactile_input = False`): ManipTrans observes no tactile signal. F_i is the robot fingertip's contact force,
  read as the sum of the simulated sensor over that fingertip's pixels P_i (the sensor is the env's
  contact model). Stability penalties of our env are off (ManipTrans has none); the arm-link and
  table contact penalties stay (they belong to the shared scene).
- **Termination schedule** ("exp_decay"): s(t) = (2e)^(-t/T) · 0.3 + 0.7 over training frames t
  (T = 3200 for the residual policy), thresholds object pos 0.02/0.343·s³ m, object rot
  30°/0.343·s³, tips (0.04, 0.045, 0.05, 0.06, 0.06)/0.7·s m — tightening from loose to exactly
  2 cm / 30° / 4-6 cm. Tracking failures (object, fingertips) are not checked in an episode's first
  8 steps. `ManipTransEnv.step` sets the env's (per-env) limits before each training step. In eval
  mode the env keeps the shared Trajectory Completion limits (the paper's), so both methods are scored
  by the same criteria.
- **One policy per trajectory** is the experiment's n = 1 (`dextag.eval.scaling`); RSI starts in the
  first 98 % of a sequence.

Not reproduced (and why): the contact-miss termination (`contact_miss`, implemented and tested here)
needs a per-env termination hook that `TrackingEnv.step` does not expose; the gravity/friction physics
curriculum needs per-world model edits in the sim backend; ManipTrans' velocity-tracking and power
terms need joint torques that `SimState` does not carry.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from dextag.envs.rewards import RewardWeights
from dextag.envs.terminations import TerminationLimits
from dextag.envs.config import TrackingEnvConfig
from dextag.envs.tracking import TrackingEnv

Tensor = torch.Tensor

CONTACT_MISS_DIST, CONTACT_MISS_FRAMES = 0.005, 3


def maniptrans_weights() -> RewardWeights:
    """ManipTrans' weights on dextag's terms (its per-finger tip and contact terms included); our penalties off."""
    return RewardWeights(wrist_pos=0.1, wrist_rot=0.6, fingertip_pos=0.0, fingertip_weighted=1.0, hand_joints=0.8,
                         object_pos=5.0, object_rot=1.0, contact_force=1.0, tactile_prox=0.0, tactile_sim=0.0,
                         action_rate=0.0, joint_vel=0.0)


@dataclass
class ManipTransSchedule:
    """ManipTrans' exp_decay termination tightening (residual-policy values)."""

    decay_frames: float = 3200.0  # T
    floor: float = 0.7  # s at t -> inf
    object_pos: float = 0.02  # m at s = 0.7
    object_rot_deg: float = 30.0  # deg at s = 0.7
    fingertip: tuple[float, ...] = (0.04, 0.045, 0.05, 0.06, 0.06)  # m at s = 0.7, thumb -> little
    grace_steps: int = 8  # no tracking-failure check in an episode's first 8 steps


def tightening_scale(frame: float, schedule: ManipTransSchedule = ManipTransSchedule()) -> float:
    """s(t) = (2e)^(-t/T) (1 - floor) + floor: 1 at t = 0, -> floor (0.7)."""
    return (2.0 * math.e) ** (-frame / schedule.decay_frames) * (1.0 - schedule.floor) + schedule.floor


def scheduled_limits(frame: float, base: TerminationLimits, schedule: ManipTransSchedule = ManipTransSchedule()
                     ) -> TerminationLimits:
    """`base` with ManipTrans' object/fingertip thresholds at training frame `frame` (other limits kept)."""
    s = tightening_scale(frame, schedule)
    cube = s ** 3 / schedule.floor ** 3  # = s^3 / 0.343
    return dataclasses.replace(base, object_pos=schedule.object_pos * cube,
                               object_rot_deg=schedule.object_rot_deg * cube,
                               fingertip=tuple(f * s / schedule.floor for f in schedule.fingertip))


def contact_miss(human_dist: Tensor, robot_contact_history: Tensor) -> Tensor:
    """Any finger whose human tip is < 5 mm from the object while the robot tip had no contact in the
    last 3 frames. human_dist (N,5) m; robot_contact_history (N,3,5) bool. Returns (N,) bool."""
    return ((human_dist < CONTACT_MISS_DIST) & ~robot_contact_history.any(dim=1)).any(dim=-1)


class ManipTransEnv(TrackingEnv):
    """`TrackingEnv` with ManipTrans' termination tightening during training (its rewards, RSI span and
    tactile-free observations are config: `dextag.rl.tasks.maniptrans`)."""

    def __init__(self, cfg: TrackingEnvConfig, refs, schedule: ManipTransSchedule | None = None, **kwargs):
        self.schedule = schedule or ManipTransSchedule()
        super().__init__(cfg, refs, **kwargs)
        self._base_limits = self.limits
        if self.cfg.mode == "train":
            self.limits = scheduled_limits(self.common_step_counter, self._base_limits, self.schedule)

    def step(self, actions: Tensor):
        if self.cfg.mode == "train":  # evaluation scores every method with the same (paper) limits
            self.limits = self._limits_for_step()
        return super().step(actions)

    def _limits_for_step(self) -> TerminationLimits:
        """This step's limits: the schedule at the next training frame, per env, with no failure check in
        an episode's first `grace_steps` steps (ManipTrans checks failures after 8 running steps)."""
        limits = scheduled_limits(self.common_step_counter + 1, self._base_limits, self.schedule)
        grace = (self.episode_length_buf + 1 <= self.schedule.grace_steps)[:, None]
        inf = torch.tensor(float("inf"), device=self.device)
        tips = torch.where(grace, inf, torch.tensor(limits.fingertip, device=self.device))
        per_env = lambda value: torch.where(grace[:, 0], inf, torch.tensor(value, device=self.device))  # noqa: E731
        return dataclasses.replace(limits, fingertip=tips, object_pos=per_env(limits.object_pos),
                                   object_rot_deg=per_env(limits.object_rot_deg))
