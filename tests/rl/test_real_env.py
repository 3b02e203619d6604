"""The default env factory on the real pen scene with a reference file recorded from the simulator."""

from __future__ import annotations

import dataclasses
import json

import pytest
from real_refs import write_recorded_refs

from dextag.rl.env_factory import make_env
from dextag.rl.tasks import make_config

LENGTH = 30


@pytest.fixture(scope="module")
def refs_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("refs") / "rec.h5"
    write_recorded_refs(path, n_refs=2, length=LENGTH)
    return path


def test_pickup_cut_by_hand():
    """The pickup cut keeps each reference's frames before its first phase after approach + pickup."""
    import dataclasses

    import torch

    from dextag.envs.reference import ReferenceSet
    from dextag.errors import DextagError

    phase = torch.tensor([[1, 1, 2, 2, 2, 3, 3, 4, 5, 5], [1] * 10, [1, 2, 2, 4, 4, 4, 0, 0, 0, 0]])
    refs = ReferenceSet(ids=["a", "b", "c"], object="pen", lengths=torch.tensor([10, 10, 6]),
                        **{name: torch.zeros(3, 10, 1) for name in ReferenceSet.POSE_FIELDS},
                        tactile=torch.zeros(3, 10, 768), has_tactile=torch.zeros(3, dtype=torch.bool), phase=phase)
    assert refs.leading_phases(("approach", "pickup")).tolist() == [5, 10, 3]  # "b" never leaves the approach
    unlabelled = dataclasses.replace(refs, phase=torch.zeros_like(phase))
    with pytest.raises(DextagError, match="expected phase labels"):
        unlabelled.leading_phases(("approach", "pickup"))


def test_pickup_task_cuts_references(refs_file):
    cfg = dataclasses.replace(make_config("pen-pickup"), refs=str(refs_file))
    env = make_env(cfg, "eval", None)
    # approach + pickup = the first half of each recorded reference
    assert env.refs.lengths.tolist() == [LENGTH // 2] * 2
    assert env.num_envs == 2 and env.cfg.mode == "eval"
    full = make_env(dataclasses.replace(make_config("pen"), refs=str(refs_file)), "eval", ["rec1"])
    assert full.refs.lengths.tolist() == [LENGTH] and full.refs.ids == ["rec1"]


@pytest.mark.slow
def test_train_and_eval_on_the_real_env(refs_file, tmp_path):
    from dextag.eval.cli_eval import main as eval_main
    from dextag.rl.cli_train import main as train_main

    run = tmp_path / "run"
    assert train_main(["--refs", str(refs_file), "--task", "pen-pickup", "--budget", "smoke", "--num-envs", "4",
                       "--quiet", "--out", str(run)]) == 0
    assert eval_main([str(run), "--split", "all", "--video", "1"]) == 0
    out = json.loads((run / "eval" / "all.json").read_text())
    assert out["references"] == 2 and out["replay_floor"]["summary"]["completion"]["mean"] == 1.0
    assert (run / "eval" / "videos" / "rec0.mp4").stat().st_size > 0
