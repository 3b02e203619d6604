"""`dextag bench sim` runs end to end on a few worlds and prints the contract's JSON keys."""

from __future__ import annotations

import json

import pytest

from dextag.errors import DextagError
from dextag.sim import bench


def test_bench_sim_json_keys(capsys):
    assert bench.main(["--envs", "4", "--steps", "2", "--rounds", "1", "--warmup", "1", "--no-record"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("backend", "envs", "substeps", "physics_steps_per_s", "tactile_steps_per_s", "full_steps_per_s",
                "full_over_physics"):
        assert key in out
    assert out["backend"] == "cpu" and out["envs"] == 4 and out["substeps"] == 4
    assert out["physics_steps_per_s"] > 0 and out["full_over_physics"] > 0
    assert out["full_over_physics"] == pytest.approx(out["full_steps_per_s"] / out["physics_steps_per_s"], rel=0.01)


def test_bench_sim_bad_arguments():
    with pytest.raises(DextagError, match="--backend"):
        bench.main(["--backend", "tpu"])
    with pytest.raises(DextagError, match="--envs"):
        bench.main(["--envs", "a,b"])
    with pytest.raises(DextagError, match="--pose"):
        bench.main(["--pose", "fly"])


def test_bench_sim_press_pose_has_contact(capsys):
    assert bench.main(["--envs", "4", "--pose", "press", "--steps", "2", "--rounds", "1", "--warmup", "1",
                       "--no-record"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["pose"] == "press" and out["worlds_touching"] > 0.5 and out["points_touching_per_world"] >= 3
