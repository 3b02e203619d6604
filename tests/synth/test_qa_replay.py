"""The QA report and the physics replay on a small clean dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dextag.cli import main as dextag
from dextag.data.store import open_dataset


def test_qa_report(clean_hammer, tmp_path):
    path, _ = clean_hammer
    out = tmp_path / "qa"
    assert dextag(["data", "qa", str(path), "--out", str(out), "--plots", "1"]) == 0
    report = (out / "report.md").read_text()
    for section in ("## Contact gates", "## Calibration, noise, rules", "## Per demo", "## Plots"):
        assert section in report
    summary = json.loads((out / "qa.json").read_text())
    assert summary["demos"] == 2
    assert 0.0 <= summary["pooled"]["geom_miss"] <= 1.0
    assert summary["max_penetration_mm"] <= 3.0
    assert any(p.suffix == ".png" for p in out.iterdir())


def test_qa_report_counts_no_support_violations(clean_hammer, tmp_path):
    path, _ = clean_hammer
    out = tmp_path / "qa"
    assert dextag(["data", "qa", str(path), "--out", str(out), "--plots", "0"]) == 0
    assert json.loads((out / "qa.json").read_text())["support_violation_frames"] == 0


def test_qa_bad_input(tmp_path, capsys):
    assert dextag(["data", "qa", str(tmp_path / "none.h5"), "--out", str(tmp_path / "o")]) == 2
    assert "expected a dataset file" in capsys.readouterr().err


def test_replay_runs_and_measures_errors(clean_pen):
    from dextag.synth.replay import replay

    path, _ = clean_pen
    demo = next(iter(open_dataset(path)))
    r = replay(demo)
    assert r.pos_error.shape == (demo.num_frames,) and r.rot_error_deg.shape == (demo.num_frames,)
    assert r.pos_error[0] < 1e-3  # starts at the recorded pose
    assert r.within[: int(demo.fps)].all()  # still on the table during the first second of the approach


def test_qa_report_shows_and_flags_the_replay(clean_hammer, tmp_path):
    path, _ = clean_hammer
    out = tmp_path / "qa_replay"
    assert dextag(["data", "qa", str(path), "--out", str(out), "--plots", "0", "--replay", "2"]) == 0
    summary = json.loads((out / "qa.json").read_text())
    assert len(summary["replay"]) == 2
    report = (out / "report.md").read_text()
    assert "## Physics replay" in report and (out / "replay.png").exists()
    for demo_id, r in summary["replay"].items():
        assert 0.0 <= r["share"] <= 1.0 and r["passed"] == (r["share"] >= 0.8)
        flagged = any("physics replay" in f for f in summary["flagged"].get(demo_id, []))
        assert flagged == (not r["passed"])


def _replay_pass_share(tmp_path, obj: str, n: int = 10, seed: int = 1) -> float:
    # the data as the CLI makes it (its defaults: 3 demonstrators, physics in the loop)
    from dextag.synth.replay import replay

    out = tmp_path / f"{obj}.h5"
    assert dextag(["data", "synth", "--object", obj, "--n", str(n), "--noise", "clean", "--seed", str(seed),
                   "--out", str(out)]) == 0
    return float(np.mean([replay(d).passed for d in open_dataset(out)]))


@pytest.mark.slow
def test_physical_consistency_clean_pen(tmp_path):
    # issue 4: >= 70 % of clean demos keep the object within 58 mm / 43.7 deg on >= 80 % of frames
    assert _replay_pass_share(tmp_path, "pen") >= 0.7


@pytest.mark.slow
def test_physical_consistency_clean_hammer(tmp_path):
    assert _replay_pass_share(tmp_path, "hammer") >= 0.7
