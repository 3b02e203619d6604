"""The ManipTrans-style baseline as a configuration of dextag's tracking env (same physics, same data).

ManipTrans (Li et al., CVPR 2025; details in shared/reference/baselines.md §1) differs from DexTaG in
its reward and termination design, not in the simulator, so this module reuses `TrackingEnv` and
changes only what ManipTrans specifies:

- **Rewards** (`ManipTransWeights`, ManipTrans' `compute_imitation_reward` weights/kernels where our env
  has the quantity): wrist pos 0.1 · exp(-40 d), wrist rot 0.6 · exp(-θ), per-finger tip terms
  Σ_i w_i exp(-k_i d_i) with w = (0.9, 0.8, 0.75, 0.6, 0.6), k = (100, 90, 80, 60, 60) 1/m
  (thumb -> little; ManipTrans lists pinky before ring, both 0.6/60), object pos 5.0 · exp(-80 d),
  object rot 1.0 · exp(-3 θ), and the **geometric contact reward** 1.0 · exp(-1 / (Σ_i w_i^c |F_i| + 1e-5))
  with w_i^c = clamp((0.03 - d_i^human) / 0.01, 0, 1) from the *reference* (human) fingertip-object
  distance. The level-1/level-2 hand-keypoint terms (0.5 + 0.3) become our hand-joint term (0.8).
  No tactile rewards (variant `no_tactile`: the critic has no t_ref) and the actor's simulated tactile
  map is zeroed: ManipTrans observes no tactile signal. F_i is the robot fingertip's contact force,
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

import numpy as np
import torch

from dextag.envs.rewards import RewardWeights
from dextag.envs.terminations import TerminationLimits
from dextag.envs.tracking import TrackingEnv, TrackingEnvConfig

Tensor = torch.Tensor

TIP_WEIGHTS = (0.9, 0.8, 0.75, 0.6, 0.6)  # thumb -> little
TIP_SCALES = (100.0, 90.0, 80.0, 60.0, 60.0)  # 1/m
CONTACT_FULL, CONTACT_NONE = 0.02, 0.03  # m: human tip within 2 cm counts fully, beyond 3 cm not at all
CONTACT_MISS_DIST, CONTACT_MISS_FRAMES = 0.005, 3


@dataclass
class ManipTransWeights(RewardWeights):
    """ManipTrans' weights on dextag's terms (+ its two own terms); penalties of our env are off."""

    wrist_pos: float = 0.1
    wrist_rot: float = 0.6
    fingertip_pos: float = 0.0  # replaced by the per-finger weighted form below
    fingertip_weighted: float = 1.0  # sum_i w_i exp(-k_i d_i): at most 3.65
    hand_joints: float = 0.8  # ManipTrans level-1 (0.5) + level-2 (0.3) keypoint terms
    object_pos: float = 5.0
    object_rot: float = 1.0
    contact_force: float = 1.0
    tactile_prox: float = 0.0
    tactile_sim: float = 0.0
    action_rate: float = 0.0
    joint_vel: float = 0.0


@dataclass
class ManipTransSchedule:
    """ManipTrans' exp_decay termination tightening (residual-policy values)."""

    decay_frames: float = 3200.0  # T
    floor: float = 0.7  # s at t -> inf
    object_pos: float = 0.02  # m at s = 0.7
    object_rot_deg: float = 30.0  # deg at s = 0.7
    fingertip: tuple[float, ...] = (0.04, 0.045, 0.05, 0.06, 0.06)  # m at s = 0.7, thumb -> little
    grace_steps: int = 8  # no tracking-failure check in an episode's first 8 steps


def fingertip_weighted(fp: Tensor, ref: Tensor, weights=TIP_WEIGHTS, scales=TIP_SCALES) -> Tensor:
    """sum_i w_i exp(-k_i |fp_i - ref_i|); fp, ref (N,5,3) m. Returns (N,) in (0, sum w]."""
    k = torch.as_tensor(scales, dtype=fp.dtype, device=fp.device)
    w = torch.as_tensor(weights, dtype=fp.dtype, device=fp.device)
    return (w * torch.exp(-k * (fp - ref).norm(dim=-1))).sum(-1)


def contact_weight(human_dist: Tensor) -> Tensor:
    """w_i = clamp((0.03 - d_i) / 0.01, 0, 1); human fingertip-object distance (N,5) m -> (N,5) in [0,1]."""
    return ((CONTACT_NONE - human_dist) / (CONTACT_NONE - CONTACT_FULL)).clamp(0.0, 1.0)


def contact_force_reward(tip_force: Tensor, weight: Tensor) -> Tensor:
    """exp(-1 / (sum_i w_i |F_i| + 1e-5)); tip_force (N,5) N magnitudes, weight (N,5). Returns (N,) in [0,1)."""
    return torch.exp(-1.0 / ((weight * tip_force.abs()).sum(-1) + 1e-5))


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


def fingertip_pixel_matrix(layout=None, device="cpu") -> Tensor:
    """(5, 768) 0/1 matrix: row i selects fingertip pixel set P_i of the glove layout."""
    from dextag.constants import TACTILE_PIXELS
    from dextag.data.layout import load_layout

    layout = layout or load_layout()
    m = torch.zeros(5, TACTILE_PIXELS, device=device)
    for i, pix in enumerate(layout.fingertip_pixels):
        m[i, torch.as_tensor(np.array(pix), dtype=torch.long)] = 1.0
    return m


def maniptrans_env_config(cfg: TrackingEnvConfig) -> TrackingEnvConfig:
    """`cfg` turned into the ManipTrans-style baseline: no tactile variant, its weights, RSI in 98 %."""
    return dataclasses.replace(cfg, variant="no_tactile", rewards=ManipTransWeights(), rsi_max_start=0.98)


class ManipTransEnv(TrackingEnv):
    """`TrackingEnv` with ManipTrans' reward terms, contact reward and termination tightening.

    Needs references with `fingertip_dist` (the human tip-object distance; `ReferenceSet.from_file`
    computes it from the object parts).
    """

    def __init__(self, cfg: TrackingEnvConfig, refs, schedule: ManipTransSchedule | None = None, **kwargs):
        self.schedule = schedule or ManipTransSchedule()
        self._tip_pixels = fingertip_pixel_matrix(device=cfg.device)
        if refs.fingertip_dist is None:
            from dextag.errors import DextagError

            raise DextagError("references: the ManipTrans baseline needs reference fingertip-object distances "
                              "(object parts), found none")
        super().__init__(maniptrans_env_config(cfg), refs, **kwargs)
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

    def tip_forces(self, tactile_map: Tensor) -> Tensor:
        """(N,5) N: robot fingertip contact force = simulated sensor summed over each P_i."""
        return tactile_map.reshape(-1, self._tip_pixels.shape[1]) @ self._tip_pixels.T

    def _reward_terms(self, s, tac: Tensor, tg: dict[str, Tensor], action: Tensor) -> dict[str, Tensor]:
        terms = super()._reward_terms(s, tac, tg, action)
        terms["fingertip_weighted"] = fingertip_weighted(s.fingertip_pos, tg["fingertip_world"])
        terms["contact_force"] = contact_force_reward(self.tip_forces(tac), contact_weight(tg["fingertip_dist"]))
        return terms

    def _observations(self, s):
        obs = super()._observations(s)
        from dextag.constants import TACTILE_PIXELS
        from dextag.envs.obs import group_shape

        width = group_shape(self.spec, "policy")[0]
        obs["policy"][:, width - TACTILE_PIXELS:] = 0.0  # no tactile input (ManipTrans has none)
        obs["critic"][:, width - TACTILE_PIXELS:width] = 0.0  # the critic's copy of the policy group
        return obs


def make_env(cfg, mode: str, ids: list[str] | None):
    """`dextag.rl.train` env factory (`env_factory = "dextag.envs.maniptrans:make_env"`) for the baseline:
    the same references, env count and action mode as `dextag.rl.env_factory.make_env`, ManipTrans' env."""
    from dextag.envs.reference import ReferenceSet
    from dextag.errors import DextagError

    refs = ReferenceSet.from_file(cfg.refs, ids=ids, device=cfg.device)
    if refs.object != cfg.object:
        raise DextagError(f"{cfg.refs}: expected references of object {cfg.object!r}, found {refs.object!r}")
    if cfg.pickup_only:
        from dextag.rl.env_factory import pickup_lengths

        refs.lengths = pickup_lengths(cfg.refs, refs.ids, refs.lengths.cpu()).to(refs.lengths.device)
    num_envs = cfg.resolved_budget().num_envs if mode == "train" else refs.num_refs
    env_cfg = TrackingEnvConfig(object=cfg.object, num_envs=num_envs, mode=mode, seed=cfg.seed, device=cfg.device,
                                print_spec=False, action_mode=getattr(cfg, "action_mode", "absolute"))
    return ManipTransEnv(env_cfg, refs)
