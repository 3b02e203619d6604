"""Outputs under hostile conditions (issue 23): long names, interrupts around the final rename (6), the umask (10),
stale temp files (8), value fuzzing of configs and tensor views (hypothesis), and run folders a failed or killed
training leaves (5)."""

from __future__ import annotations

import json
import os
import pickle
import signal
import socket
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dextag.cli import main
from dextag.data import safe_pickle
from dextag.data.recording_gen import GenConfig, generate_streams, write_recording
from dextag.errors import DextagError
from dextag.utils import atomic


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    return write_recording(tmp_path_factory.mktemp("rec") / "rec.jsonl", generate_streams(1, GenConfig(duration=1.0)))


@pytest.mark.parametrize("length", [229, 242])
def test_long_output_names_are_written_whole(recording, tmp_path, length):
    """Names of 229-243 bytes (243 + `.import.json` is the 255-byte limit): the temporary name stays short, so the
    dataset and its sidecar are written and nothing else is left."""
    name = "d" * (length - 3) + ".h5"
    assert main(["data", "import", str(recording), "--out", str(tmp_path / name)]) == 0
    assert (tmp_path / name).stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [name, f"{name}.import.json"]


def test_an_output_whose_sidecar_name_is_too_long_is_refused_before_writing(recording, tmp_path, capsys):
    name = "d" * 247 + ".h5"  # 250 bytes: the .import.json beside it would be 262
    assert main(["data", "import", str(recording), "--out", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at most 255 bytes" in err[0] and list(tmp_path.iterdir()) == []


def test_interrupt_swallowed_inside_the_write_leaves_the_old_file(tmp_path, request):
    """6: a Ctrl-C that C code swallows (h5py does) must not let the half-done temp file replace the target."""
    target = tmp_path / "out.txt"
    target.write_text("old")
    # an earlier test of the suite may leave SIGINT ignored (pools do); this case is about a Ctrl-C that raises
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    request.addfinalizer(lambda: signal.signal(signal.SIGINT, previous))
    with pytest.raises(KeyboardInterrupt):
        with atomic.atomic_path(target) as tmp:
            tmp.write_text("half")
            try:
                os.kill(os.getpid(), signal.SIGINT)
            except KeyboardInterrupt:
                pass  # swallowed, as inside h5py's close
            tmp.write_text("half, then carried on")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_sigterm_during_the_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic.atomic_path(target) as tmp:
            tmp.write_text("new")
            os.kill(os.getpid(), signal.SIGTERM)
    assert target.read_text() == "old" and len(list(tmp_path.iterdir())) == 1


def test_a_clean_write_replaces_and_restores_the_handlers(tmp_path):
    before = signal.getsignal(signal.SIGINT)
    atomic.write_text_atomic(tmp_path / "x.txt", "new")
    assert (tmp_path / "x.txt").read_text() == "new" and signal.getsignal(signal.SIGINT) is before


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_outputs_respect_the_umask(tmp_path, umask):
    """10: the mode a plain open() gives (0666 minus the umask), not mkstemp's 0600."""
    old = os.umask(umask)
    try:
        atomic.write_text_atomic(tmp_path / "x.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "x.txt").stat().st_mode & 0o777 == 0o666 & ~umask


def _dead_pid() -> int:
    pid = 4_000_000  # above the default pid_max: no such process
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return pid
        except PermissionError:
            pass
        pid += 1


def test_stale_temp_files_of_our_naming_are_swept_on_the_next_write(tmp_path):
    """8: a killed writer's temp file (its pid gone on this host) goes; a live writer's and foreign files stay."""
    host = f"{zlib.crc32(socket.gethostname().encode()) & 0xFFFF:04x}"
    stale = tmp_path / f".dextag-{host}-{_dead_pid()}-0123abcd.h5"
    live = tmp_path / f".dextag-{host}-{os.getppid()}-0123abcd.h5"
    foreign = tmp_path / ".other-123-0123abcd.h5"
    for p in (stale, live, foreign):
        p.write_bytes(b"partial")
    atomic.write_text_atomic(tmp_path / "out.txt", "x")
    assert not stale.exists() and live.exists() and foreign.exists()


_CONFIG_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                           st.text(max_size=5), st.lists(st.floats(-2, 2), max_size=5),
                           st.dictionaries(st.text(max_size=5), st.floats(), max_size=3))
_FIELDS = ("fps", "clock_offsets", "controller_to_wrist_pos", "controller_to_wrist_quat", "max_gap", "long_gaps",
           "min_segment", "min_fingertip_confidence", "min_object_confidence")


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.sampled_from(_FIELDS), _CONFIG_VALUES, min_size=1, max_size=3))
def test_import_config_values_give_a_config_or_one_line_naming_the_file_and_field(tmp_path_factory, doc):
    from dextag.data.importers.wuji_glove import load_import_config

    path = tmp_path_factory.mktemp("cfg") / "import.json"
    path.write_text(json.dumps(doc))
    try:
        cfg = load_import_config(str(path))
    except DextagError as err:
        assert len(str(err).splitlines()) == 1 and str(err).startswith(f"{path}:")
        assert any(f":{name}:" in str(err) for name in doc)
        return
    assert cfg.fps > 0 and cfg.max_gap >= 0 and len(cfg.controller_to_wrist_pos) == 3


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 6), min_size=0, max_size=3), st.lists(st.integers(-2, 8), min_size=0, max_size=3),
       st.integers(-2, 30), st.integers(1, 24))
def test_tensor_views_never_read_outside_or_grow_beyond_their_storage(size, stride, offset, numel):
    """2, 9: any (size, stride, offset) on a storage of `numel` floats gives the strided copy or a refusal."""
    storage = safe_pickle._Storage(np.arange(numel, dtype=np.float32))
    try:
        arr = safe_pickle._tensor_as_numpy(storage, offset, tuple(size), tuple(stride))
    except pickle.UnpicklingError:
        return
    assert arr.size <= max(numel - offset, 0) or arr.size == 0
    assert set(np.unique(arr)).issubset(set(storage.data[offset:].tolist()))


def test_a_run_killed_before_its_first_iteration_resumes_from_iteration_0(tmp_path, monkeypatch):
    """5: the untrained weights are saved before learning starts; `--resume` of a run without any checkpoint
    (killed between its config and that save) restarts it in place."""
    from dextag.rl import train as train_mod
    from dextag.rl.cli_train import main as train_main
    from dextag.rl.run_dir import checkpoint_dir, load_checkpoint

    monkeypatch.syspath_prepend(str(Path(__file__).parent / "rl"))
    args = ["--refs", "unused.h5", "--env-factory", "rl_toy_env:make_env", "--num-envs", "4", "--save-every-s",
            "1000", "--quiet", "--budget", "96", "--steps-per-env", "24"]
    run = tmp_path / "run"

    def killed(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_mod.TeacherRunner, "learn", killed)
    with pytest.raises(KeyboardInterrupt):
        train_main([*args, "--out", str(run)])
    assert load_checkpoint(run)["iterations"] == 0  # the early checkpoint
    (checkpoint_dir(run) / "last.pt").unlink()  # as if killed before it
    monkeypatch.undo()
    monkeypatch.syspath_prepend(str(Path(__file__).parent / "rl"))
    assert train_main(["--resume", str(run), "--quiet"]) == 0
    assert load_checkpoint(run)["iterations"] == 1
    assert train_main([*args, "--out", str(tmp_path / "run2")]) == 0  # a fresh folder trains as before
