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
    stat = lambda m, sd: {"mean": m, "std": sd}  # noqa: E731
    summary = {"completion": stat(0.5, 0.1), "obj": stat(1.0, 0), "hand": stat(2.0, 0), "agreement": stat(0.9, 0)}
    (tmp_path / "train" / "eval").mkdir(parents=True)
    (tmp_path / "train" / "eval" / "train.json").write_text(json.dumps(
        {"split": "train", "task": "pen-pickup", "variant": "full", "references": 4, "pickups": 3,
         "pickup_references": 4, "summary": summary,
         "per_reference": [{"ref": "a", "completion": 0.5, "pickup": 1.0, "ended_by": "object_pos"}],
         "replay_floor": {"summary": {**summary, "completion": stat(0.2, 0.0)}, "pickups": 1,
                          "per_reference": [{"ref": "a", "completion": 0.2, "pickup": 0.0, "ended_by": "fingertip"}]}}))
    (tmp_path / "student").mkdir()
    (tmp_path / "student" / "eval_all.json").write_text(json.dumps(
        {"teacher": {"mean_completion": 0.4, "per_reference": {"a": 0.4}},
         "student": {"mean_completion": 0.3, "per_reference": {"a": 0.3}}}))
    (tmp_path / "scene.png").write_bytes(b"\x89PNG")
    out = write_report(tmp_path, {"synth": {"status": "done", "seconds": 1.5, "command": "dextag data synth"}})
    text = out.read_text()
    assert "| synth | done | 1.5 |" in text
    assert "| teacher (full, pen-pickup) | 4 train | 50.0 ± 10.0 | 1.000 | 2.000 | 20.0 |" in text
    assert "| student, object-only terminations | 1 | 30.0 | – | – | – |" in text
    assert "| a | **yes** | no | 50.0 | object_pos | 20.0 | fingertip |" in text  # per reference: pickups, endings
    assert "**Pickups on the train references: teacher 3 of 4, open-loop replay 1 of 4**" in text
    head = json.loads((tmp_path / "summary.json").read_text())
    assert (head["teacher_pickups"], head["floor_pickups"], head["n_refs"]) == (3, 1, 4)
    assert "![scene](scene.png)" in text
    html = (tmp_path / "report.html").read_text()
    assert "<table>" in html and 'src="scene.png"' in html


def test_reproduce_stages_use_known_commands(tmp_path):
    from dextag import reproduce
    from dextag.cli import COMMANDS
    from dextag.data.cli import SUBCOMMANDS
    from dextag.eval.cli import EXPERIMENTS

    for budget in reproduce.PRESETS:
        for stage in reproduce.stages(reproduce.ReproduceConfig(budget=budget, out=tmp_path)):
            assert stage.argv[0] in COMMANDS, stage.name
            if stage.argv[0] == "data":
                assert stage.argv[1] in SUBCOMMANDS, stage.name
            if stage.argv[0] == "experiment":
                assert stage.argv[1] in EXPERIMENTS, stage.name


def test_reproduce_rejects_unknown_budget():
    from dextag import reproduce

    with pytest.raises(DextagError, match="--budget"):
        reproduce.main(["--budget", "huge"])


def test_stage_that_exits_0_without_its_output_fails(tmp_path):
    stage = pipeline.Stage("help", "prints usage", ["--help"], [str(tmp_path / "never-written.h5")])
    with pytest.raises(DextagError, match="missing output"):
        pipeline.run_stages([stage], tmp_path)
    assert json.loads((tmp_path / "stages.json").read_text())["help"]["status"] == "failed"
