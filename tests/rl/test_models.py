"""The TCN actor and tactile critic inside rsl_rl: shapes, normalisation, parameter count, JIT/ONNX export."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch
from rl_toy_env import ToyConfig, ToyTrackingEnv
from rsl_rl.runners import OnPolicyRunner

from dextag.constants import PAPER_PARAM_COUNT
from dextag.envs.obs import obs_spec
from dextag.rl.config import TrainConfig, rsl_rl_cfg, term_slices, train_env_config
from dextag.rl.models import TCN, TactileMLPCritic, TactileTCNActor, parameter_count


def _runner(tmp_path=None, variant="full"):
    torch.manual_seed(0)
    env = ToyTrackingEnv(ToyConfig(num_envs=8, variant=variant))
    cfg = rsl_rl_cfg(TrainConfig(env=dataclasses.replace(train_env_config(), variant=variant), num_envs=8,
                                 steps_per_env=8))
    return env, OnPolicyRunner(env, copy.deepcopy(cfg), log_dir=str(tmp_path) if tmp_path else None)


def test_term_slices_find_tactile_columns():
    spec = obs_spec("full")
    assert term_slices(spec, "policy", ("t_sim",)) == [[951 - 768, 951]]
    critic = term_slices(spec, "critic", ("t_sim", "t_ref"))
    assert critic == [[183, 951], [951 + 896, 951 + 896 + 768]]
    assert term_slices(obs_spec("no_tactile"), "critic", ("t_ref",)) == []


def test_tcn_shape_and_time_order_matters():
    tcn = TCN(in_dim=5, frames=16, channels=8, latent_dim=12)
    x = torch.randn(3, 16, 5)
    y = tcn(x)
    assert y.shape == (3, 12)
    assert not torch.allclose(tcn(x.flip(1)), y)  # position in the window is kept


def test_actor_and_critic_in_ppo_runner():
    env, runner = _runner()
    actor, critic = runner.alg.actor, runner.alg.critic
    assert isinstance(actor, TactileTCNActor) and isinstance(critic, TactileMLPCritic)
    obs = env.get_observations()
    assert actor(obs).shape == (8, 27)
    assert actor(obs).abs().max() < 0.05  # near-zero initial mean action (residual mode = replay)
    assert critic(obs).shape == (8, 1)
    runner.learn(num_learning_iterations=2)
    n_actor = parameter_count(actor)
    # default sizes are chosen to land near the paper's 1.9 M retargeter
    assert 0.8 * PAPER_PARAM_COUNT < n_actor < 1.2 * PAPER_PARAM_COUNT, n_actor


def test_tactile_columns_bypass_the_empirical_normaliser():
    env, runner = _runner()
    actor = runner.alg.actor
    obs = env.get_observations()
    actor.train()
    actor.update_normalization(obs)
    # the normaliser covers every flat column except the 768 t_sim columns
    assert actor.encoder.obs_normalizer.mean.shape == (951 - 768,)
    assert actor.encoder.future_normalizer.mean.shape == (56,)
    critic = runner.alg.critic
    assert critic.obs_normalizer.mean.shape == (3263 - 2 * 768,)
    # a huge contact force stays bounded (log1p) instead of being divided by a ~0 std
    big = obs.clone()
    big["policy"][:, -768:] = 1e3
    assert torch.isfinite(actor(big)).all()
    latent = actor.get_latent(big)
    assert latent.abs().max() < 1e3


def test_geom_gated_critic_has_no_t_ref():
    env, runner = _runner(variant="geom_gated")
    assert runner.alg.critic.obs_normalizer.mean.shape == (2495 - 768,)


def test_jit_and_onnx_export_match_torch(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    env, runner = _runner(tmp_path / "run")
    runner.learn(num_learning_iterations=1)
    policy = runner.get_inference_policy()
    obs = env.get_observations()
    with torch.no_grad():
        expected = policy(obs)
    runner.export_policy_to_jit(str(tmp_path), "policy.pt")
    jit = torch.jit.load(str(tmp_path / "policy.pt"))
    with torch.no_grad():
        got = jit(obs["policy"], obs["future"])
    torch.testing.assert_close(got, expected, atol=1e-5, rtol=1e-5)

    runner.export_policy_to_onnx(str(tmp_path), "policy.onnx")
    sess = ort.InferenceSession(str(tmp_path / "policy.onnx"))
    assert [i.name for i in sess.get_inputs()] == ["obs", "future"]
    out = sess.run(None, {"obs": obs["policy"][:1].numpy(), "future": obs["future"][:1].numpy()})[0]
    np.testing.assert_allclose(out, expected[:1].numpy(), atol=1e-5)


def test_correlated_noise_is_ar1_in_rollouts_and_white_in_updates():
    from dextag.rl.models import CorrelatedGaussianDistribution

    torch.manual_seed(0)
    dist = CorrelatedGaussianDistribution(3, init_std=0.5, correlation=0.9)
    mean = torch.full((4000, 3), 2.0)
    samples = []
    with torch.inference_mode():  # rollouts: one row per env, the noise state carries over
        for _ in range(50):
            dist.update(mean)
            samples.append(dist.sample())
    eps = (torch.stack(samples) - 2.0) / 0.5  # (T, N, 3)
    lag1 = (eps[1:] * eps[:-1]).mean() / eps.var()
    assert abs(float(lag1) - 0.9) < 0.02  # AR(1) with c = 0.9
    assert abs(float(eps.std()) - 1.0) < 0.02  # the marginal stays N(mean, std^2)
    dist.update(mean)
    a, b = dist.sample().detach(), dist.sample().detach()  # outside inference mode (PPO's update): white noise
    assert abs(float(((a - 2) * (b - 2)).mean()) / 0.25) < 0.05
    with pytest.raises(ValueError):
        CorrelatedGaussianDistribution(3, correlation=1.0)


def test_correlation_zero_is_rsl_rl_gaussian_in_the_config():
    from dextag.rl.config import TrainConfig, rsl_rl_cfg

    cfg = TrainConfig(refs="x.h5", task="pen-pickup")
    assert rsl_rl_cfg(cfg)["actor"]["distribution_cfg"]["class_name"] == "GaussianDistribution"
    cfg.model.noise_correlation = 0.8
    d = rsl_rl_cfg(cfg)["actor"]["distribution_cfg"]
    assert d["class_name"].endswith("CorrelatedGaussianDistribution") and d["correlation"] == 0.8
