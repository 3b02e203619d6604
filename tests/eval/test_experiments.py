"""`dextag experiment ablation|splits` on the toy env: jobs, resumability, report tables, CSV, plots."""

from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path

import pytest

from dextag.errors import DextagError
from dextag.eval import experiments
from dextag.eval import cli as experiment_cli
from dextag.eval.cli import main as experiment_main

TOY = Path(__file__).parents[1] / "rl"
COMMON = ["--refs", "unused.h5", "--env-factory", "rl_toy_env:make_env", "--num-envs", "8", 
          "--budget", str(8 * 24 * 2)]


@pytest.fixture(autouse=True)
def toy_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(TOY))


def test_ablation_report_and_resume(tmp_path, capsys):
    out = tmp_path / "abl"
    argv = ["ablation", *COMMON, "--seeds", "2", "--variants", "full", "no_tactile", "--out", str(out)]
    assert experiment_main(argv) == 0
    report = (out / "report.md").read_text()
    assert "| Ours (full) |" in report and "| w/o tactile |" in report and "open-loop replay (floor)" in report
    assert "Ordering by completion" in report
    assert "| Method | Pickups | Comp. (%) |" in report
    assert "| open-loop replay (floor) | 0 |" in report  # toy paths have no pickup phase: none counted
    with open(out / "ablation.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted((r["variant"], r["seed"]) for r in rows) == [("full", "0"), ("full", "1"), ("no_tactile", "0"),
                                                               ("no_tactile", "1")]
    assert (out / "ablation_completion.png").stat().st_size > 0
    assert (out / "ablation_learning_curves.png").stat().st_size > 0
    # resumable: finished jobs are read back, not retrained
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "jobs").iterdir()}
    assert experiment_main(argv) == 0
    assert {p.name: p.stat().st_mtime_ns for p in (out / "jobs").iterdir()} == stamps
    # the per-reference table: one row per reference, a column per variant (seeds that lifted it / completion)
    assert "| reference | replay | Ours (full) | w/o tactile |" in report
    n_refs = len(json.loads((out / "jobs" / "full__s0.json").read_text())["eval"]["all"]["per_reference"])
    assert sum(line.startswith("| ") and "/2 /" in line for line in report.splitlines()) == n_refs


def test_ablation_summary_merges_and_report_only_trains_nothing(tmp_path):
    out, summary = tmp_path / "abl", tmp_path / "summary.json"
    summary.write_text(json.dumps({"hammer-pickup": {"n_refs": 12}}))
    argv = ["ablation", *COMMON, "--task", "pen-pickup", "--seeds", "1", "--variants", "full", "--out", str(out),
            "--summary", str(summary)]
    assert experiment_main(argv) == 0
    data = json.loads(summary.read_text())
    job = json.loads((out / "jobs" / "full__s0.json").read_text())["eval"]["all"]
    assert data["hammer-pickup"] == {"n_refs": 12}  # the other task's entry is kept
    assert data["pen-pickup"] == {"n_refs": len(job["per_reference"]), "floor_pickups": job["floor_pickups"],
                                  "seeds": {"0": {"full": job["pickups"]}}}
    assert isinstance(data["pen-pickup"]["seeds"]["0"]["full"], int)
    # --report-only with a missing seed: reports the finished run, trains nothing
    assert experiment_main([*argv[:-2], "--seeds", "3", "--report-only"]) == 0
    assert sorted(p.name for p in (out / "jobs").iterdir()) == ["full__s0.json"]
    assert not (out / "runs" / "full__s1").exists()
    with pytest.raises(DextagError, match="--report-only"):
        experiment_main([*argv[:-2], "--out", str(tmp_path / "empty"), "--report-only"])


def test_splits_report(tmp_path, monkeypatch):
    ids = [f"d{i}" for i in range(10)]
    monkeypatch.setattr(experiment_cli, "reference_ids", lambda refs: ids)
    out = tmp_path / "spl"
    assert experiment_main(["splits", *COMMON, "--ratios", "1:9,9:1", "--splits", "1", "--out", str(out)]) == 0
    split = json.loads((out / "splits" / "r1-9__k0.json").read_text())
    assert len(split["train"]) == 1 and len(split["eval"]) == 9 and not set(split["train"]) & set(split["eval"])
    report = (out / "report.md").read_text()
    assert "| 1:9 |" in report and "| 9:1 |" in report
    with open(out / "splits.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["ratio"], r["n_train"], r["n_eval"]) for r in rows] == [("1:9", "1", "9"), ("9:1", "9", "1")]


def test_split_references_and_errors():
    ids = [f"d{i}" for i in range(10)]
    s = experiments.split_references(ids, (5, 5), seed=3)
    assert len(s["train"]) == 5 and sorted(s["train"] + s["eval"]) == sorted(ids)
    assert s == experiments.split_references(ids, (5, 5), seed=3)  # deterministic per seed
    assert len(experiments.split_references(ids[:2], (9, 1), seed=0)["eval"]) == 1  # both sides non-empty
    with pytest.raises(DextagError, match="--ratios"):
        experiments.parse_ratios("1-9")
    with pytest.raises(DextagError, match="experiment"):
        experiment_main(["nope"])
    with pytest.raises(DextagError, match="--variants"):
        experiment_main(["ablation", *COMMON, "--variants", "bogus", "--out", os.devnull])


def test_ray_dispatch_needs_ray(monkeypatch):
    from dextag.eval.jobs import run_jobs

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError, installed or not
    with pytest.raises(DextagError, match="--ray"):
        run_jobs([], ray_address="auto")


@pytest.mark.slow
def test_ablation_through_a_real_ray_cluster_matches_the_local_pool(tmp_path, monkeypatch):
    """`--ray local` starts a one-machine Ray cluster; its results equal the in-process runner's bit for bit."""
    ray = pytest.importorskip("ray")
    # Ray's workers are new processes: they see the toy env through PYTHONPATH, not through sys.path
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TOY), os.environ.get("PYTHONPATH", "")]))
    tables = {}
    for name, extra in (("local", []), ("ray", ["--ray", "local"])):
        out = tmp_path / name
        argv = ["ablation", *COMMON, "--seeds", "1", "--variants", "full", "no_tactile", "--out", str(out), *extra]
        try:
            assert experiment_main(argv) == 0
        finally:
            ray.shutdown()
        with open(out / "ablation.csv", newline="") as f:
            tables[name] = [{k: v for k, v in r.items() if k not in ("train_s", "run")} for r in csv.DictReader(f)]
    assert tables["ray"] == tables["local"] and len(tables["ray"]) == 2


def test_splits_student_table_distils_each_split_once(tmp_path, monkeypatch):
    import dextag.eval.student as distill
    from dextag.rl.distill_config import DISTILL_BUDGETS

    ids = [f"d{i}" for i in range(10)]
    monkeypatch.setattr(experiment_cli, "reference_ids", lambda refs: ids)
    calls = []

    def fake_distill_split(teacher_run, split, out, cfg, progress=False):
        calls.append((Path(teacher_run).name, Path(split).name, cfg.iterations, cfg.num_envs))
        result = {"train": {"student": 0.5, "teacher": 0.75}, "eval": {"student": 0.25, "teacher": 0.5}}
        out.mkdir(parents=True, exist_ok=True)
        (out / "split_result.json").write_text(json.dumps(result))
        return result

    monkeypatch.setattr(experiment_cli, "distill_split", fake_distill_split)
    out = tmp_path / "ctl"
    argv = ["splits", *COMMON, "--ratios", "1:9", "--splits", "1", "--out", str(out), "--student",
            "--distill-iterations", "2", "--distill-budget", "smoke"]
    assert experiment_main(argv) == 0
    assert calls == [("r1-9__k0", "r1-9__k0.json", 2, DISTILL_BUDGETS["smoke"][1])]  # preset + iterations
    assert "| 1:9 | 0 | 50.0 / 25.0 | 75.0 / 50.0 |" in (out / "report.md").read_text()
    assert experiment_main(argv) == 0  # resumed: the finished split is read back, not distilled again
    assert len(calls) == 1


def test_order_text_joins_ties():
    from dextag.eval.report import order_text

    rows = [{"variant": "full", "pickups": 5}, {"variant": "full", "pickups": 7}, {"variant": "no_tactile", "pickups": 0},
            {"variant": "geom_gated", "pickups": 0}, {"variant": "prox_only", "pickups": 6}]
    assert order_text(rows, ("full", "prox_only", "geom_gated", "no_tactile"), "pickups") == \
        "full = prox_only > geom_gated = no_tactile"
