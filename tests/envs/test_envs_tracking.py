"""TrackingEnv on the real pen scene (CPU backend): obs groups, VecEnv contract, time-outs, completion."""

import pytest
import torch
from tensordict import TensorDict

from dextag.envs.obs import VARIANTS, group_shape, obs_spec


def reference_action(env):
    """The absolute-mode action that commands the (unaugmented) reference joints of the next frame."""
    nxt = env.refs.frame(env.ref_idx, env.t + 1)["joint_pos"]
    return env.ctrl_to_action(nxt)


@pytest.mark.parametrize("variant", VARIANTS)
def test_obs_groups_match_the_spec_for_every_variant(make_env, hold_refs, variant):
    env = make_env(hold_refs(), num_envs=3, variant=variant)
    obs = env.get_observations()
    spec = obs_spec(variant)
    assert list(obs.keys()) == list(spec)
    for g in spec:
        assert tuple(obs[g].shape) == (3, *group_shape(spec, g))
    assert obs["critic"].shape[1] == (3263 if variant in ("full", "prox_only", "sim_only") else 2495)
    assert obs["policy"].shape[1] == 951 and obs["future"].shape[1:] == (16, 56)


def test_vecenv_contract_and_time_outs(make_env, hold_refs):
    length = 6
    env = make_env(hold_refs(length=length), num_envs=4, mode="eval")
    assert env.num_actions == 27 and env.max_episode_length == length - 1
    assert env.cfg is not None and env.episode_length_buf.shape == (4,)
    for k in range(length - 1):
        obs, rew, done, extras = env.step(reference_action(env))
        assert isinstance(obs, TensorDict) and rew.shape == (4,) and done.shape == (4,) and done.dtype == torch.bool
        assert extras["time_outs"].dtype == torch.bool and extras["time_outs"].shape == (4,)
        assert all("/" in key for key in extras["log"])
        assert torch.isfinite(rew).all()
        if k < length - 2:
            assert not done.any(), extras["log"]
    # holding the home pose tracks every frame: every env times out at the last frame, completion 1
    assert done.all() and extras["time_outs"].all()
    assert extras["log"]["episode/completion"] == pytest.approx(1.0)
    assert torch.allclose(env.reference_completion(), torch.ones(2))
    assert len(env.completion_log) == 4
    # after the automatic reset every env is back at frame 0
    assert (env.t == 0).all() and (env.episode_length_buf == 0).all()


def test_termination_gives_partial_completion(make_env, hold_refs):
    refs = hold_refs(m=1, length=11)
    refs.object_pos[0, 3:, 0] += 0.10  # the reference object jumps 10 cm away at frame 3
    env = make_env(refs, num_envs=2, mode="eval")
    for k in range(3):
        _, _, done, extras = env.step(reference_action(env))
    assert done.all() and not extras["time_outs"].any()
    assert extras["log"]["termination/object_pos"] == pytest.approx(1.0)
    # frames 1 and 2 were tracked out of 10
    assert env.reference_completion()[0].item() == pytest.approx(2 / 10)


def test_rewards_are_high_when_tracking_and_logged_per_term(make_env, hold_refs):
    env = make_env(hold_refs(), num_envs=2, mode="eval")
    _, rew, _, extras = env.step(reference_action(env))
    log = extras["log"]
    for term in ("wrist_pos", "wrist_rot", "fingertip_pos", "hand_joints", "object_pos", "object_rot"):
        assert log[f"reward/{term}"] > 0.8, (term, log)
    assert "reward/tactile_prox" in log and "reward/tactile_sim" in log
    assert log["reward/Obj"] == pytest.approx(log["reward/object_pos"] + log["reward/object_rot"])


def test_no_tactile_variant_logs_no_tactile_terms(make_env, hold_refs):
    env = make_env(hold_refs(), num_envs=2, variant="no_tactile")
    _, _, _, extras = env.step(torch.zeros(2, 27))
    assert not any(k.startswith("reward/tactile") for k in extras["log"])


def test_training_resets_are_seeded(make_env, hold_refs):
    refs = hold_refs(m=3, length=30)
    a = make_env(refs, num_envs=4, seed=7)
    b = make_env(refs, num_envs=4, seed=7)
    assert torch.equal(a.ref_idx, b.ref_idx) and torch.equal(a.start, b.start)
    torch.testing.assert_close(a.aug.yaw, b.aug.yaw)
    torch.testing.assert_close(a.get_observations()["policy"], b.get_observations()["policy"])
    # augmentation is on in training: the joint1 reference carries the yaw
    assert a.aug.yaw.abs().max() > 0


def test_nan_actions_and_bad_input(make_env, hold_refs):
    from dextag.errors import DextagError

    env = make_env(hold_refs(), num_envs=2)
    obs, rew, _, _ = env.step(torch.full((2, 27), float("nan")))
    assert torch.isfinite(rew).all() and all(torch.isfinite(v).all() for v in obs.values())
    with pytest.raises(DextagError, match="variant: expected one of"):
        make_env(hold_refs(), num_envs=2, variant="bogus")


def test_augmented_reset_matches_the_augmented_reference(make_env, hold_refs):
    """Training resets put the robot and object at the SE(2)+scale-transformed reference start pose."""
    import math

    from dextag.envs.augment import AugmentConfig

    env = make_env(hold_refs(m=2, length=30), num_envs=6, seed=3,
                   augment=AugmentConfig(yaw=math.pi / 6, shift=0.04, scale=(0.9, 1.1)))
    s = env.backend.state()
    tg = env._targets(env.refs.frame(env.ref_idx, env.t))
    assert (env.aug.shift.abs() > 0.005).any() and (env.aug.yaw.abs() > 0.05).any()
    # the object is placed exactly; the arm IK puts the wrist within a few mm of the shifted target
    torch.testing.assert_close(s.object_pos, tg["object_pos"], atol=1e-5, rtol=0)
    assert (s.wrist_pos - tg["wrist_pos"]).norm(dim=-1).max() < 0.005
    # fingertips (hand joints unchanged, wrist-frame tips scaled by s <= 10 %) stay well inside the limits
    assert (s.fingertip_pos - tg["fingertip_world"]).norm(dim=-1).max() < 0.03
    # relative hand-object geometry: the object in the wrist frame is the reference's, scaled by s
    from dextag.geometry import inverse_transform_points as inv

    ref0 = env.refs.frame(env.ref_idx, env.t)
    rel_ref = inv(ref0["wrist_pos"], ref0["wrist_quat"], ref0["object_pos"][:, None])[:, 0]
    rel_tg = inv(tg["wrist_pos"], tg["wrist_quat"], tg["object_pos"][:, None])[:, 0]
    torch.testing.assert_close(rel_tg, env.aug.scale[:, None] * rel_ref, atol=1e-5, rtol=1e-4)


def test_eval_mode_is_deterministic_from_frame_zero(make_env, hold_refs):
    refs = hold_refs(m=3, length=12)
    runs = []
    for _ in range(2):
        env = make_env(refs, num_envs=5, mode="eval", seed=11)
        assert env.ref_idx.tolist() == [0, 1, 2, 0, 1] and (env.start == 0).all()
        assert (env.aug.yaw == 0).all() and (env.aug.scale == 1).all()
        g = torch.Generator().manual_seed(0)
        rews = [env.step(env.reference_action() + 0.01 * torch.randn(5, 27, generator=g))[1] for _ in range(4)]
        runs.append(torch.stack(rews))
    torch.testing.assert_close(runs[0], runs[1], rtol=0, atol=0)


def test_observation_terms_are_relative_to_the_current_state(make_env, hold_refs):
    from dextag.envs.obs import REF_FRAME_TERMS, STATE_TERMS

    env = make_env(hold_refs(m=1, length=30), num_envs=2, mode="eval")
    obs = env.get_observations()
    ref_now = obs["policy"][:, :56]
    offs, cols = 0, {}
    for name, d in REF_FRAME_TERMS:
        cols[name] = ref_now[:, offs:offs + d]
        offs += d
    # the reference holds the current pose: relative positions ~0, relative rotations ~identity
    assert cols["ref_wrist_pos_rel"].abs().max() < 1e-5
    assert cols["ref_object_pos_rel"].abs().max() < 1e-5
    torch.testing.assert_close(cols["ref_wrist_quat_rel"], torch.tensor([[1.0, 0, 0, 0]]).expand(2, 4),
                               atol=1e-5, rtol=0)
    torch.testing.assert_close(cols["ref_joint_pos"], env.state.qpos[:, :27], atol=1e-5, rtol=0)
    # t_sim is the last 768 columns of policy; the critic's history is 8 x 81, oldest first
    torch.testing.assert_close(obs["policy"][:, -768:], env.tactile_map)
    a1 = env.reference_action()
    env.step(a1)
    hist = env.get_observations()["critic"][:, -648:].reshape(2, 8, 81)
    torch.testing.assert_close(hist[:, -1, 54:], a1)  # newest step carries the action just taken
    torch.testing.assert_close(hist[:, -1, :27], env.state.qpos[:, :27])
    assert sum(d for _, d in STATE_TERMS) == 127


def test_default_construction_builds_scene_backend_and_tactile_sensor(hold_refs):
    pytest.importorskip("dextag.tactile.points")
    from dextag.envs.config import TrackingEnvConfig
    from dextag.envs.tracking import TrackingEnv

    env = TrackingEnv(TrackingEnvConfig(num_envs=2, print_spec=False), hold_refs(m=1, length=10))
    assert env.tactile.num_points > 500  # the packaged sample points
    assert env.symmetry_axis is not None  # the pen
    obs, rew, done, extras = env.step(env.reference_action())
    assert obs["policy"].shape == (2, 951) and torch.isfinite(rew).all()


def test_extra_termination_hook(make_env, hold_refs):
    env = make_env(hold_refs(m=1, length=20), num_envs=3, mode="eval")
    env.extra_terminations = lambda s, target, terms: {"custom": torch.tensor([False, True, False])}
    _, _, done, extras = env.step(env.reference_action())
    assert done.tolist() == [False, True, False]
    assert extras["log"]["termination/custom"] == pytest.approx(1.0)


def test_a_diverged_world_terminates_alone_and_is_reset(make_env, hold_refs):
    env = make_env(hold_refs(m=1, length=20), num_envs=3, mode="eval")
    env.step(env.reference_action())
    env.backend._qvel[1, 3] = float("nan")  # world 1 blows up
    obs, rew, done, extras = env.step(env.reference_action())
    assert done.tolist() == [False, True, False]
    assert env.last_terminations["non_finite"].tolist() == [False, True, False]
    assert torch.isfinite(rew).all() and all(torch.isfinite(v).all() for v in obs.values())
    assert env.t.tolist() == [2, 0, 2]  # world 1 restarted its reference
    _, _, done, _ = env.step(env.reference_action())
    assert not done.any()


def test_table_force_curriculum_follows_training_steps_and_eval_uses_the_final_limit(make_env, hold_refs):
    train = make_env(hold_refs(m=1, length=30), num_envs=2, table_force_step_offset=5_000)
    _, _, _, extras = train.step(train.reference_action())
    assert extras["log"]["curriculum/table_force_limit"] == pytest.approx(300.0 - 400.0 / 10_000)  # step 5001
    ev = make_env(hold_refs(m=1, length=30), num_envs=2, mode="eval")
    _, _, _, extras = ev.step(ev.reference_action())
    assert extras["log"]["curriculum/table_force_limit"] == pytest.approx(50.0)


def test_training_starts_skip_frames_the_retargeter_could_not_reach(make_env, hold_refs):
    refs = hold_refs(m=2, length=40)
    refs.start_ok = torch.zeros(2, 40, dtype=torch.bool)
    refs.start_ok[0, 10:12] = True  # reference 0: only frames 10, 11 are valid starts
    refs.start_ok[1, 30:] = True  # reference 1: frames 30.. valid, the RSI span (90 % of 39) ends at 35
    env = make_env(refs, num_envs=64, seed=2)
    for _ in range(3):
        starts0 = env.start[env.ref_idx == 0]
        starts1 = env.start[env.ref_idx == 1]
        assert set(starts0.tolist()) <= {10, 11} and len(starts0) > 0
        assert set(starts1.tolist()) <= set(range(30, 36)) and len(starts1) > 0
        env._reset_envs(torch.arange(64))


def test_no_valid_start_falls_back_to_frame_zero(make_env, hold_refs):
    refs = hold_refs(m=1, length=20)
    refs.start_ok = torch.zeros(1, 20, dtype=torch.bool)
    env = make_env(refs, num_envs=8)
    assert (env.start == 0).all()


def test_penetrating_starts_are_redrawn_when_enabled(make_env, hold_refs):
    env = make_env(hold_refs(m=1, length=20), num_envs=4)
    calls = []
    place = env._place
    env._place = lambda ids: (calls.append(len(ids)), place(ids))
    env.cfg.rsi_retries = 2
    env._reset_envs(torch.arange(4))
    assert calls == [4]  # the home pose does not touch the pen: no redraw
    calls.clear()
    state = env.backend.state

    def deep():  # every fingertip 1 cm inside the object
        s = state()
        s.fingertip_dist = torch.full_like(s.fingertip_dist, -0.01)
        return s

    env.backend.state = deep
    env._reset_envs(torch.arange(4))
    assert calls == [4, 4, 4]  # redrawn twice, then the last draw stays


def test_frame0_fraction_puts_that_share_of_training_starts_at_frame_zero(make_env, hold_refs):
    refs = hold_refs(m=2, length=40)
    assert (make_env(refs, num_envs=64, seed=3, rsi_frame0_fraction=1.0).start == 0).all()
    starts = make_env(refs, num_envs=256, seed=3, rsi_frame0_fraction=0.5).start
    share = (starts == 0).float().mean().item()  # uniform RSI alone puts ~1/35 of starts at 0
    assert 0.35 < share < 0.65
    assert (make_env(refs, num_envs=64, seed=3).start > 0).float().mean() > 0.9  # default: plain RSI


def test_residual_actions_scale_arm_and_hand_separately(make_env, hold_refs):
    """Residual mode: target = reference joints(t+1) + scale * a, 0.1 rad per unit on the arm, 0.5 on the hand."""
    env = make_env(hold_refs(m=2, length=20), num_envs=2, mode="eval", action_mode="residual")
    ref = env._targets(env.refs.frame(env.ref_idx, env.t + 1))["joint_pos"]
    a = torch.full((2, 27), 0.2)
    expect = (ref + torch.tensor([0.02] * 7 + [0.1] * 20)).clamp(env.ctrl_low, env.ctrl_high)
    assert torch.allclose(env.action_to_ctrl(a), expect, atol=1e-6)
    assert torch.allclose(env.action_to_ctrl(torch.zeros(2, 27)), ref.clamp(env.ctrl_low, env.ctrl_high), atol=1e-6)


def test_starts_place_the_hand_in_the_start_posture_and_servo_to_the_reference(make_env, hold_refs):
    """A start is placed in `start_hand_pos` (the retarget's unsqueezed contact posture), while the reference
    joints (the squeezed servo targets) stay what residual actions add to and what is tracked."""
    refs = hold_refs(m=1, length=20)
    refs.start_hand_pos = refs.joint_pos[:, :, 7:].clone() + 0.05
    env = make_env(refs, num_envs=2, mode="eval")
    env.reset()
    q = env.backend.state().qpos[:, :27]
    torch.testing.assert_close(q[:, 7:], refs.start_hand_pos[0, :1].expand(2, 20), atol=1e-5, rtol=0)
    torch.testing.assert_close(q[:, :7], refs.joint_pos[0, :1, :7].expand(2, 7), atol=1e-5, rtol=0)
    torch.testing.assert_close(env.reference_action(), env.ctrl_to_action(refs.joint_pos[0, 1:2].expand(2, 27)))


def test_tool_point_reward_is_logged_when_weighted(make_env, hold_refs):
    from dextag.envs.rewards import RewardWeights

    env = make_env(hold_refs(m=1, length=20), num_envs=2, mode="eval", rewards=RewardWeights(tool_point=1.0))
    env.step(reference_action(env))
    assert "tool_point" in env.last_reward_terms and float(env.last_reward_terms["tool_point"].min()) > 0.9
    plain = make_env(hold_refs(m=1, length=20), num_envs=2, mode="eval")
    plain.step(reference_action(plain))
    assert "tool_point" not in plain.last_reward_terms


def test_tool_point_limit_ends_writing_episodes_only(make_env, hold_refs):
    from dextag.data.demo import PHASES
    from dextag.envs.terminations import TerminationLimits
    from dextag.errors import DextagError

    refs = hold_refs(m=1, length=20)
    limits = TerminationLimits(tool_point_functional=0.01)
    with pytest.raises(DextagError, match="tool_point_functional"):
        make_env(refs, num_envs=2, mode="eval", terminations=limits)  # hold references have no phases
    refs.phase = torch.full(refs.lengths.shape + (20,), PHASES.index("reorient"))
    env = make_env(refs, num_envs=2, mode="eval", terminations=limits)
    env.refs.object_pos += torch.tensor([0.02, 0.0, 0.0])  # after the reset: the reference pen 2 cm away
    env.step(reference_action(env))
    assert not env.last_terminations["tool_point"].any()  # not writing: the paper's limits only
    env.refs.phase[:] = PHASES.index("functional")
    env.step(reference_action(env))
    assert env.last_terminations["tool_point"].all()


def test_gated_fingers_drop_their_tracking_share(make_env, hold_refs):
    """With `fingertip_pos_on_contact` 0, a finger whose reference glove map shows contact leaves the fingertip
    tracking term: the term is the mean of the other four fingers' kernels (the variant's gate: full)."""
    from dextag.envs import rewards as R
    from dextag.envs.rewards import RewardWeights
    from dextag.glove.layout import load_layout

    refs = hold_refs(m=1, length=20)
    refs.tactile[..., torch.as_tensor(load_layout().fingertip_pixels[0])] = 1.0  # the thumb touches throughout
    action = lambda env: env.reference_action()  # noqa: E731
    terms = {}
    for share in (1.0, 0.0):
        env = make_env(refs, num_envs=1, mode="eval", rewards=RewardWeights(fingertip_pos_on_contact=share))
        env.step(action(env))
        terms[share] = env.last_reward_terms["fingertip_pos"]
        tg = env._targets(env.refs.frame(env.ref_idx, env.t))
        kernels = torch.exp(-torch.tensor(R.FINGERTIP_SCALES) * R.fingertip_errors(env.state.fingertip_pos,
                                                                                 tg["fingertip_world"]))
    torch.testing.assert_close(terms[0.0], kernels[:, 1:].sum(-1) / 5)
    assert float(terms[1.0]) > float(terms[0.0])
