"""The ManipTrans-style baseline on dextag's tracking env (same physics, robot, data and learner).

ManipTrans (Li et al., CVPR 2025; shared/reference/baselines.md §1) transfers a human demonstration in two stages,
both reproduced here (`ManipTransConfig.stage`, `dextag.rl.tasks.maniptrans` / `maniptrans_imitator`):

1. **Hand imitator** (`stage="imitator"`): a policy pre-trained to track the hand motion *without the object*. The
   object of the scene becomes a ghost (no collisions, gravity compensated: `ghost_object_backend`), the object
   reward, contact and termination terms are off, and the actor sees no object quantity
   (`hand_only_columns`, zeroed by `dextag.rl.imitator.ImitatorActor`). Its termination tightening uses
   T = 128000 frames (`imitator_decay_frames`).
2. **Residual policy** (`stage="residual"`): trained with the object on top of the frozen imitator; the action is
   imitator action + `residual_gain` (2, ManipTrans' ×2) · residual (`dextag.rl.imitator.ResidualActor`; the
   residual head starts near 0, so the first policy is the imitator).

Rewards (`maniptrans_weights()`, ManipTrans' `compute_imitation_reward` weights/kernels where our env has the
quantity): wrist pos 0.1 · exp(-40 d), wrist rot 0.6 · exp(-θ), per-finger tip terms Σ_i w_i exp(-k_i d_i) with
w = (0.9, 0.8, 0.75, 0.6, 0.6), k = (100, 90, 80, 60, 60) 1/m, object pos 5.0 · exp(-80 d), object rot
1.0 · exp(-3 θ), and the geometric contact reward 1.0 · exp(-1 / (Σ_i w_i^c |F_i| + 1e-5)) with
w_i^c = clamp((0.03 - d_i^human) / 0.01, 0, 1) from the reference (human) fingertip-object distance; F_i is the
robot fingertip's contact force, the simulated contact sensor summed over that fingertip's pixels. The
level-1/level-2 keypoint terms (0.5 + 0.3) become our hand-joint term (0.8). No tactile rewards or input.

Terminations (training only; evaluation scores every method with the shared Trajectory Completion limits):
- exp_decay tightening s(t) = (2e)^(-t/T) · 0.3 + 0.7 over training frames t (T = 3200 residual, 128000 imitator):
  object pos 0.02/0.343·s³ m, object rot 30°/0.343·s³, tips (0.04, 0.045, 0.05, 0.06, 0.06)/0.7·s m;
- **contact-miss** (`contact_miss`): a human fingertip < 5 mm from the object while the robot fingertip had no
  contact (sensor force > 0 on its pixels) in the last 3 frames;
- no failure check in an episode's first 8 steps.

Documented differences from ManipTrans (each a field of `ManipTransConfig`, or of the shared task config):
- robot and action space: the task's (xArm7 + WUJI at 50 Hz, joint-position targets; the cpu preset's residual on
  the retargeted joints) instead of a floating hand driven by 6-D wrist forces at 60 Hz — "same physics, same
  robot" for both methods;
- `imitator_action = "mean"`: the residual is added to the imitator's mean action (ManipTrans adds it to a sample
  of the imitator's Gaussian);
- `physics_curriculum = False`: ManipTrans ramps gravity 0 → 1 and object friction 3× → 1× over 1920 frames; the
  CPU backend (`mujoco.batch`) copies the model when it is built, so gravity and friction cannot change during
  training (True is refused);
- the imitator is pre-trained per object on all of that object's references (ManipTrans: one imitator on ~6-7k
  hand motions), at `imitator_budget` env steps (default: the residual policy's budget);
- networks and PPO are the shared task preset's (both methods), not ManipTrans' rl_games settings; the learner's
  reward scale and table-force curriculum are the shared env factory's; the budget per policy is the preset's times
  `budget_ratio` = 380/614, the ratio of the paper's per-policy budgets (ManipTrans 380 M, dextag 614 M env steps);
- velocity and power reward terms are not used (our `SimState` carries no joint torques).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import torch

from dextag.assets.objects import get_object
from dextag.assets.scene import SceneConfig, build_scene
from dextag.envs.config import TrackingEnvConfig
from dextag.envs.obs import REF_FRAME_TERMS, STATE_TERMS, obs_spec
from dextag.envs.rewards import RewardWeights
from dextag.envs.scene import fingertip_pixel_matrix, joint1_pivot
from dextag.envs.terminations import TerminationLimits
from dextag.envs.tracking import TrackingEnv
from dextag.errors import DextagError
from dextag.sim.backend import make_backend
from dextag.sim.model import SceneNames, prepare_model

Tensor = torch.Tensor

CONTACT_MISS_DIST, CONTACT_MISS_FRAMES = 0.005, 3
# observation terms that describe the object (hidden from the hand imitator)
OBJECT_REF_TERMS = ("ref_object_pos_rel", "ref_object_quat_rel")
OBJECT_STATE_TERMS = ("object_pos_rel", "object_quat", "object_linvel", "object_angvel", "fingertip_dist")


def maniptrans_weights() -> RewardWeights:
    """ManipTrans' weights on dextag's terms (its per-finger tip and contact terms included); our penalties off."""
    return RewardWeights(wrist_pos=0.1, wrist_rot=0.6, fingertip_pos=0.0, fingertip_weighted=1.0, hand_joints=0.8,
                         object_pos=5.0, object_rot=1.0, contact_force=1.0, tactile_prox=0.0, tactile_sim=0.0,
                         action_rate=0.0, joint_vel=0.0)


def imitator_weights() -> RewardWeights:
    """The imitator's reward: ManipTrans' hand terms only (no object, no contact)."""
    return dataclasses.replace(maniptrans_weights(), object_pos=0.0, object_rot=0.0, contact_force=0.0)


@dataclass
class ManipTransSchedule:
    """ManipTrans' exp_decay termination tightening (residual-policy values)."""

    decay_frames: float = 3200.0  # T
    floor: float = 0.7  # s at t -> inf
    object_pos: float = 0.02  # m at s = 0.7
    object_rot_deg: float = 30.0  # deg at s = 0.7
    fingertip: tuple[float, ...] = (0.04, 0.045, 0.05, 0.06, 0.06)  # m at s = 0.7, thumb -> little
    grace_steps: int = 8  # no tracking-failure check in an episode's first 8 steps


@dataclass
class ManipTransConfig:
    """The ManipTrans baseline's own settings (the `maniptrans` branch of a run's config tree; used when
    `TrainConfig.env_class` is "maniptrans")."""

    stage: Literal["imitator", "residual"] = "residual"
    """imitator: hand-only pre-training (ghost object); residual: with the object, on top of `imitator_run`"""
    imitator_run: str | None = None
    """residual stage: run folder of the pre-trained imitator (None: no imitator, the residual acts alone)"""
    residual_gain: float = 2.0  # action = imitator + gain * residual (ManipTrans: x2)
    imitator_action: Literal["mean"] = "mean"  # ManipTrans adds the residual to a sample of the imitator's Gaussian
    # env steps of a ManipTrans policy per env step of a dextag one: the paper's per-policy budgets, 380 M vs 614 M
    # (8 h vs 24 h on an L40S, "not compute-matched"); applied to the residual and the imitator (1: the same budget)
    budget_ratio: float = 380.0 / 614.0
    imitator_budget: str | None = None  # imitator pre-training budget (None: the run's, times budget_ratio)
    imitator_decay_frames: float = 128000.0  # T of the imitator's tightening (residual: schedule.decay_frames)
    schedule: ManipTransSchedule = field(default_factory=ManipTransSchedule)
    contact_miss: bool = True  # the contact-miss termination (residual stage)
    contact_miss_dist: float = CONTACT_MISS_DIST  # m, human tip - object
    contact_miss_frames: int = CONTACT_MISS_FRAMES  # robot tip without contact for this many frames
    physics_curriculum: bool = False  # gravity / friction ramps: not possible on the CPU backend (see module doc)

    def validate(self) -> None:
        if self.physics_curriculum:
            raise DextagError("maniptrans:physics_curriculum: expected False (the CPU backend copies the model when "
                              "it is built: gravity and friction cannot ramp during training), found True")
        if not 0 < self.budget_ratio <= 10:
            raise DextagError(f"maniptrans:budget_ratio: expected a ratio in (0, 10], found {self.budget_ratio}")
        if self.contact_miss_frames < 1 or self.contact_miss_dist < 0:
            raise DextagError(f"maniptrans:contact_miss: expected frames >= 1 and dist >= 0, found "
                              f"{self.contact_miss_frames}, {self.contact_miss_dist}")

    def stage_schedule(self) -> ManipTransSchedule:
        if self.stage == "imitator":
            return dataclasses.replace(self.schedule, decay_frames=self.imitator_decay_frames)
        return self.schedule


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


def contact_miss(human_dist: Tensor, robot_contact_history: Tensor, dist: float = CONTACT_MISS_DIST) -> Tensor:
    """Any finger whose human tip is < `dist` (5 mm) from the object while the robot tip had no contact in the
    history's frames (the last 3). human_dist (N,5) m; robot_contact_history (N,K,5) bool. Returns (N,) bool."""
    return ((human_dist < dist) & ~robot_contact_history.any(dim=1)).any(dim=-1)


def hand_only_columns(variant: str = "no_tactile") -> tuple[list[int], list[int]]:
    """Columns of the actor's inputs that describe the object, hidden from the hand imitator: (columns of the flat
    `policy` group, columns of one `future` frame). The t_sim block counts as object (contact) information."""
    ref = _term_columns(REF_FRAME_TERMS, OBJECT_REF_TERMS)
    ref_dim = sum(d for _, d in REF_FRAME_TERMS)
    state = [ref_dim + c for c in _term_columns(STATE_TERMS, OBJECT_STATE_TERMS)]
    spec = dict(obs_spec(variant)["policy"])
    state_dim = sum(d for _, d in STATE_TERMS)
    tactile = list(range(ref_dim + state_dim, ref_dim + state_dim + spec["t_sim"][0]))
    return ref + state + tactile, ref


def _term_columns(terms: list[tuple[str, int]], names: tuple[str, ...]) -> list[int]:
    out, start = [], 0
    for name, width in terms:
        if name in names:
            out += list(range(start, start + width))
        start += width
    return out


def ghost_object_backend(cfg: TrackingEnvConfig):
    """The scene of `cfg.object` with the object a ghost: its geoms collide with nothing and gravity is compensated,
    so it floats where it is placed (the imitator's scene: the hand alone, same model otherwise). Returns the
    `TrackingEnv` keyword arguments (backend, ctrl_range, symmetry_axis, pivot; no tactile sensor)."""
    obj = get_object(cfg.object)
    sim_model = prepare_model(build_scene(obj, SceneConfig(timestep=cfg.sim_dt)))
    m = sim_model.model
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, SceneNames().object_body)
    geoms = (m.geom_bodyid == body).nonzero()[0]
    m.geom_contype[geoms] = 0
    m.geom_conaffinity[geoms] = 0
    m.body_gravcomp[body] = 1.0
    extra = {"device": cfg.device} if cfg.backend == "warp" else {}
    backend = make_backend(cfg.backend, sim_model, cfg.num_envs, cfg.substeps, object_parts=obj.parts, **extra)
    return {"backend": backend, "ctrl_range": torch.as_tensor(m.actuator_ctrlrange, dtype=torch.float32),
            "symmetry_axis": obj.symmetry_axis, "pivot": joint1_pivot(m)}


class ManipTransEnv(TrackingEnv):
    """`TrackingEnv` with ManipTrans' training terminations (tightening, grace steps, contact-miss) and, in the
    imitator stage, a ghost object (its rewards, RSI span and tactile-free observations are config:
    `dextag.rl.tasks.maniptrans`)."""

    def __init__(self, cfg: TrackingEnvConfig, refs, maniptrans: ManipTransConfig | None = None,
                 schedule: ManipTransSchedule | None = None, **kwargs):
        self.mt = maniptrans or ManipTransConfig()
        self.mt.validate()
        self.schedule = schedule or self.mt.stage_schedule()
        self.imitator = self.mt.stage == "imitator"
        if self.imitator and "backend" not in kwargs:
            kwargs = {**ghost_object_backend(cfg), **kwargs}
        n, dev = cfg.num_envs, torch.device(cfg.device)
        self.contact_history = torch.ones(n, self.mt.contact_miss_frames, 5, dtype=torch.bool, device=dev)
        self._step_tactile: Tensor | None = None
        super().__init__(cfg, refs, **kwargs)
        self._base_limits = self.limits
        self._contact_pixels = fingertip_pixel_matrix(self.device) if self._checks_contact_miss else None
        if self.cfg.mode == "train":
            self.limits = scheduled_limits(self.common_step_counter, self._base_limits, self.schedule)

    @property
    def _checks_contact_miss(self) -> bool:
        return self.mt.contact_miss and not self.imitator and self.cfg.mode == "train" and self.tactile is not None

    def step(self, actions: Tensor):
        if self.cfg.mode == "train":  # evaluation scores every method with the same (paper) limits
            self.limits = self._limits_for_step()
        return super().step(actions)

    def _limits_for_step(self) -> TerminationLimits:
        """This step's limits: the schedule at the next training frame, per env, with no failure check in
        an episode's first `grace_steps` steps (ManipTrans checks failures after 8 running steps); the imitator
        (ghost object) has no object limits."""
        limits = scheduled_limits(self.common_step_counter + 1, self._base_limits, self.schedule)
        grace = (self.episode_length_buf + 1 <= self.schedule.grace_steps)[:, None]
        inf = torch.tensor(float("inf"), device=self.device)
        tips = torch.where(grace, inf, torch.tensor(limits.fingertip, device=self.device))
        per_env = lambda value: torch.where(grace[:, 0] | self.imitator, inf,  # noqa: E731
                                            torch.tensor(value, device=self.device))
        return dataclasses.replace(limits, fingertip=tips, object_pos=per_env(limits.object_pos),
                                   object_rot_deg=per_env(limits.object_rot_deg))

    def _tactile(self, s) -> Tensor:
        out = super()._tactile(s)
        if out.shape[0] == self.num_envs:  # the step's full map (kept for the contact-miss test)
            self._step_tactile = out
        return out

    def extra_terminations(self, s, target: dict[str, Tensor], terms: dict[str, Tensor]) -> dict[str, Tensor]:
        """ManipTrans' contact-miss (training, residual stage): a human tip within `contact_miss_dist` of the object
        while the robot tip had no contact (sensor force > 0 on its pixels) in the last `contact_miss_frames`
        frames, checked after the grace steps."""
        if not self._checks_contact_miss or "fingertip_dist" not in target or self._step_tactile is None:
            return {}
        touching = (self._step_tactile @ self._contact_pixels.T) > 0  # (N,5)
        self.contact_history = torch.cat([self.contact_history[:, 1:], touching[:, None]], dim=1)
        running = self.episode_length_buf > self.schedule.grace_steps
        return {"contact_miss": running & contact_miss(target["fingertip_dist"], self.contact_history,
                                                       self.mt.contact_miss_dist)}

    def _place(self, ids: Tensor) -> None:
        super()._place(ids)
        self.contact_history[ids] = True  # a new episode has no contact history to miss
