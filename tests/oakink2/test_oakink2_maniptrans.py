"""The ManipTrans-style baseline: its formulas against hand-computed values, and the env config."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from dextag.envs import maniptrans as mt
from dextag.envs import rewards as R
from dextag.envs.terminations import TerminationLimits


def test_contact_weight_is_full_within_2cm_and_zero_beyond_3cm():
    d = torch.tensor([[0.0, 0.02, 0.025, 0.03, 0.05]])
    np.testing.assert_allclose(R.contact_weight(d).numpy(), [[1.0, 1.0, 0.5, 0.0, 0.0]], atol=1e-6)


def test_contact_force_reward_hand_computed():
    force = torch.tensor([[2.0, 1.0, 0.0, 0.0, 4.0], [0.0, 0.0, 0.0, 0.0, 0.0]])
    weight = torch.tensor([[1.0, 0.5, 1.0, 1.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]])
    r = R.contact_force(force, weight)
    assert r[0].item() == pytest.approx(math.exp(-1.0 / (2.5 + 1e-5)), rel=1e-6)
    assert r[1].item() == pytest.approx(0.0, abs=1e-30)  # no weighted force -> exp(-1e5)


def test_fingertip_weighted_kernel():
    ref = torch.zeros(1, 5, 3)
    assert R.fingertip_weighted(ref, ref).item() == pytest.approx(3.65)
    fp = ref.clone()
    fp[0, 0, 0] = 0.01  # thumb 1 cm off: 0.9 exp(-1)
    assert R.fingertip_weighted(fp, ref).item() == pytest.approx(0.9 * math.exp(-1.0) + 2.75, rel=1e-6)


def test_tightening_schedule_goes_from_1_to_0_7():
    assert mt.tightening_scale(0) == pytest.approx(1.0)
    assert mt.tightening_scale(3200) == pytest.approx(0.3 / (2 * math.e) + 0.7)
    assert mt.tightening_scale(1e9) == pytest.approx(0.7)
    loose = mt.scheduled_limits(0, TerminationLimits())
    assert loose.object_pos == pytest.approx(0.02 / 0.343)
    assert loose.object_rot_deg == pytest.approx(30 / 0.343)
    np.testing.assert_allclose(loose.fingertip, np.array([0.04, 0.045, 0.05, 0.06, 0.06]) / 0.7)
    tight = mt.scheduled_limits(1e9, TerminationLimits())
    assert tight.object_pos == pytest.approx(0.02) and tight.object_rot_deg == pytest.approx(30.0)
    np.testing.assert_allclose(tight.fingertip, [0.04, 0.045, 0.05, 0.06, 0.06])
    assert tight.table_force_schedule == TerminationLimits().table_force_schedule  # other limits kept


def test_contact_miss_termination():
    human = torch.tensor([[0.004, 0.1, 0.1, 0.1, 0.1], [0.004, 0.1, 0.1, 0.1, 0.1], [0.006, 0.1, 0.1, 0.1, 0.1]])
    history = torch.zeros(3, 3, 5, dtype=torch.bool)
    history[1, 2, 0] = True  # env 1: the robot thumb touched in the last 3 frames
    assert mt.contact_miss(human, history).tolist() == [True, False, False]


def test_weights_switch_off_tactile_and_stability_terms():
    from dextag.rl.tasks import make_config

    w = mt.maniptrans_weights()
    assert (w.tactile_prox, w.tactile_sim, w.action_rate, w.joint_vel, w.fingertip_pos) == (0, 0, 0, 0, 0)
    assert (w.object_pos, w.object_rot, w.wrist_pos, w.wrist_rot, w.contact_force) == (5.0, 1.0, 0.1, 0.6, 1.0)
    cfg = make_config("cup", baseline="maniptrans")
    assert cfg.env.variant == "no_tactile" and cfg.env.rewards == w and cfg.env.rsi_max_start == 0.98
    assert cfg.env_class == "maniptrans" and not cfg.env.tactile_input


@pytest.fixture(scope="module")
def pen():
    from dextag.assets.objects import get_object
    from dextag.assets.scene import build_scene
    from dextag.sim.model import prepare_model

    obj = get_object("pen")
    return SimpleNamespace(obj=obj, sim_model=prepare_model(build_scene(obj)))


def _env(pen, num_envs=2, length=8, mode="train"):
    from dextag.envs.reference import ReferenceSet
    from dextag.envs.augment import AugmentConfig
    from dextag.envs.config import TrackingEnvConfig
    from dextag.envs.scene import joint1_pivot
    from dextag.sim.backend import make_backend
    from dextag.tactile.sensor import TactileSensor

    be = make_backend("cpu", pen.sim_model, num_envs, 4, object_parts=pen.obj.parts, nthread=1)
    refs = ReferenceSet.hold(be.state().index(torch.zeros(1, dtype=torch.long)), "pen", length,
                             object_parts=pen.obj.parts)
    names = be.hand_body_names
    pts = SimpleNamespace(body=list(names), pos=np.zeros((len(names), 3)), pixel=np.arange(len(names)) * 7)
    cfg = TrackingEnvConfig(num_envs=num_envs, mode=mode, print_spec=False, augment=AugmentConfig(enabled=False),
                            variant="no_tactile", rewards=mt.maniptrans_weights(), tactile_input=False)
    return mt.ManipTransEnv(cfg, refs, backend=be, ctrl_range=pen.sim_model.model.actuator_ctrlrange,
                            tactile_sensor=TactileSensor(pts, pen.obj, body_names=names),
                            symmetry_axis=pen.obj.symmetry_axis, pivot=joint1_pivot(pen.sim_model.model))


def test_maniptrans_env_is_the_tracking_env_with_its_terms_and_schedule(pen):
    env = _env(pen)
    assert env.cfg.variant == "no_tactile"
    obs = env.get_observations()
    assert obs["policy"].shape == (2, 951) and obs["critic"].shape == (2, 2495)
    assert (obs["policy"][:, -768:] == 0).all() and (obs["critic"][:, 951 - 768:951] == 0).all()
    assert env.limits.object_pos == pytest.approx(0.02 / 0.343)
    hold = env.ctrl_to_action(env.refs.frame(env.ref_idx, env.t + 1)["joint_pos"])
    _, rew, done, extras = env.step(hold)
    log = extras["log"]
    assert "reward/contact_force" in log and "reward/fingertip_weighted" in log
    assert not any(k.startswith("reward/tactile") for k in log)
    assert log["reward/fingertip_weighted"] > 3.0 and log["reward/object_pos"] > 0.9  # holding the reference
    assert torch.isfinite(rew).all() and not done.any()
    assert torch.isinf(env.limits.object_pos).all()  # first 8 steps of an episode: no failure check
    env.episode_length_buf[:] = 8
    limits = env._limits_for_step()
    assert (limits.object_pos < 0.02 / 0.343).all()  # tightened after training frames
    env.common_step_counter = 10**7
    limits = env._limits_for_step()
    assert torch.allclose(limits.object_pos, torch.tensor(0.02)) and limits.fingertip.shape == (2, 5)
    # evaluation: the shared (paper) limits, no schedule
    ev = _env(pen, mode="eval")
    ev.step(hold)
    assert ev.limits == TerminationLimits()


def test_failures_are_checked_only_after_8_running_steps(pen):
    env = _env(pen, num_envs=3)
    env.episode_length_buf[:] = torch.tensor([0, 7, 8])  # before the step: 1st, 8th and 9th step of an episode
    limits = env._limits_for_step()
    assert torch.isinf(limits.object_pos[:2]).all() and torch.isfinite(limits.object_pos[2])
    assert torch.isinf(limits.fingertip[:2]).all() and torch.isfinite(limits.fingertip[2]).all()
    assert torch.isinf(limits.object_rot_deg[:2]).all() and torch.isfinite(limits.object_rot_deg[2])
