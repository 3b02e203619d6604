"""`dextag bench env` runs and its last output line is the JSON result with the required keys."""

import json

from dextag.envs import bench


def test_bench_env_small(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("DEXTAG_BENCHMARKS", str(tmp_path / "B.md"))
    assert bench.main(["--envs", "4", "--steps", "2", "--warmup", "1", "--no-record"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    out = json.loads(last)
    for key in ("envs", "env_steps_per_s", "physics_steps_per_s", "env_over_physics"):
        assert key in out
    assert out["envs"] == 4 and out["env_steps_per_s"] > 0
    assert not (tmp_path / "B.md").exists()
