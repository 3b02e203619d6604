"""`merge_summary`: an ablation run for some variants or seeds adds to the per-task pickups table."""

import json

from dextag.eval.report import merge_summary


def test_merge_keeps_other_tasks_seeds_and_variants(tmp_path):
    path = tmp_path / "summary.json"
    merge_summary(path, "pen-pickup", {"n_refs": 12, "floor_pickups": 0, "seeds": {"0": {"full": 3, "no_tactile": 2}}})
    merge_summary(path, "hammer-pickup", {"n_refs": 12, "floor_pickups": 1, "seeds": {"0": {"full": 0}}})
    # a later run of `full` with seeds 0 and 1: seed 0's no_tactile stays, full is updated
    merge_summary(path, "pen-pickup", {"n_refs": 12, "floor_pickups": 0, "seeds": {"0": {"full": 4}, "1": {"full": 1}}})
    data = json.loads(path.read_text())
    assert data["pen-pickup"] == {"n_refs": 12, "floor_pickups": 0,
                                  "seeds": {"0": {"full": 4, "no_tactile": 2}, "1": {"full": 1}}}
    assert data["hammer-pickup"]["seeds"] == {"0": {"full": 0}}
