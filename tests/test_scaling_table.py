"""`dextag experiment scaling`'s table as the paper has it: the replay floor per row, the n = 1 sanity gate, the
n keys and the plot, the imitators' hours in the baseline's aggregate, and the residual's link to its imitator."""

import json

import pytest

from dextag.eval import scaling as sc
from dextag.rl.config import TrainConfig
from dextag.rl.tasks import make_config


def _result(method, obj, ids, value, floor, hours=0.5):
    return sc.GroupResult(method, obj, list(ids), {i: value for i in ids}, hours, "run", {i: floor[i] for i in ids})


IDS = {"cup": ["a", "b", "c"], "stick": ["s1"]}
FLOOR = {"a": 0.3, "b": 0.5, "c": 0.4, "s1": 0.1}


def _results():
    groups_of = lambda o, n: sc.partition(IDS[o], n, 0)  # noqa: E731
    out = []
    for method, single, every in (("dextag", 0.9, 0.8), ("maniptrans", 0.6, 0.3)):
        for obj in IDS:
            out += [_result(method, obj, g, single, FLOOR) for g in groups_of(obj, 1)]
            if len(IDS[obj]) > 1:
                out.append(_result(method, obj, IDS[obj], every, FLOOR, hours=1.0))
    return out, groups_of


def test_every_row_carries_its_replay_floor_hand_computed():
    results, groups_of = _results()
    counts = {o: len(v) for o, v in IDS.items()}
    rows = sc.build_table(results, ["dextag", "maniptrans"], list(IDS), [1, "all"], counts, groups_of,
                          extra_hours={"maniptrans": 2.0})
    by = {(r["method"], r["object"]): r for r in rows}
    assert by["dextag", "cup"]["floor"] == pytest.approx(0.4)  # (0.3 + 0.5 + 0.4) / 3
    assert by["maniptrans", "stick"]["floor"] == pytest.approx(0.1)
    assert by["dextag", "avg"]["floor"] == pytest.approx((3 * 0.4 + 1 * 0.1) / 4)
    # stick has one trajectory: n = all is its single group
    assert by["maniptrans", "avg"]["values"]["all"] == pytest.approx((3 * 0.3 + 0.6) / 4)
    # aggregate hours: 4 singles x 0.5 at n = 1; the imitators' 2 h are added to the baseline only
    assert by["dextag", "avg"]["hours"] == {"1": pytest.approx(2.0), "all": pytest.approx(1.0 + 0.5)}
    assert by["maniptrans", "avg"]["hours"] == {"1": pytest.approx(4.0), "all": pytest.approx(3.5)}
    text = sc.format_table(rows, [1, "all"])
    assert "| dextag (ours) | cup | 3 | 90.0 | 80.0 | -11.1% | 40.0 |" in text
    gate = sc.floor_gate(rows, [1, "all"])
    assert "dextag avg 90.0 vs replay floor 32.5 -> beats the floor" in gate
    low = [dict(r, values={"1": 0.2, "all": 0.2}) if r["object"] == "avg" else r for r in rows]
    assert "does NOT beat the floor" in sc.floor_gate(low, [1, "all"])


def test_experiment_writes_n_keys_floors_imitator_hours_and_the_plot(tmp_path, monkeypatch):
    calls = []

    def fake_runner(cfg, method, obj, ids):
        calls.append((method, obj))
        return _result(method, obj, ids, 0.9 if method == "dextag" else 0.5, FLOOR)

    monkeypatch.setattr(sc, "reference_ids", lambda refs, objects, m: {o: IDS[o] for o in objects})
    cfg = sc.ScalingConfig(train=TrainConfig(refs="unused.h5"), objects="cup,stick", n="1,all",
                           method="dextag,maniptrans", out=tmp_path / "out", runs=tmp_path / "runs")
    groups = cfg.out / "groups"
    groups.mkdir(parents=True)
    for obj, h in (("cup", 0.25), ("stick", 0.5)):  # as `run_imitator` leaves them
        (groups / f"{sc.imitator_key(obj, IDS[obj])}.json").write_text(json.dumps({"train_hours": h}))
    report = sc.run_experiment(cfg, runner=fake_runner)
    data = json.loads((cfg.out / "scaling.json").read_text())
    assert data["n"] == ["1", "all"] and data["imitator_hours"] == {"cup": 0.25, "stick": 0.5}
    assert all("floor" in r and set(r["values"]) == {"1", "all"} for r in data["rows"])
    avg = {r["method"]: r for r in data["rows"] if r["object"] == "avg"}
    assert avg["maniptrans"]["hours"]["1"] == pytest.approx(4 * 0.5 + 0.75)  # 4 single groups of 0.5 h + the imitators
    assert (cfg.out / "scaling.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Sanity gate, n = 1: maniptrans avg 50.0 vs replay floor 32.5 -> beats the floor." in report
    assert "hand imitators" in report and "cup 0.250" in report
    assert "| replay floor |" in (cfg.out / "scaling.md").read_text()


def test_the_residual_of_a_group_sits_on_the_objects_imitator(tmp_path):
    cfg = sc.ScalingConfig(train=make_config("cup", preset="smoke"))
    res = sc.train_config(cfg, "maniptrans", "cup", tmp_path / "s.json", imitator_run="runs/imi")
    assert res.env_class == "maniptrans" and res.maniptrans.stage == "residual"
    assert res.maniptrans.imitator_run == "runs/imi"
    ours = sc.train_config(cfg, "dextag", "cup", tmp_path / "s.json", imitator_run="runs/imi")
    assert ours.env_class == "tracking" and ours.maniptrans.imitator_run is None
    # one imitator per object and trajectory set, whatever their order
    assert sc.imitator_key("cup", ["b", "a"]) == sc.imitator_key("cup", ["a", "b"]) != sc.imitator_key("cup", ["a"])
