"""The config tree: one source of truth for a run, every field a `dextag train` flag, saved and reloaded whole."""

from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path

import pytest

from dextag.errors import DextagError
from dextag.rl.cli_train import main as train_main
from dextag.rl.config import TrainConfig, load_config, rsl_rl_cfg
from dextag.rl.tasks import PRESETS, TASKS, make_config
from dextag.rl.train import write_config

RESULTS = Path(__file__).parents[2] / "results"


def _flags(cls, prefix: str = "") -> list[str]:
    """`--a.b-c` for every leaf field of a config dataclass, except the runtime fields tyro suppresses."""
    out = []
    hints = typing.get_type_hints(cls, include_extras=True)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if "Suppress" in repr(hint):
            continue
        name = prefix + f.name.replace("_", "-")
        out += _flags(hint, name + ".") if dataclasses.is_dataclass(hint) else [f"--{name}"]
    return out


def test_every_field_of_the_tree_is_a_train_flag(capsys):
    with pytest.raises(SystemExit) as exit_:
        train_main(["--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    flags = _flags(TrainConfig)
    assert len(flags) > 70
    missing = [f for f in flags if f not in text]
    assert not missing
    for flag in ("--env.rewards.tactile-prox", "--env.terminations.table-force-schedule", "--ppo.num-learning-epochs",
                 "--model.init-std", "--preset", "--baseline"):
        assert flag in text
    assert "--env.num-envs" not in text and "--env.seed" not in text  # set by the factory from the run's fields


def test_save_load_is_the_same_tree(tmp_path):
    for task in TASKS:
        for preset in PRESETS:
            cfg = make_config(task, preset)
            write_config(tmp_path, cfg, rsl_rl_cfg(cfg))
            assert load_config(tmp_path / "config.json") == cfg
    cfg = make_config("cup", baseline="maniptrans")
    write_config(tmp_path, cfg, rsl_rl_cfg(cfg))
    assert load_config(tmp_path / "config.json") == cfg


def test_a_first_format_run_config_loads_into_the_tree():
    path = RESULTS / "cpu_pen-pickup_exploration" / "clean_c09_noaug_s1" / "config.json"
    old = json.loads(path.read_text())["train"]
    cfg = load_config(path)
    assert (cfg.task, cfg.env.object, cfg.env.phases) == ("pen-pickup", "pen", ("approach", "pickup"))
    assert cfg.env.action_mode == old["action_mode"] == "residual" and cfg.env.reward_scale == old["reward_scale"]
    assert not cfg.env.augment.enabled and cfg.model.noise_correlation == 0.9 and cfg.model.actor_hidden == (128, 128)
    assert cfg.seed == 1 and cfg.ppo.num_learning_epochs == 5


def test_bad_configs_are_one_line_errors(tmp_path):
    path = tmp_path / "config.json"
    for payload, match in (({"format": "dextag-train/9", "train": {}}, "format: expected"),
                           ({"format": "dextag-train/2", "train": {"env": {"rewardz": {}}}}, "env.rewardz: unknown"),
                           ({"format": "dextag-train/2", "train": {"env": 3}}, "expected an object"),
                           ({"nothing": 1}, "expected a run config")):
        path.write_text(json.dumps(payload))
        with pytest.raises(DextagError, match=match):
            load_config(path)


def test_adding_a_knob_is_one_field():
    """A weight of `RewardWeights` is a flag and reaches every task and preset that does not set it."""
    assert "--env.rewards.tactile-prox" in _flags(TrainConfig)
    from dextag.envs.rewards import RewardWeights

    assert {make_config(t, p).env.rewards.wrist_pos for t in TASKS for p in PRESETS} == {RewardWeights.wrist_pos}


def test_every_committed_run_config_loads():
    """The run configs under results/ (teacher and student, older formats included) load into today's trees."""
    from dextag.rl.distill_config import load_distill_config

    train = sorted(RESULTS.rglob("config.json"))
    assert len(train) > 10
    for path in train:
        load_config(path)
    for path in RESULTS.rglob("distill_config.json"):
        load_distill_config(path.parent)
