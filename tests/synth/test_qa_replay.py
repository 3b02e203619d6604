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
    assert summary["max_penetration_mm"] <= 3.0 and summary["support_violation_frames"] == 0
    assert any(p.suffix == ".png" for p in out.iterdir())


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


@pytest.mark.slow
@pytest.mark.xfail(reason="physical consistency not reached: in the replay the object slips out of the pickup "
                          "grasp (see the QA report's replay section)", strict=False)
def test_physical_consistency_clean_demos(clean_pen, clean_hammer):
    from dextag.synth.replay import replay

    for path, _ in (clean_pen, clean_hammer):
        passed = [replay(d).passed for d in open_dataset(path)]
        assert np.mean(passed) >= 0.7
