"""The default env factory on the real pen scene with a reference file recorded from the simulator."""

from __future__ import annotations

import json

import pytest
from real_refs import write_recorded_refs

from dextag.rl.config import TrainConfig, model_preset
from dextag.rl.env_factory import make_env, pickup_end_time

LENGTH = 30


@pytest.fixture(scope="module")
def refs_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("refs") / "rec.h5"
    write_recorded_refs(path, n_refs=2, length=LENGTH)
    return path


def test_pickup_end_time_by_hand():
    import numpy as np

    t = np.arange(10) * 0.02
    phase = np.array([1, 1, 2, 2, 2, 3, 3, 4, 5, 5], dtype=np.int8)
    assert pickup_end_time(t, phase, "x") == pytest.approx(0.08)  # last pickup frame: index 4
    assert pickup_end_time(t, np.array([1] * 10, dtype=np.int8), "x") == pytest.approx(0.18)  # never leaves


def test_pickup_task_cuts_references(refs_file):
    cfg = TrainConfig(refs=str(refs_file), task="pen-pickup", model=model_preset("small"))
    env = make_env(cfg, "eval", None)
    # approach + pickup = the first half of each recorded reference
    assert env.refs.lengths.tolist() == [LENGTH // 2] * 2
    assert env.num_envs == 2 and env.cfg.mode == "eval"
    full = make_env(TrainConfig(refs=str(refs_file), task="pen"), "eval", ["rec1"])
    assert full.refs.lengths.tolist() == [LENGTH] and full.refs.ids == ["rec1"]


@pytest.mark.slow
def test_train_and_eval_on_the_real_env(refs_file, tmp_path):
    from dextag.rl.cli_eval import main as eval_main
    from dextag.rl.cli_train import main as train_main

    run = tmp_path / "run"
    assert train_main(["--refs", str(refs_file), "--task", "pen-pickup", "--budget", "smoke", "--num-envs", "4",
                       "--action-mode", "residual", "--quiet", "--out", str(run)]) == 0
    assert eval_main([str(run), "--split", "all", "--video", "1"]) == 0
    out = json.loads((run / "eval" / "all.json").read_text())
    assert out["references"] == 2 and out["replay_floor"]["summary"]["completion"]["mean"] == 1.0
    assert (run / "eval" / "videos" / "rec0.mp4").stat().st_size > 0
