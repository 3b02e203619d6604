"""ManipTrans' two stages: the imitator sees no object, the residual policy composes with the frozen imitator
(residual 0 -> the imitator's action exactly), the contact-miss termination on a hand-made case, and both methods
share the learner settings except the declared fields."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from dextag.envs import maniptrans as mt
from dextag.envs.obs import REF_FRAME_DIM
from dextag.rl.config import config_to_dict, rsl_rl_cfg
from dextag.rl.imitator import ImitatorActor, ResidualActor, ResidualHead
from dextag.rl.tasks import MANIPTRANS_FIELDS, make_config, maniptrans, maniptrans_imitator

N, A = 6, 27
ACTOR_KW = dict(hidden_dims=[16, 16], obs_normalization=True, future_group="future", tactile_slices=[[183, 951]],
                tactile_hidden=8, tactile_latent=4, tcn_channels=4, tcn_kernel=3, tcn_layers=2, tcn_latent=8,
                distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.1})


def _obs(seed=0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    return TensorDict({"policy": torch.randn(N, 951, generator=g),
                       "future": torch.randn(N, 16, REF_FRAME_DIM, generator=g)}, batch_size=[N])


def _imitator_kw():
    policy_cols, future_cols = mt.hand_only_columns()
    return {**ACTOR_KW, "hidden_policy": policy_cols, "hidden_future": future_cols}


GROUPS = {"actor": ["policy", "future"]}


def test_hand_only_columns_are_the_object_terms():
    policy_cols, future_cols = mt.hand_only_columns()
    # a reference frame: joints 27, wrist 3 + 4, tips 15, then object pos 3 + quat 4 (the last 7 of 56)
    assert future_cols == list(range(49, 56))
    # policy = ref_now (56) + state (127) + t_sim (768); the state's object terms are pos_rel 3, quat 4, linvel 3,
    # angvel 3 (after joints 54, wrist 13, tips 15 = 82) and fingertip_dist 5 (before last_action 27)
    state = [c - 56 for c in policy_cols if 56 <= c < 183]
    assert state == list(range(82, 95)) + list(range(95, 100))
    assert [c for c in policy_cols if c >= 183] == list(range(183, 951))
    assert len(policy_cols) == 7 + 18 + 768


def test_the_imitator_ignores_every_object_input():
    torch.manual_seed(0)
    actor = ImitatorActor(_obs(), GROUPS, "actor", A, **_imitator_kw()).eval()
    obs = _obs(1)
    other = obs.clone()
    policy_cols, future_cols = mt.hand_only_columns()
    other["policy"][:, policy_cols] += 3.0
    other["future"][:, :, future_cols] -= 2.0
    torch.testing.assert_close(actor(obs), actor(other), rtol=0, atol=0)
    moved = obs.clone()
    moved["policy"][:, 0] += 1.0  # a hand input (the first reference joint) does change it
    assert not torch.equal(actor(obs), actor(moved))


def _residual(tmp_path, gain=2.0):
    """A residual actor over an imitator with random (trained-looking) weights, saved the way rl.run_dir saves it."""
    torch.manual_seed(1)
    base = ImitatorActor(_obs(), GROUPS, "actor", A, **_imitator_kw())
    with torch.no_grad():
        for p in base.parameters():
            p.add_(0.1 * torch.randn_like(p))
    path = tmp_path / "imitator.pt"
    torch.save({"actor_state_dict": base.state_dict(), "critic_state_dict": {}, "optimizer_state_dict": {},
                "iterations": 1, "env_steps": 1}, path)
    res = ResidualActor(_obs(), GROUPS, "actor", A, imitator=_imitator_kw(), imitator_checkpoint=str(path),
                        residual_gain=gain, **ACTOR_KW)
    return res.eval(), base.eval()


def test_residual_zero_gives_the_imitators_action_exactly(tmp_path):
    res, base = _residual(tmp_path)
    obs = _obs(2)
    last = [m for m in res.mlp.mlp.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()
        expected = base(obs)
    torch.testing.assert_close(res(obs), expected, rtol=0, atol=0)
    torch.testing.assert_close(res.base_action(obs), expected, rtol=0, atol=0)
    # and the composition is base + gain * residual for a nonzero residual
    with torch.no_grad():
        last.bias.copy_(torch.linspace(-0.1, 0.1, A))
    torch.testing.assert_close(res(obs), expected + 2.0 * torch.linspace(-0.1, 0.1, A), rtol=0, atol=1e-6)


def test_the_imitator_is_frozen_and_starts_as_the_policy(tmp_path):
    res, base = _residual(tmp_path)
    assert all(not p.requires_grad for p in res.imitator.parameters())
    trainable = [n for n, p in res.named_parameters() if p.requires_grad]
    assert trainable and not any(n.startswith("imitator.") for n in trainable)
    res.train()
    assert not res.imitator.training  # the imitator stays in eval mode
    obs = _obs(3)
    # the untrained residual head is 0.01-scaled: the first policy is (close to) the imitator
    with torch.no_grad():
        assert (res(obs) - base(obs)).abs().max() < 0.05
    res.update_normalization(obs)  # normaliser statistics of the residual only
    before = [b.clone() for b in res.imitator.buffers()]
    res.update_normalization(_obs(4))
    assert all(torch.equal(a, b) for a, b in zip(before, res.imitator.buffers()))


def test_residual_head_adds_to_the_last_columns_of_the_latent():
    head = ResidualHead(torch.nn.Linear(5, 2), action_dim=2, gain=2.0)
    with torch.no_grad():
        head.mlp.weight.zero_()
        head.mlp.bias.copy_(torch.tensor([0.25, -0.5]))
    latent = torch.tensor([[9.0, 9.0, 9.0, 0.1, 0.2]])
    torch.testing.assert_close(head(latent), torch.tensor([[0.1 + 0.5, 0.2 - 1.0]]))


# --- contact-miss on the env, hand-made ----------------------------------------------------------------

@pytest.fixture(scope="module")
def pen():
    from dextag.assets.objects import get_object
    from dextag.assets.scene import build_scene
    from dextag.sim.model import prepare_model

    obj = get_object("pen")
    return SimpleNamespace(obj=obj, sim_model=prepare_model(build_scene(obj)))


def _env(pen, num_envs=3, mode="train", maniptrans_cfg=None):
    from dextag.envs.augment import AugmentConfig
    from dextag.envs.config import TrackingEnvConfig
    from dextag.envs.reference import ReferenceSet
    from dextag.envs.scene import joint1_pivot
    from dextag.sim.backend import make_backend
    from dextag.tactile.sensor import TactileSensor

    be = make_backend("cpu", pen.sim_model, num_envs, 4, object_parts=pen.obj.parts, nthread=1)
    refs = ReferenceSet.hold(be.state().index(torch.zeros(1, dtype=torch.long)), "pen", 40, object_parts=pen.obj.parts)
    names = be.hand_body_names
    pts = SimpleNamespace(body=list(names), pos=np.zeros((len(names), 3)), pixel=np.arange(len(names)) * 7)
    cfg = TrackingEnvConfig(num_envs=num_envs, mode=mode, print_spec=False, augment=AugmentConfig(enabled=False),
                            variant="no_tactile", rewards=mt.maniptrans_weights(), tactile_input=False)
    return mt.ManipTransEnv(cfg, refs, maniptrans=maniptrans_cfg, backend=be,
                            ctrl_range=pen.sim_model.model.actuator_ctrlrange,
                            tactile_sensor=TactileSensor(pts, pen.obj, body_names=names),
                            symmetry_axis=pen.obj.symmetry_axis, pivot=joint1_pivot(pen.sim_model.model))


def test_contact_miss_fires_after_three_frames_without_robot_contact(pen):
    env = _env(pen)
    pixels = env._contact_pixels  # (5, 768): each fingertip's pixel set
    human = torch.full((3, 5), 0.05)
    human[:, 0] = 0.003  # every human thumb is 3 mm from the object
    human[2, 0] = 0.006  # env 2: 6 mm, outside ManipTrans' 5 mm
    target = {"fingertip_dist": human}
    env.episode_length_buf[:] = 20  # past the 8 grace steps
    tactile = torch.zeros(3, 768)
    tactile[1] = 0.2 * pixels[0]  # env 1: the robot thumb touches (force on its pixels)
    fired = []
    for _ in range(3):
        env._step_tactile = tactile
        fired.append(env.extra_terminations(None, target, {})["contact_miss"].tolist())
    # a new episode's history counts as contact: env 0 misses only once 3 frames have passed without contact
    assert fired == [[False, False, False], [False, False, False], [True, False, False]]
    # one frame of contact within the last 3 keeps env 0 alive
    tactile[0] = 0.1 * pixels[0]
    env._step_tactile = tactile
    assert env.extra_terminations(None, target, {})["contact_miss"].tolist() == [False, False, False]
    # within the grace steps no failure is checked; a reset env starts with a fresh history
    env.episode_length_buf[:] = 5
    env._step_tactile = torch.zeros(3, 768)
    for _ in range(3):
        assert not env.extra_terminations(None, target, {})["contact_miss"].any()
    env.episode_length_buf[:] = 20
    env._place(torch.tensor([0]))
    env.episode_length_buf[:] = 20
    assert env.extra_terminations(None, target, {})["contact_miss"].tolist() == [False, True, False]


def test_contact_miss_is_training_only_and_off_for_the_imitator(pen):
    assert not _env(pen, mode="eval")._checks_contact_miss
    assert not _env(pen, maniptrans_cfg=mt.ManipTransConfig(stage="imitator"))._checks_contact_miss
    assert not _env(pen, maniptrans_cfg=mt.ManipTransConfig(contact_miss=False))._checks_contact_miss
    env = _env(pen)
    _, _, done, extras = env.step(env.reference_action())
    assert "contact_miss" in env.last_terminations  # wired into the env's step


def test_ghost_object_floats_and_the_imitator_has_no_object_limits():
    from dextag.envs.config import TrackingEnvConfig
    from dextag.envs.reference import ReferenceSet

    cfg = TrackingEnvConfig(object="pen", num_envs=2, print_spec=False, variant="no_tactile",
                            rewards=mt.imitator_weights(), tactile_input=False)
    kwargs = mt.ghost_object_backend(cfg)
    be = kwargs["backend"]
    refs = ReferenceSet.hold(be.state().index(torch.zeros(1, dtype=torch.long)), "pen", 40)
    env = mt.ManipTransEnv(cfg, refs, maniptrans=mt.ManipTransConfig(stage="imitator"), **kwargs)
    from types import SimpleNamespace as NS

    s = be.state()
    qpos = s.qpos.clone()
    qpos[:, 27:30] = torch.tensor([0.0, 0.0, 0.3])  # 30 cm above the table, no support
    be.reset(torch.ones(2, dtype=torch.bool), NS(qpos=qpos, qvel=torch.zeros_like(s.qvel)))
    for _ in range(10):
        be.step(qpos[:, :27])
    np.testing.assert_allclose(be.state().object_pos[:, 2].numpy(), 0.3, atol=1e-4)  # no gravity, no contact
    env.episode_length_buf[:] = 20
    limits = env._limits_for_step()
    assert torch.isinf(limits.object_pos).all() and torch.isinf(limits.object_rot_deg).all()
    assert torch.isfinite(limits.fingertip).all()
    assert env.schedule.decay_frames == 128000.0


# --- shared learner settings -----------------------------------------------------------------------------

def _leaves(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        out.update(_leaves(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
    return out


@pytest.mark.parametrize("preset", ["cpu", "smoke", "paper"])
def test_both_methods_share_the_learner_settings_except_the_declared_fields(preset):
    ours = make_config("cup", preset=preset)
    theirs = make_config("cup", preset=preset, baseline="maniptrans")
    a, b = _leaves(config_to_dict(ours)), _leaves(config_to_dict(theirs))
    declared = lambda k: any(k == f or k.startswith(f + ".") for f in MANIPTRANS_FIELDS)  # noqa: E731
    differ = sorted(k for k in a if a[k] != b[k])
    assert differ and all(declared(k) for k in differ), [k for k in differ if not declared(k)]
    assert all(a[k] == b[k] for k in a if k.startswith(("ppo.", "model.", "budget", "env.reward_scale",
                                                      "env.terminations", "env.action_mode", "learner_threads")))
    # and the learner dict rsl_rl receives is the same apart from the actor class (no imitator given here)
    ra = rsl_rl_cfg(dataclasses.replace(ours, env=dataclasses.replace(ours.env, variant="no_tactile")))
    rb = rsl_rl_cfg(theirs)
    assert ra["algorithm"] == rb["algorithm"] and ra["num_steps_per_env"] == rb["num_steps_per_env"]
    assert ra["actor"] == rb["actor"] and ra["critic"] == rb["critic"]
    # the imitator stage: the same learner, the hand-only actor, the hand reward terms
    imi = maniptrans_imitator(theirs)
    ri = rsl_rl_cfg(imi)
    assert ri["algorithm"] == rb["algorithm"] and ri["actor"]["class_name"] == "dextag.rl.imitator:ImitatorActor"
    assert {k: v for k, v in ri["actor"].items() if k not in ("class_name", "hidden_policy", "hidden_future")} == \
        {k: v for k, v in rb["actor"].items() if k != "class_name"}
    assert imi.env.rewards.object_pos == 0 and imi.env.rewards.contact_force == 0 and imi.maniptrans.stage == "imitator"


def test_residual_config_needs_a_real_imitator_run(tmp_path):
    from dextag.errors import DextagError

    cfg = maniptrans(make_config("cup", preset="smoke"), imitator_run=str(tmp_path))
    with pytest.raises(DextagError, match="expected the config of a ManipTrans imitator run"):
        rsl_rl_cfg(cfg)
    with pytest.raises(DextagError, match="physics_curriculum"):
        dataclasses.replace(cfg, maniptrans=dataclasses.replace(cfg.maniptrans, physics_curriculum=True)).check()
