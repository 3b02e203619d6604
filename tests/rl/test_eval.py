"""`dextag eval RUN` on a toy run: deterministic per-reference metrics, JSON + CSV, the replay floor."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from dextag.errors import DextagError
from dextag.eval.cli_eval import main as eval_main
from dextag.rl.cli_train import main as train_main

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    import sys

    sys.path.insert(0, str(HERE))
    run = tmp_path_factory.mktemp("eval") / "run"
    split = run.parent / "split.json"
    split.write_text(json.dumps({"train": ["a", "b", "c"], "eval": ["d", "e"]}))
    assert train_main(["--refs", "unused.h5", "--env-factory", "rl_toy_env:make_env", "--num-envs", "8",
                       "--budget", str(8 * 24 * 2), "--split", str(split), "--quiet",
                       "--out", str(run)]) == 0
    return run


def test_eval_writes_json_and_csv_and_is_deterministic(toy_run):
    assert eval_main([str(toy_run), "--split", "eval"]) == 0
    out = json.loads((toy_run / "eval" / "eval.json").read_text())
    assert out["references"] == 2 and out["split"] == "eval"
    comps = [r["completion"] for r in out["per_reference"]]
    assert all(0.0 <= c <= 1.0 for c in comps)
    assert out["summary"]["completion"]["mean"] == pytest.approx(sum(comps) / 2)
    assert "replay_floor" in out and len(out["replay_floor"]["per_reference"]) == 2
    with open(toy_run / "eval" / "eval.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["ref"] for r in rows] == ["toy_0", "toy_1"]
    assert set(rows[0]) == {"ref", "completion", "pickup", "obj", "hand", "agreement", "contact_f1", "steps", "ended_by", "lift_mm",
                            *(f"tip{i}_contact_mm" for i in range(1, 6))}
    assert all(r["ended_by"] for r in rows)  # a termination reason or "end"
    assert eval_main([str(toy_run), "--split", "eval"]) == 0
    again = json.loads((toy_run / "eval" / "eval.json").read_text())
    assert again["per_reference"] == out["per_reference"]  # deterministic rollouts


def test_eval_train_split_and_bad_split(toy_run):
    assert eval_main([str(toy_run), "--split", "train", "--no-floor"]) == 0
    out = json.loads((toy_run / "eval" / "train.json").read_text())
    assert out["references"] == 3 and "replay_floor" not in out
    with pytest.raises(DextagError, match="--split"):
        eval_main([str(toy_run), "--split", "test"])
