"""rsl_rl's VecEnv contract end to end: 3 PPO iterations of OnPolicyRunner on the tracking env."""

import copy
import dataclasses

import torch


def test_three_ppo_iterations(make_env, hold_refs, tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    env = make_env(hold_refs(m=2, length=40), num_envs=8)
    train_cfg = {
        "num_steps_per_env": 8, "save_interval": 50, "logger": "tensorboard",
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": {"class_name": "MLPModel", "hidden_dims": [32], "obs_normalization": True,
                  "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.1}},
        "critic": {"class_name": "MLPModel", "hidden_dims": [32], "obs_normalization": True},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": 1, "num_mini_batches": 2, "learning_rate": 1e-3,
                      "schedule": "adaptive", "desired_kl": 0.01, "entropy_coef": 0.0, "gamma": 0.99, "lam": 0.95},
    }
    runner = OnPolicyRunner(env, copy.deepcopy(train_cfg), log_dir=str(tmp_path), device="cpu")
    steps_before = env.common_step_counter
    runner.learn(num_learning_iterations=3)
    assert env.common_step_counter - steps_before == 3 * 8
    assert runner.current_learning_iteration == 2
    assert any(tmp_path.glob("model_*.pt"))
    policy = runner.get_inference_policy()
    actions = policy(env.get_observations())
    assert actions.shape == (8, 27) and torch.isfinite(actions).all()


def test_the_ppo_issue_models_consume_the_env_groups(make_env, hold_refs, tmp_path):
    """E2's TCN actor + tactile critic config (`rl.config.rsl_rl_cfg`) trains on this env's groups."""
    import dataclasses

    import pytest

    config = pytest.importorskip("dextag.rl.config")
    from rsl_rl.runners import OnPolicyRunner

    for variant in ("full", "no_tactile"):
        cfg = config.TrainConfig(env=dataclasses.replace(config.train_env_config(), variant=variant), num_envs=4,
                                 steps_per_env=4, budget="smoke")
        cfg.model = dataclasses.replace(cfg.model, actor_hidden=(32,), critic_hidden=(32,), tactile_hidden=16,
                                        tactile_latent=8, tcn_channels=8, tcn_latent=8)
        env = make_env(hold_refs(m=1, length=30), num_envs=4, variant=variant)
        runner = OnPolicyRunner(env, copy.deepcopy(config.rsl_rl_cfg(cfg)), log_dir=str(tmp_path / variant),
                                device="cpu")
        runner.learn(num_learning_iterations=1)
        actions = runner.get_inference_policy()(env.get_observations())
        assert actions.shape == (4, 27)
