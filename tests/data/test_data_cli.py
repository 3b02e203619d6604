"""The `dextag data` commands end to end on generated recordings (small, fast)."""

import json

import h5py
import numpy as np
import pytest

from dextag.cli import main
from dextag.data.store import open_dataset


def test_generate_calibrate_import_validate_inspect_plot(tmp_path, capsys):
    rec = tmp_path / "rec"
    assert main(["data", "generate", "--out", str(rec), "--n", "2", "--format", "jsonl", "--duration", "1.5"]) == 0
    bg = tmp_path / "bg.npy"
    assert main(["data", "calibrate", str(rec / "calib0000.jsonl"), "--out", str(bg)]) == 0
    out = tmp_path / "d.h5"
    recs = [str(rec / "rec0000.jsonl"), str(rec / "rec0001.jsonl")]
    assert main(["data", "import", *recs, "--out", str(out), "--background", str(bg)]) == 0
    assert json.loads((tmp_path / "d.h5.import.json").read_text())["config"]["fps"] == 50.0
    ds = open_dataset(out)
    assert len(ds) == 2 and np.array_equal(ds.background, np.load(bg))
    demo = ds.load(ds.demo_ids[0])
    assert demo.tactile_raw is not None and (demo.tactile <= np.nan_to_num(demo.tactile_raw)).all()
    assert main(["data", "validate", str(out)]) == 0
    assert main(["data", "inspect", str(out), "--out", str(tmp_path / "i.md")]) == 0
    assert "rec0000" in (tmp_path / "i.md").read_text()
    assert main(["data", "plot", str(out), "--demo", "0", "--out", str(tmp_path / "plots")]) == 0
    assert (tmp_path / "plots" / "rec0000_tactile.png").stat().st_size > 1000
    # --apply re-corrects in place with a new background
    assert main(["data", "calibrate", str(rec / "calib0000.jsonl"), "--out", str(bg), "--apply", str(out)]) == 0
    with h5py.File(out) as f:
        assert f["calibration"].attrs["n_maps"] > 0


def test_import_bad_inputs_exit_2(tmp_path, capsys):
    junk = tmp_path / "x.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)
    assert main(["data", "import", str(junk), "--out", str(tmp_path / "o.h5")]) == 2
    assert main(["data", "import", "--format", "csv", str(junk), "--out", str(tmp_path / "o.h5")]) == 2
    assert main(["data", "nonsense"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and str(junk) in err[0] and not (tmp_path / "o.h5").exists()


def test_calibrate_rejects_demo_recording(tmp_path, capsys):
    rec = tmp_path / "rec"
    main(["data", "generate", "--out", str(rec), "--n", "1", "--duration", "1.0"])
    assert main(["data", "calibrate", str(rec / "rec0000.mcap"), "--out", str(tmp_path / "bg.npy")]) == 2
    assert "expected 'calibration'" in capsys.readouterr().err
    assert not (tmp_path / "bg.npy").exists()


def test_help_exits_0_and_lists_every_subcommand(capsys):
    from dextag.data.cli import SUBCOMMANDS

    assert main(["data", "--help"]) == 0
    usage = capsys.readouterr().out
    assert all(name in usage for name in SUBCOMMANDS)
    for argv in (["import", "--help"], ["import", "--format", "oakink2", "--help"], ["plot-layout", "--help"]):
        with pytest.raises(SystemExit) as exit_:
            main(["data", *argv])
        assert exit_.value.code == 0, argv
    assert "--root" in capsys.readouterr().out  # the OakInk2 importer's options


def test_no_positional_inputs_is_one_line_error(tmp_path, capsys):
    for sub in ("import", "calibrate"):
        assert main(["data", sub, "--out", str(tmp_path / "x")]) == 2
    assert main(["data", "validate"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all("expected at least one" in line for line in err)


def test_layout_plot_and_oakink2_fixtures(tmp_path, capsys):
    assert main(["data", "plot-layout", "--out", str(tmp_path / "layout.png")]) == 0
    assert (tmp_path / "layout.png").stat().st_size > 1000
    root = tmp_path / "oak"
    assert main(["data", "oakink2-fixtures", str(root), "--source", "scripted", "--cup", "1", "--spoon", "0",
                 "--stick", "0", "--seconds", "0.5"]) == 0
    assert "1 scripted synthetic OakInk2-format sequences" in capsys.readouterr().out
    out = tmp_path / "oak.h5"
    assert main(["data", "import", "--format=oakink2", "--root", str(root), "--objects", "builtin",
                 "--categories", "cup", "--out", str(out)]) == 0
    assert len(open_dataset(out)) == 1
