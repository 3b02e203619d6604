"""The teacher's stored split inputs (`split_inputs`, `rl.train.TeacherRunner`) are an exact-math optimisation:
the same losses, gradients and normaliser statistics as the env's raw obs groups, bit for bit."""

from __future__ import annotations

import copy
import dataclasses

import torch
from rl_toy_env import ToyConfig, ToyTrackingEnv
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict

from dextag.rl.config import TrainConfig, rsl_rl_cfg, train_env_config
from dextag.rl.models import SPLIT_ACTOR, SPLIT_CRITIC, _column_ranges, _split_columns
from dextag.rl.train import TeacherRunner


def _cfg(**kw) -> TrainConfig:
    return TrainConfig(env=dataclasses.replace(train_env_config(), variant="full"), num_envs=8, steps_per_env=8,
                       env_factory="rl_toy_env:make_env", **kw)


def _obs(env) -> TensorDict:
    """The toy env's obs with busy tactile maps (sparse positive forces, some negative noise for the clamp)."""
    obs = env.get_observations().clone()
    g = torch.Generator().manual_seed(1)
    for group, slices in (("policy", [(183, 951)]), ("critic", [(183, 951), (1847, 2615)])):
        for start, stop in slices:
            shape = (obs.batch_size[0], stop - start)
            obs[group][:, start:stop] = torch.rand(shape, generator=g) * 5 * (torch.rand(shape, generator=g) < 0.3) - 0.01
        obs[group] += 0.0  # keep the groups contiguous
    for group in ("policy", "future", "critic"):  # non-tactile columns too, so the normalisers have work
        mask = torch.ones_like(obs[group], dtype=torch.bool)
        if group != "future":
            mask[:, 183:951] = False
            if group == "critic":
                mask[:, 1847:2615] = False
        obs[group] = torch.where(mask, torch.randn(obs[group].shape, generator=g), obs[group])
    return obs


def test_split_columns_equal_the_index_gather():
    slices = [[183, 951], [1847, 2615]]
    keep, tactile = _column_ranges(3263, slices)
    assert keep == [(0, 183), (951, 1847), (2615, 3263)] and tactile == [(183, 951), (1847, 2615)]
    mask = torch.zeros(3263, dtype=torch.bool)
    for start, stop in slices:
        mask[start:stop] = True
    x = torch.randn(5, 7, 3263)
    rest, t = _split_columns(x, keep, tactile)
    assert torch.equal(rest, x.index_select(-1, (~mask).nonzero().squeeze(-1)))
    assert torch.equal(t, torch.log1p(x.index_select(-1, mask.nonzero().squeeze(-1)).clamp_min(0.0)))
    assert _column_ranges(10, None) == ([(0, 10)], [])
    # a one-range split is a view: the normaliser statistics from it equal those from the gathered copy
    from rsl_rl.modules import EmpiricalNormalization

    flat = torch.randn(300, 951) * 2 + 1
    view, copied = EmpiricalNormalization(183), EmpiricalNormalization(183)
    view.update(_split_columns(flat, *_column_ranges(951, [[183, 951]]))[0])
    copied.update(flat.index_select(-1, torch.arange(183)))
    assert torch.equal(view._mean, copied._mean) and torch.equal(view._var, copied._var)


def test_split_inputs_give_the_same_losses_gradients_and_normalisers():
    torch.manual_seed(0)
    env = ToyTrackingEnv(ToyConfig(num_envs=64, variant="full"))
    runner = OnPolicyRunner(env, copy.deepcopy(rsl_rl_cfg(_cfg())), log_dir=None)
    obs = _obs(env)
    models = torch.nn.ModuleList([runner.alg.actor, runner.alg.critic]).train()
    for m in models:
        m.update_normalization(obs)  # non-trivial mean / std
    split = TensorDict({**models[0].split_inputs(obs), **models[1].split_inputs(obs)}, batch_size=obs.batch_size)
    assert set(split.keys()) == set(SPLIT_ACTOR + SPLIT_CRITIC)
    idx = torch.randperm(64)[:16]  # a PPO minibatch: rows of the stored form vs rows of the raw groups
    actions = torch.randn(16, 27)

    def loss_and_grads(inputs):
        models.zero_grad()
        actor, critic = models
        actor(inputs, stochastic_output=True)
        loss = -actor.get_output_log_prob(actions).mean() - actor.output_entropy.mean() + critic(inputs).square().mean()
        loss.backward()
        return loss.detach(), [p.grad.clone() for p in models.parameters() if p.grad is not None]

    loss_raw, grads_raw = loss_and_grads(obs[idx])
    loss_split, grads_split = loss_and_grads(split[idx])
    assert torch.equal(loss_raw, loss_split)
    assert len(grads_raw) == len(grads_split) > 10
    assert all(torch.equal(a, b) for a, b in zip(grads_raw, grads_split))
    before = {k: v.clone() for k, v in models.state_dict().items()}
    stats = []
    for inputs in (obs, split):
        models.load_state_dict(before)
        for m in models:
            m.update_normalization(inputs)
        stats.append({k: v.clone() for k, v in models.state_dict().items()})
    assert int(stats[0]["0.encoder.obs_normalizer.count"]) == 2 * int(before["0.encoder.obs_normalizer.count"]) == 128
    assert all(torch.equal(stats[0][k], stats[1][k]) for k in before)


class _StudentToyEnv(ToyTrackingEnv):
    """The toy env plus an obs group only the student reads."""

    def get_observations(self) -> TensorDict:
        obs = super().get_observations()
        obs["student"] = torch.ones(self.num_envs, 736)
        return obs


def test_teacher_runner_stores_the_split_inputs_only(tmp_path):
    cfg = _cfg(save_every_s=1e9)
    torch.manual_seed(0)
    env = _StudentToyEnv(ToyConfig(num_envs=8, variant="full"))
    runner = TeacherRunner(env, rsl_rl_cfg(cfg), tmp_path, cfg)
    assert set(runner.alg.storage.observations.keys()) == set(SPLIT_ACTOR + SPLIT_CRITIC)  # no raw, no student
    runner.learn(2, progress=False)
    assert runner.iterations_done == 2
    assert torch.isfinite(runner.alg.critic.obs_normalizer.mean).all()
    assert int(runner.alg.actor.encoder.obs_normalizer.count) == 2 * 8 * 8
