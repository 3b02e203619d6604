"""TrackingEnv: the tactile-guided reference-tracking environment as an rsl_rl `VecEnv`.

Each env tracks one reference of the object's set (paper §Tactile-Guided RL Retargeting):
- reset: reference state initialisation (RSI) -- arm, hand and object at the reference's start frame
  (training: random reference and start frame; evaluation: reference `env_id % M` from frame 0),
  with one trajectory-level SE(2) + scale augmentation per episode (`envs.augment`);
- step: 27-D actions in [-1, 1] -> joint-position targets over the actuators' ctrlrange (or, with
  `action_mode="residual"`, reference joints + `residual_scale` * a), `substeps` physics steps
  (default 50 Hz), the tactile sensor, rewards (`envs.rewards`), terminations (`envs.terminations`);
- time index: after `k` steps an env is at reference frame `start + k`; rewards and terminations compare
  the state with that frame; `ref_now` in the observation is the NEXT frame (the action's target) and the
  future window holds frames t+2, t+4, ..., t+32. Reaching the reference's last frame is a time-out.
Observation groups: `envs.obs.obs_spec(variant)` (asserted on first build, printed once).
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import torch
from tensordict import TensorDict

try:  # rsl_rl is a dependency; the ABC only fixes the interface
    from rsl_rl.env import VecEnv
except ImportError:  # pragma: no cover
    VecEnv = object

from dextag.assets.objects import get_object
from dextag.constants import CRITIC_HISTORY, FUTURE_FRAMES, FUTURE_STRIDE, N_ACTIONS, N_ARM_JOINTS, TACTILE_PIXELS
from dextag.data.demo import PHASES
from dextag.envs import augment as aug_lib
from dextag.envs import rewards as R
from dextag.envs import terminations as TERM
from dextag.envs.completion import completion
from dextag.envs.config import TrackingEnvConfig, residual_scales
from dextag.envs.obs import HISTORY_STEP_DIM, encode_frames, format_spec, group_shape, obs_spec
from dextag.envs.reference import ReferenceSet
from dextag.envs.scene import build_backend, build_tactile_sensor, fingertip_pixel_matrix, functional_point, joint1_pivot
from dextag.errors import DextagError

Tensor = torch.Tensor
ARM = slice(0, N_ARM_JOINTS)
HAND = slice(N_ARM_JOINTS, N_ACTIONS)
FUNCTIONAL_PHASE = PHASES.index("functional")
ROBOT = slice(0, N_ACTIONS)  # qpos / qvel columns of the 27 robot joints (scene layout: arm, hand, object)
_PRINTED_SPECS: set[str] = set()


class TrackingEnv(VecEnv):
    """rsl_rl VecEnv over a `dextag.sim.Backend`. See the module docstring for the step semantics."""

    def __init__(self, cfg: TrackingEnvConfig, refs: ReferenceSet, backend=None, ctrl_range: Tensor | None = None,
                 tactile_sensor=None, symmetry_axis=None, pivot: Tensor | None = None):
        cfg.validate()
        self.cfg = cfg
        self.device = torch.device(cfg.device)
        if self.device.type == "cpu" and cfg.torch_threads > 0:
            # the env's tensors are small and physics has its own C threads: torch's intra-op pool only
            # adds contention (measured ~100x slower elementwise ops with 2 threads on a loaded 2-core box)
            torch.set_num_threads(cfg.torch_threads)
        self.num_envs, self.num_actions = cfg.num_envs, N_ACTIONS
        if refs.num_refs == 0:
            raise DextagError("references: expected at least one reference, found none")
        if cfg.variant == "geom_gated" and refs.fingertip_dist is None:
            raise DextagError("references: variant geom_gated needs reference fingertip-object distances "
                              "(object parts), found none")
        self.refs = refs.to(self.device)
        if cfg.phases:
            self.refs.lengths = self.refs.leading_phases(cfg.phases)
        if backend is None:
            backend, sim_model, obj = build_backend(cfg)
            ctrl_range = torch.as_tensor(sim_model.model.actuator_ctrlrange, dtype=torch.float32)
            symmetry_axis = obj.symmetry_axis
            tactile_sensor = tactile_sensor or build_tactile_sensor(obj, backend.hand_body_names, self.device)
            if pivot is None:
                pivot = joint1_pivot(sim_model.model)
        if backend.num_envs != cfg.num_envs:
            raise DextagError(f"backend: expected {cfg.num_envs} worlds, found {backend.num_envs}")
        self.backend, self.tactile = backend, tactile_sensor
        ctrl_range = torch.as_tensor(ctrl_range, dtype=torch.float32, device=self.device)
        self.ctrl_low, self.ctrl_high = ctrl_range[:N_ACTIONS, 0], ctrl_range[:N_ACTIONS, 1]
        self.symmetry_axis = None if symmetry_axis is None else torch.as_tensor(symmetry_axis, dtype=torch.float32,
                                                                                device=self.device)
        self.pivot = torch.zeros(3, device=self.device) if pivot is None else torch.as_tensor(
            pivot, dtype=torch.float32, device=self.device)
        self.weights = R.variant_weights(cfg.rewards, cfg.variant)
        self.limits = dataclasses.replace(cfg.terminations, student=cfg.student or cfg.terminations.student)
        if self.limits.tool_point_functional > 0 and self.refs.phase is None:
            raise DextagError("terminations:tool_point_functional: expected references with phases, found none")
        self.tool_point = torch.as_tensor(functional_point(get_object(cfg.object)), dtype=torch.float32, device=self.device) \
            if self.weights.tool_point != 0 or self.limits.tool_point_functional > 0 else None
        if self.weights.contact_force != 0 and self.refs.fingertip_dist is None:
            raise DextagError("rewards:contact_force: expected reference fingertip-object distances (object parts), "
                              "found none")
        self.tip_pixels = fingertip_pixel_matrix(self.device) if self.weights.contact_force != 0 else None
        self.residual_scales = residual_scales(cfg).to(self.device)
        self.spec = obs_spec(cfg.variant)
        self.generator = torch.Generator(device=self.device).manual_seed(cfg.seed)
        self.future_offsets = torch.arange(1, FUTURE_FRAMES + 1, device=self.device) * FUTURE_STRIDE

        n, dev = self.num_envs, self.device
        self.max_episode_length = int(self.refs.lengths.max()) - 1
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.common_step_counter = int(cfg.table_force_step_offset)  # training steps for the curriculum
        self.ref_idx = torch.zeros(n, dtype=torch.long, device=dev)
        self.start = torch.zeros(n, dtype=torch.long, device=dev)
        self.t = torch.zeros(n, dtype=torch.long, device=dev)
        self.aug = aug_lib.identity(n, self.pivot, dev)
        self.arm_offset = torch.zeros(n, N_ARM_JOINTS, device=dev)  # rad, arm IK for the augmented wrist
        self.last_action = torch.zeros(n, N_ACTIONS, device=dev)
        self.history = torch.zeros(n, CRITIC_HISTORY, HISTORY_STEP_DIM, device=dev)
        self.tactile_map = torch.zeros(n, TACTILE_PIXELS, device=dev)
        # evaluation book-keeping: the last completion per reference and every finished episode
        self.reference_completions = torch.full((self.refs.num_refs,), float("nan"), device=dev)
        self.completion_log: list[tuple[int, float]] = []
        self.episodes_finished = torch.zeros(n, dtype=torch.long, device=dev)
        self.last_reward_terms: dict[str, Tensor] = {}  # unweighted (N,) terms of the last step
        self.last_terminations: dict[str, Tensor] = {}  # (N,) bool reasons of the last step

        self._reset_envs(torch.arange(n, device=dev))
        self.state = self.backend.state()
        self.tactile_map = self._tactile(self.state)
        obs = self._observations(self.state)
        self._check_spec(obs)

    # --- rsl_rl VecEnv ------------------------------------------------------------------------

    def get_observations(self) -> TensorDict:
        return self._observations(self.state)

    def step(self, actions: Tensor) -> tuple[TensorDict, Tensor, Tensor, dict]:
        action = torch.nan_to_num(actions.to(self.device), nan=0.0).clamp(-1.0, 1.0)
        ctrl = self.action_to_ctrl(action)
        self.backend.step(ctrl)
        self.t += 1
        self.episode_length_buf += 1
        self.common_step_counter += 1
        s = self.backend.state()
        tac = self._tactile(s)
        target = self._targets(self.refs.frame(self.ref_idx, self.t))

        terms = self._reward_terms(s, tac, target, action)
        reward = torch.nan_to_num(R.weighted_sum(terms, self.weights), nan=0.0, posinf=0.0, neginf=0.0)
        reward = reward * self.cfg.reward_scale
        reasons = TERM.compute_terminations(s, target["fingertip_world"], target["object_pos"], target["object_quat"],
                                            self.limits, self.curriculum_step, self.symmetry_axis)
        if self.limits.tool_point_functional > 0:
            reasons["tool_point"] = TERM.tool_point_mismatch(
                s.object_pos, s.object_quat, target["object_pos"], target["object_quat"], self.tool_point,
                target["phase"] == FUNCTIONAL_PHASE, self.limits.tool_point_functional)
        reasons.update(self.extra_terminations(s, target, terms))
        terminated = TERM.any_termination(reasons)
        self.last_reward_terms, self.last_terminations = terms, reasons  # (N,) each: replay and evaluation
        time_out = (self.t >= self.refs.lengths[self.ref_idx] - 1) & ~terminated
        done = terminated | time_out

        self._push_history(s, action)
        self.last_action = action
        extras = {"time_outs": time_out, "log": self._log(terms, reasons, done)}
        done_ids = done.nonzero().squeeze(-1)
        if done_ids.numel():
            tracked = torch.where(time_out, self.t - self.start, self.t - 1 - self.start)[done_ids]
            comp = completion(tracked, self.start[done_ids], self.refs.lengths[self.ref_idx[done_ids]])
            extras["log"]["episode/completion"] = comp.mean()
            self._record_completion(done_ids, comp)
            self._reset_envs(done_ids)
            s = self.backend.state()
            tac = tac.clone()
            tac[done_ids] = self._tactile(s.index(done_ids))
        self.state, self.tactile_map = s, tac
        return self._observations(s), reward, done, extras

    # --- reset --------------------------------------------------------------------------------

    def reset(self) -> TensorDict:
        """Reset every env (new references / start frames) and return the observations."""
        self._reset_envs(torch.arange(self.num_envs, device=self.device))
        self.state = self.backend.state()
        self.tactile_map = self._tactile(self.state)
        return self._observations(self.state)

    def _sample_starts(self, ids: Tensor) -> tuple[Tensor, Tensor]:
        m = self.refs.num_refs
        if self.cfg.mode == "eval":
            return ids % m, torch.zeros_like(ids)
        ref = torch.randint(0, m, (len(ids),), generator=self.generator, device=self.device)
        span = ((self.refs.lengths[ref] - 1).float() * self.cfg.rsi_max_start).long().clamp_min(1)
        if self.refs.start_ok is None:
            start = (torch.rand(len(ids), generator=self.generator, device=self.device) * span).long()
        else:
            # uniform over the reference's valid start frames in [0, span); frame 0 if none is valid
            frames = torch.arange(self.refs.max_len, device=self.device)
            weight = (self.refs.start_ok[ref] & (frames[None] < span[:, None])).float()
            weight[weight.sum(dim=1) == 0, 0] = 1.0
            start = torch.multinomial(weight, 1, generator=self.generator).squeeze(1)
        # a share of episodes starts where evaluation does (frame 0), so the approach is practised too
        if self.cfg.rsi_frame0_fraction > 0:
            from_first = torch.rand(len(ids), generator=self.generator, device=self.device) < self.cfg.rsi_frame0_fraction
            start = torch.where(from_first, torch.zeros_like(start), start)
        return ref, start

    def _reset_envs(self, ids: Tensor, retries: int | None = None) -> None:
        """Reference state initialisation for envs `ids` (long indices).

        Training: a start whose fingertips penetrate the object deeper than `rsi_max_penetration` (the
        contact solver would eject it: a "speed" failure at the first step) is redrawn up to
        `rsi_retries` times; the last draw stays.
        """
        retries = self.cfg.rsi_retries if retries is None else retries
        self._place(ids)
        if self.cfg.mode == "train" and retries > 0 and self.cfg.rsi_max_penetration > 0:
            dist = self.backend.state().fingertip_dist[ids]
            bad = ids[(dist.min(dim=-1).values < -self.cfg.rsi_max_penetration).to(ids.device)]
            if bad.numel():
                self._reset_envs(bad, retries - 1)

    def _place(self, ids: Tensor) -> None:
        """Draw a reference, start frame and augmentation for `ids` and put the worlds there."""
        ref, start = self._sample_starts(ids)
        self.ref_idx[ids], self.start[ids], self.t[ids] = ref, start, start
        self.episode_length_buf[ids] = 0
        frame0 = self.refs.frame(ref, start)
        use_aug = self.cfg.augment.enabled and (self.cfg.mode == "train" or self.cfg.augment_in_eval)
        if use_aug:
            new = aug_lib.sample(self.cfg.augment, frame0["object_pos"], self.pivot, self.generator)
        else:
            new = aug_lib.identity(len(ids), self.pivot, self.device)
        self.aug.assign(ids, new)
        self.arm_offset[ids] = 0.0
        tg = self._targets(frame0, ids)
        if use_aug and self.cfg.augment_arm_ik:
            # the wrist moved by shift + scale: re-solve the arm so the start state matches the augmented pose
            yaw_only = aug_lib.Augmentation(new.yaw, torch.zeros_like(new.shift), torch.ones_like(new.scale),
                                            new.center, new.pivot)
            shift = tg["wrist_pos"] - aug_lib.apply_points(yaw_only, frame0["wrist_pos"])
            self.arm_offset[ids] = aug_lib.arm_joint_offset(tg["joint_pos"][:, ARM], shift)
            tg = self._targets(frame0, ids)
        n_ids = len(ids)
        qpos = torch.zeros(self.num_envs, N_ACTIONS + 7, device=self.device)
        qpos[ids, ROBOT] = tg["joint_pos"]
        if self.refs.start_hand_pos is not None:  # fingers on the object's surface, not at the squeezed targets
            qpos[ids, HAND] = self.refs.frame(ref, start, names=("start_hand_pos",))["start_hand_pos"]
        qpos[ids, N_ACTIONS:N_ACTIONS + 3] = tg["object_pos"]
        qpos[ids, N_ACTIONS + 3:] = tg["object_quat"]
        qvel = torch.zeros(self.num_envs, N_ACTIONS + 6, device=self.device)
        mask = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        mask[ids] = True
        self.backend.reset(mask, SimpleNamespace(qpos=qpos, qvel=qvel))
        a0 = self.ctrl_to_action(tg["joint_pos"])
        self.last_action[ids] = a0
        step = torch.cat([tg["joint_pos"], torch.zeros(n_ids, N_ACTIONS, device=self.device), a0], dim=-1)
        self.history[ids] = step[:, None, :].expand(n_ids, CRITIC_HISTORY, HISTORY_STEP_DIM)

    # --- pieces ---------------------------------------------------------------------------------

    @property
    def curriculum_step(self) -> int:
        """Step of the table-force curriculum: training steps so far; evaluation uses the final limit."""
        if self.cfg.mode == "eval":
            return int(self.limits.table_force_schedule[-1][0])
        return self.common_step_counter

    def extra_terminations(self, s, target: dict[str, Tensor], terms: dict[str, Tensor]) -> dict[str, Tensor]:
        """Hook for configurations of this env (e.g. `envs.maniptrans`): more `{reason: (N,) bool}`.

        Called every step after the standard tests with the sim state, the augmented targets of the
        current frame and the unweighted reward terms; the default adds nothing.
        """
        return {}

    # --- actions and joint targets (public: the distillation teacher adapter and the replays use them) ---

    def reference_joints(self, offset: int = 1) -> Tensor:
        """(N,27) rad: the augmented reference joint targets of frame t + `offset` (1: the next action's target)."""
        return self._targets(self.refs.frame(self.ref_idx, self.t + offset))["joint_pos"]

    def reference_action(self) -> Tensor:
        """(N,27) the action that commands the next (augmented) reference joints: open-loop replay.

        Absolute mode: the joints normalised to [-1, 1]; residual mode: zeros.
        """
        return self.ctrl_to_action(self.reference_joints(1))

    def action_to_ctrl(self, action: Tensor) -> Tensor:
        """(N,27) actions in [-1, 1] -> joint-position targets (N,27) rad in this env's action mode: absolute
        (linear over the ctrlrange) or residual (`residual_to_ctrl`)."""
        if self.cfg.action_mode == "residual":
            return self.residual_to_ctrl(action)
        return self.ctrl_low + 0.5 * (action + 1.0) * (self.ctrl_high - self.ctrl_low)

    def residual_to_ctrl(self, action: Tensor) -> Tensor:
        """(N,27) residual actions -> joint targets (N,27) rad: reference joints of frame t+1 + `residual_scales`
        * action, clamped to the ctrlrange (whatever this env's own action mode)."""
        ref = self.reference_joints(1)
        return torch.maximum(torch.minimum(ref + self.residual_scales * action, self.ctrl_high), self.ctrl_low)

    def ctrl_to_action(self, joint_pos: Tensor) -> Tensor:
        """Joint targets (.., 27) rad -> the absolute-mode action that commands them, in [-1, 1] (residual
        mode: zeros, the action that commands the reference)."""
        a = 2.0 * (joint_pos - self.ctrl_low) / (self.ctrl_high - self.ctrl_low) - 1.0
        return a.clamp(-1.0, 1.0) if self.cfg.action_mode == "absolute" else torch.zeros_like(a)


    def _targets(self, frames: dict[str, Tensor], ids: Tensor | None = None) -> dict[str, Tensor]:
        """Augmented reference targets for frames {field: (n, [K,] ...)} of envs `ids` (default all)."""
        aug = self.aug if ids is None else self.aug.index(ids)
        wrist_pos = aug_lib.apply_points(aug, frames["wrist_pos"])
        wrist_quat = aug_lib.apply_quats(aug, frames["wrist_quat"])
        tips_local = aug_lib.apply_local(aug, frames["fingertip_local"])
        joints = frames["joint_pos"].clone()
        offset = self.arm_offset if ids is None else self.arm_offset[ids]
        offset = offset.reshape(offset.shape[:1] + (1,) * (joints.dim() - 2) + offset.shape[1:])
        joints[..., ARM] = aug_lib.apply_arm_joints(aug, joints[..., ARM]) + offset
        out = {
            "joint_pos": joints,
            "wrist_pos": wrist_pos,
            "wrist_quat": wrist_quat,
            "fingertip_world": ReferenceSet.fingertip_world(wrist_pos, wrist_quat, tips_local),
            "object_pos": aug_lib.apply_points(aug, frames["object_pos"]),
            "object_quat": aug_lib.apply_quats(aug, frames["object_quat"]),
        }
        for name in ("tactile", "phase"):
            if name in frames:
                out[name] = frames[name]
        if "fingertip_dist" in frames:
            scale = aug.scale.reshape((-1,) + (1,) * (frames["fingertip_dist"].dim() - 1))
            out["fingertip_dist"] = frames["fingertip_dist"] * scale
        return out

    def _tactile(self, s) -> Tensor:
        """Simulated tactile map (n, 768) N for the state rows of `s`."""
        if self.tactile is None:
            return torch.zeros(s.qpos.shape[0], TACTILE_PIXELS, device=self.device)
        data = self.tactile.update(s.hand_body_pos, s.hand_body_quat, s.object_pos, s.object_quat)
        return torch.nan_to_num(data.map.reshape(-1, TACTILE_PIXELS), nan=0.0, posinf=0.0)

    def _reward_terms(self, s, tac: Tensor, tg: dict[str, Tensor], action: Tensor) -> dict[str, Tensor]:
        t_ref = tg["tactile"].reshape(-1, 24, 32)
        gates = (R.tactile_gates(self.cfg.variant, t_ref, tg.get("fingertip_dist"))
                 if "tactile_prox" in R.VARIANT_TERMS[self.cfg.variant] else None)  # the variant's contact gates
        terms = {
            "wrist_pos": R.wrist_pos(s.wrist_pos, tg["wrist_pos"]),
            "wrist_rot": R.wrist_rot(s.wrist_quat, tg["wrist_quat"]),
            "fingertip_pos": R.fingertip_pos(s.fingertip_pos, tg["fingertip_world"], finger_weights=self._tip_weights(gates)),
            "hand_joints": R.hand_joints(s.qpos[:, HAND], tg["joint_pos"][:, HAND]),
            "object_pos": R.object_pos(s.object_pos, tg["object_pos"]),
            "object_rot": R.object_rot(s.object_quat, tg["object_quat"], self.symmetry_axis),
        }
        if self.weights.fingertip_weighted != 0:
            terms["fingertip_weighted"] = R.fingertip_weighted(s.fingertip_pos, tg["fingertip_world"])
        if self.weights.contact_force != 0:
            tip_force = tac.reshape(-1, TACTILE_PIXELS) @ self.tip_pixels.T  # (N,5) N: the sensor over each P_i
            terms["contact_force"] = R.contact_force(tip_force, R.contact_weight(tg["fingertip_dist"]))
        if self.weights.tool_point != 0:
            terms["tool_point"] = R.tool_point(s.object_pos, s.object_quat, tg["object_pos"], tg["object_quat"],
                                               self.tool_point)
        terms.update(R.tactile_terms(self.cfg.variant, s.fingertip_dist, tac.reshape(-1, 24, 32), t_ref,
                                     tg.get("fingertip_dist"), gates=gates))
        terms["action_rate"] = R.action_rate(action, self.last_action)
        terms["joint_vel"] = R.joint_vel(s.qvel[:, ROBOT])
        terms["table_contact"] = R.table_contact(s.table_force)
        terms["arm_contact"] = R.arm_contact(s.arm_contact_force)
        return terms

    def _tip_weights(self, gates: Tensor | None) -> Tensor | None:
        """(N,5) per-finger weights of the fingertip tracking term: `fingertip_pos_on_contact` where the variant's
        contact gate is on (None: the paper's uniform mean, or a variant without a contact gate)."""
        share = self.weights.fingertip_pos_on_contact
        return None if share == 1.0 or gates is None else torch.where(gates, share, 1.0)

    def _push_history(self, s, action: Tensor) -> None:
        step = torch.cat([s.qpos[:, ROBOT], s.qvel[:, ROBOT], action], dim=-1)
        self.history = torch.cat([self.history[:, 1:], torch.nan_to_num(step)[:, None]], dim=1)

    def _observations(self, s) -> TensorDict:
        n = self.num_envs
        offsets = torch.cat([torch.ones(1, dtype=torch.long, device=self.device), self.future_offsets])
        tg = self._targets(self.refs.window(self.ref_idx, self.t, offsets))
        frames = encode_frames(tg, s)  # (N, 17, 56): next frame + 16 future
        ref_now, future = frames[:, 0], frames[:, 1:]
        q, qd = s.qpos[:, ROBOT], s.qvel[:, ROBOT]
        state = torch.cat([
            q, qd, s.wrist_pos, s.wrist_quat, s.wrist_linvel, s.wrist_angvel,
            (s.fingertip_pos - s.wrist_pos[:, None]).flatten(1), s.object_pos - s.wrist_pos, s.object_quat,
            s.object_linvel, s.object_angvel, s.fingertip_dist, self.last_action,
        ], dim=-1)
        tactile = self.tactile_map if self.cfg.tactile_input else torch.zeros_like(self.tactile_map)
        policy = torch.cat([ref_now, state, tactile], dim=-1)
        history = self.history.flatten(1)
        critic = [policy, future.flatten(1)]
        if "t_ref" in dict(self.spec["critic"]):
            critic.append(self.refs.frame(self.ref_idx, self.t + 1, names=("tactile",))["tactile"])
        critic.append(history)
        student = torch.cat([q, qd, s.wrist_pos, s.wrist_quat, self.last_action, history], dim=-1)
        student_future = torch.cat([tg["object_pos"][:, 1:] - s.wrist_pos[:, None], tg["object_quat"][:, 1:]], dim=-1)
        groups = {"policy": policy, "future": future, "critic": torch.cat(critic, dim=-1), "student": student,
                  "student_future": student_future}
        clean = {k: torch.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0) for k, v in groups.items()}
        return TensorDict(clean, batch_size=[n], device=self.device)

    def _check_spec(self, obs: TensorDict) -> None:
        for group in self.spec:
            want = (self.num_envs, *group_shape(self.spec, group))
            if tuple(obs[group].shape) != want:
                raise AssertionError(f"obs group {group}: spec says {want}, built {tuple(obs[group].shape)}")
        if self.cfg.print_spec and self.cfg.variant not in _PRINTED_SPECS:
            _PRINTED_SPECS.add(self.cfg.variant)
            print(f"TrackingEnv observation groups (variant {self.cfg.variant}):\n{format_spec(self.spec)}", flush=True)

    def _log(self, terms: dict[str, Tensor], reasons: dict[str, Tensor], done: Tensor) -> dict[str, Tensor | float]:
        log: dict[str, Tensor | float] = {f"reward/{k}": torch.nan_to_num(v).mean() for k, v in terms.items()}
        for k, v in R.obj_hand_aggregates(terms).items():
            log[f"reward/{k}"] = v.mean()
        n_done = done.sum()
        if n_done:
            for k, v in reasons.items():
                log[f"termination/{k}"] = (v & done).sum() / n_done
        log["curriculum/table_force_limit"] = TERM.table_force_limit(self.curriculum_step,
                                                                     self.limits.table_force_schedule)
        return log

    def _record_completion(self, ids: Tensor, comp: Tensor) -> None:
        refs = self.ref_idx[ids]
        self.reference_completions[refs] = comp
        self.episodes_finished[ids] += 1
        if self.cfg.mode == "eval":
            self.completion_log.extend(zip(refs.tolist(), comp.tolist()))

    def reference_completion(self) -> Tensor:
        """(M,) the last recorded completion of each reference (NaN: no episode finished yet)."""
        return self.reference_completions.clone()

    def close(self) -> None:
        close = getattr(self.backend, "close", None)
        if close is not None:
            close()
