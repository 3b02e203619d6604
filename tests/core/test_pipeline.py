import json

import pytest

from dextag import pipeline
from dextag.errors import DextagError
from dextag.report import write_report


def _stages():
    return [pipeline.Stage("help", "prints usage", ["--help"], []),
            pipeline.Stage("bad", "unknown command", ["no-such-command"], [])]


def test_run_stages_records_resumes_and_reports_failure(tmp_path):
    with pytest.raises(DextagError, match="stage 'bad' failed"):
        pipeline.run_stages(_stages(), tmp_path)
    state = json.loads((tmp_path / "stages.json").read_text())
    assert state["help"]["status"] == "done" and state["bad"]["status"] == "failed"
    assert "usage: dextag" in (tmp_path / "logs" / "help.log").read_text()
    # Re-running skips the finished stage and leaves its record untouched; skipping the bad one succeeds.
    before = state["help"]["seconds"]
    state = pipeline.run_stages(_stages(), tmp_path, skip=("bad",))
    assert state["help"]["seconds"] == before and state["bad"]["status"] == "skipped"


def test_unknown_stage_name_is_a_clear_error(tmp_path):
    with pytest.raises(DextagError, match="unknown stage"):
        pipeline.run_stages(_stages(), tmp_path, skip=("nope",))


def test_demo_stages_are_all_known_commands():
    from dextag.cli import COMMANDS

    for stage in pipeline.stages(pipeline.DemoConfig()):
        assert stage.argv[0] in COMMANDS, stage.name


def test_report_lists_stages_results_and_figures(tmp_path):
    (tmp_path / "eval").mkdir()
    (tmp_path / "eval" / "summary.json").write_text(json.dumps(
        {"split": "train", "completion_mean": 0.5, "completion_std": 0.1, "obj_mean": 1.0, "hand_mean": 2.0,
         "replay_completion_mean": 0.2}))
    (tmp_path / "scene.png").write_bytes(b"\x89PNG")
    out = write_report(tmp_path, {"synth": {"status": "done", "seconds": 1.5, "command": "dextag data synth"}})
    text = out.read_text()
    assert "| synth | done | 1.5 |" in text
    assert "| teacher | train | 50.0 ± 10.0 | 1.000 | 2.000 | 20.0 |" in text
    assert "![scene](scene.png)" in text
    html = (tmp_path / "report.html").read_text()
    assert "<table>" in html and 'src="scene.png"' in html
