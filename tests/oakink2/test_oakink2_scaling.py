"""Scaling experiment: partition, the paper's aggregates (checked on the paper's own numbers), the table
and a resumable end-to-end pass with a stand-in trainer."""

import dataclasses
import json
import math

import numpy as np
import pytest

from dextag.errors import DextagError
from dextag.eval import scaling as sc
from dextag.rl.config import TrainConfig, config_to_dict
from dextag.rl.tasks import MANIPTRANS_FIELDS, make_config

PAPER_COUNTS = {"cup": 93, "spoon": 98, "stick": 13}


def test_partition_covers_every_id_once_in_groups_of_n():
    ids = [f"d{i}" for i in range(11)]
    groups = sc.partition(ids, 5, seed=0)
    assert [len(g) for g in groups] == [5, 5, 1]
    assert sorted(sum(groups, [])) == sorted(ids)
    assert groups == sc.partition(list(reversed(ids)), 5, seed=0)  # order of the input does not matter
    assert sc.partition(ids, "all", seed=0) == [sum(groups, [])]
    assert sc.partition(ids, 1, seed=3) != sc.partition(ids, 1, seed=4)
    with pytest.raises(DextagError, match="positive integers or 'all'"):
        sc.parse_sizes(["0"])


# The paper's avg row, recomputed from its per-object rows with 93/98/13 trajectories. One cell differs:
# ManipTrans n=all is printed as 30.0, but (93*25.1 + 98*40.4 + 13*3.1) / 204 = 31.0.
@pytest.mark.parametrize("method,expected", [("dextag", (67.5, 68.9, 66.8, 67.2)), ("maniptrans", (58.5, 54.9, 49.7, 31.0))])
def test_trajectory_weighted_average_reproduces_the_papers_avg_row(method, expected):
    table = sc.PAPER_TABLE[method]
    for k, want in enumerate(expected):
        got = sc.weighted_average({o: table[o][k] for o in PAPER_COUNTS}, PAPER_COUNTS)
        assert round(got, 1) == pytest.approx(want, abs=0.051)


def test_relative_change_matches_the_papers_delta_column():
    assert 100 * sc.relative_change(80.7, 70.1) == pytest.approx(-13.1, abs=0.05)  # dextag cup
    assert 100 * sc.relative_change(58.1, 67.1) == pytest.approx(15.5, abs=0.05)  # dextag spoon
    assert 100 * sc.relative_change(17.2, 3.1) == pytest.approx(-82.0, abs=0.05)  # ManipTrans stick
    assert 100 * sc.relative_change(58.5, 30.0) == pytest.approx(-48.7, abs=0.05)  # ManipTrans avg


def _result(method, obj, ids, value, hours=0.5):
    return sc.GroupResult(method, obj, list(ids), {i: value for i in ids}, hours, "run")


def test_table_rows_hand_computed():
    ids = {"cup": ["a", "b", "c", "d"], "stick": ["s1", "s2"]}
    counts = {o: len(v) for o, v in ids.items()}
    groups_of = lambda o, n: sc.partition(ids[o], n, 0)  # noqa: E731
    results = []
    for obj in ids:
        for g in groups_of(obj, 1):
            results.append(_result("maniptrans", obj, g, 0.8))
        results.append(_result("maniptrans", obj, ids[obj], 0.2, hours=1.0))
    rows = sc.build_table(results, ["maniptrans"], list(ids), [1, "all"], counts, groups_of)
    cup, stick, avg = rows
    assert cup["values"] == {"1": pytest.approx(0.8), "all": pytest.approx(0.2)}
    assert cup["delta"] == pytest.approx(-0.75)
    assert avg["values"]["all"] == pytest.approx(0.2) and avg["count"] == 6
    assert avg["hours"] == {"1": pytest.approx(6 * 0.5), "all": pytest.approx(2 * 1.0)}
    text = sc.format_table(rows, [1, "all"])
    assert "| ManipTrans-style | cup | 4 | 80.0 | 20.0 | -75.0% |" in text
    # a missing group leaves the cell empty instead of averaging over a part of the object
    partial = sc.build_table(results[1:], ["maniptrans"], list(ids), [1, "all"], counts, groups_of)
    assert math.isnan(partial[0]["values"]["1"]) and "—" in sc.format_table(partial, [1, "all"])


@pytest.fixture(scope="module")
def refs_file(tmp_path_factory):
    from dextag.data.importers.oakink2 import OakInk2Config, import_oakink2
    from dextag.data.oakink2_fixtures import write_fixture
    from dextag.data.store import write_dataset

    root = tmp_path_factory.mktemp("oak")
    write_fixture(root, per_category={"cup": 3, "stick": 2}, seconds=0.5, seed=5)
    report = import_oakink2(OakInk2Config(root=root, objects="builtin", categories=("cup", "stick")), progress=False)
    for d in report.demos:  # stand-in for `dextag retarget`: any joints make a demo a reference
        d.hand_qpos = np.zeros((d.num_frames, 20))
        d.arm_qpos = np.zeros((d.num_frames, 7))
    path = root / "refs.h5"
    write_dataset(path, report.demos, catalogue=report.catalogue)
    return path


def test_experiment_end_to_end_with_a_stand_in_trainer_resumes_from_saved_groups(refs_file, tmp_path):
    calls = []

    def fake_runner(cfg, method, obj, ids):
        calls.append((method, obj, tuple(ids)))
        value = 0.9 if method == "dextag" else 0.9 / len(ids)  # the baseline falls with n
        result = _result(method, obj, ids, value, hours=0.01 * len(ids))
        path = cfg.out / "groups" / f"{sc.group_key(method, obj, ids)}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result.__dict__))
        return result

    cfg = sc.ScalingConfig(train=TrainConfig(refs=str(refs_file)), objects="cup,stick", n="1,2,all", method="dextag,maniptrans",
                           out=tmp_path / "out", runs=tmp_path / "runs")
    report = sc.run_experiment(cfg, runner=fake_runner)
    # cup: 3 singles, n=2 -> a pair + a single (already trained), all(3); stick: 2 singles, n=2 == all;
    # identical groups are trained once -> (3 + 1 + 1) + (2 + 1) per method
    assert len(calls) == 2 * (5 + 3)
    assert (cfg.out / "scaling.md").read_text().startswith("# Scaling")
    rows = json.loads((cfg.out / "scaling.json").read_text())["rows"]
    avg = {r["method"]: r for r in rows if r["object"] == "avg"}
    assert avg["dextag"]["delta"] == pytest.approx(0.0)
    assert avg["maniptrans"]["values"]["all"] == pytest.approx((3 * 0.3 + 2 * 0.45) / 5)
    assert "Measured dextag: avg 90.0 / 90.0 / 90.0, Δ +0.0% -> flat" in report
    assert "Measured maniptrans" in report and "-> falls" in report
    assert (cfg.out / "scaling.csv").read_text().count("\n") == 1 + 2 * 3
    # run_group resumes from a saved group result without training again
    method, obj, ids = calls[0]
    again = sc.run_group(cfg, method, obj, list(ids))
    assert again.completion == {ids[0]: pytest.approx(0.9)} and not (cfg.runs).exists()


def test_unknown_method_and_missing_references_are_clear_errors(refs_file, tmp_path):
    with pytest.raises(DextagError, match="--method: expected one or more of dextag, maniptrans"):
        sc.run_experiment(sc.ScalingConfig(train=TrainConfig(refs=str(refs_file)), method="hot", out=tmp_path))
    with pytest.raises(DextagError, match="expected retargeted references of spoon"):
        sc.run_experiment(sc.ScalingConfig(train=TrainConfig(refs=str(refs_file)), objects="spoon",
                                           out=tmp_path), runner=lambda *a: None)


def _leaves(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        out.update(_leaves(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
    return out


def test_both_methods_come_from_one_factory_and_differ_only_where_the_baseline_says(tmp_path):
    cfg = sc.ScalingConfig(train=make_config("pen", preset="smoke"))
    ours, theirs = (_leaves(config_to_dict(sc.train_config(cfg, m, "cup", tmp_path / "split.json")))
                    for m in ("dextag", "maniptrans"))
    differ = {k for k in ours if ours[k] != theirs[k]}
    declared = lambda k: any(k == f or k.startswith(f + ".") for f in MANIPTRANS_FIELDS)  # noqa: E731
    assert differ and all(declared(k) for k in differ), sorted(k for k in differ if not declared(k))
    for key in ("env.reward_scale", "env.terminations.table_force_schedule", "device", "budget", "env_factory",
                "env.action_mode", "model.init_std", "ppo.learning_rate"):  # the learner settings are shared
        assert ours[key] == theirs[key]
    assert ours["env.variant"] == theirs["env.variant"] == "no_tactile"  # OakInk2 has no tactile signal
    assert ours["task"] == "cup" and ours["split"] == str(tmp_path / "split.json") and ours["env.phases"] == ()
    for m in ("dextag", "maniptrans"):
        sc.train_config(cfg, m, "cup", tmp_path / "split.json").check()


def _retargeted_fixture(root):
    from dextag.data.importers.oakink2 import OakInk2Config, import_oakink2
    from dextag.data.oakink2_fixtures import write_fixture
    from dextag.data.store import write_dataset
    from dextag.retarget.reference import retarget_dataset

    write_fixture(root, per_category={"cup": 2}, seconds=0.6, seed=2)
    report = import_oakink2(OakInk2Config(root=root, objects="builtin", categories=("cup",)), progress=False)
    write_dataset(root / "oak.h5", report.demos, catalogue=report.catalogue)
    retarget_dataset(root / "oak.h5", root / "refs.h5", progress=False)
    return root / "refs.h5", [d.demo_id for d in report.demos]


@pytest.mark.parametrize("method", ["maniptrans", pytest.param("dextag", marks=pytest.mark.slow)])
def test_run_group_trains_evaluates_and_resumes_a_real_policy(tmp_path, method):
    """import -> retarget -> rl.train (smoke budget) -> evaluate_run on the group, through the real pieces."""
    refs, ids = _retargeted_fixture(tmp_path / "oak")
    cfg = sc.ScalingConfig(train=dataclasses.replace(make_config("pen", preset="smoke"), refs=str(refs)),
                           objects="cup", out=tmp_path / "out", runs=tmp_path / "runs")
    result = sc.run_group(cfg, method, "cup", ids)
    assert set(result.completion) == set(ids) == set(result.floor)
    assert all(0.0 <= c <= 1.0 for c in [*result.completion.values(), *result.floor.values()])
    assert result.train_hours > 0 and (tmp_path / "out" / "groups").is_dir()
    assert sc.run_group(cfg, method, "cup", ids) == result  # resumed from the saved group, not retrained
