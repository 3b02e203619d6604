import json

import pytest

from dextag import cli
from dextag.errors import DextagError
from dextag.utils import atomic, bench


def test_unknown_command_exits_2(capsys):
    assert cli.main(["no-such-command"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown command" in err[0]


def test_help_lists_commands(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("data", "train", "demo"):
        assert name in out


def test_atomic_path_leaves_nothing_on_error(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError):
        with atomic.atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with atomic.atomic_path(target) as tmp:
        tmp.write_text("whole")
    assert target.read_text() == "whole"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_bench_record_prints_json_and_appends(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench, "BENCH_FILE", tmp_path / "BENCHMARKS.md")
    bench.record("toy", {"steps_per_s": 12.5})
    bench.record("toy", {"steps_per_s": 13.0})
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert json.loads(last) == {"bench": "toy", "steps_per_s": 13.0}
    rows = [r for r in (tmp_path / "BENCHMARKS.md").read_text().splitlines() if r.startswith("| 20")]
    assert len(rows) == 2


def test_dextag_error_is_one_line_through_cli(monkeypatch, capsys):
    import types

    mod = types.SimpleNamespace(main=lambda argv: (_ for _ in ()).throw(DextagError("f.h5:demo0/t: expected increasing, found 3 > 2")))
    monkeypatch.setitem(cli.COMMANDS, "fake", ("fake_mod", ""))
    monkeypatch.setattr(cli, "import_command", lambda name, label: mod)
    assert cli.main(["fake"]) == 2
    assert capsys.readouterr().err.strip() == "error: f.h5:demo0/t: expected increasing, found 3 > 2"


def test_missing_command_module_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.setitem(cli.COMMANDS, "ghost", ("dextag.no_such_module", ""))
    assert cli.main(["ghost"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: command 'ghost' is not available in this install (dextag.no_such_module missing)"]
