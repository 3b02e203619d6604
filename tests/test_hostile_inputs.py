"""The hostile-input corpus (issue 23), in-process: each case is a command a hostile user could type, and each must
exit 2 with ONE line on stderr naming the offending input (file, or flag for a command-line value), print no
traceback, and leave every file of the corpus folder byte-for-byte as it was (nothing written, nothing changed).

Classes (the issue's numbering): 1 outputs that are inputs, 2 declared sizes over the memory budget (the subprocess
cases with a real address-space limit are in `test_hostile_memory.py`), 3 tracebacks on readable but bad input,
4 bad data accepted, 5 run folders, 7 the file named, 8 leftovers, 9 0-d tensors. Classes 6 (interrupts) and 10
(umask) and the positive cases (long names, restarts) are in `test_hostile_outputs.py`.
"""

from __future__ import annotations

import collections
import hashlib
import json
import os
import pickle
import shutil
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from dextag.cli import main
from dextag.data.recording_gen import (GenConfig, generate_calibration_streams, generate_streams, recording_messages,
                                       write_recording)

# ------------------------------------------------------------------------------------------------ the corpus


def _h5_copy(src: Path, dst: Path, edit) -> Path:
    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as f:
        edit(f["demos"][next(iter(f["demos"]))])
    return dst


def _replace(g: h5py.Group, name: str, data) -> None:
    del g[name]
    g.create_dataset(name, data=data)


class _Reduce:
    """An object that pickles as `func(*args)` (how a hostile file is built without writing opcodes by hand)."""

    def __init__(self, func, *args):
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


def _stl_box(path: Path, size: float) -> Path:
    import trimesh

    trimesh.creation.box(extents=(size, size / 2, size / 3)).export(path)
    return path


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict[str, Path]:
    """Valid inputs and their hostile variants, all in one folder (`dir`) that no case may change."""
    d = tmp_path_factory.mktemp("hostile")
    cfg = GenConfig(duration=1.5)
    streams = generate_streams(0, cfg)
    files = {"dir": d, "rec": write_recording(d / "rec.jsonl", streams, "jsonl"),
             "calib": write_recording(d / "calib.jsonl", generate_calibration_streams(0), "jsonl")}
    assert main(["data", "import", str(files["rec"]), "--out", str(d / "demos.h5")]) == 0
    files["demos"] = d / "demos.h5"
    os.symlink(files["rec"], d / "rec_link.jsonl")
    os.link(files["rec"], d / "rec_hard.jsonl")
    files["link"], files["hard"] = d / "rec_link.jsonl", d / "rec_hard.jsonl"
    (d / "a_folder").mkdir()
    (d / "plain.txt").write_text("not a folder\n")

    # recordings with bad content
    messages, n_tracker = recording_messages(streams), len(streams.tracker_t)
    tracker = [k for k, m in enumerate(messages) if m[0] == "/tracker/pose"]
    with open(d / "clock_back.jsonl", "w") as f:  # in arrival order, as a recorder writes them
        for k, (topic, stamp, body) in enumerate(messages):
            if k in tracker[n_tracker // 2:]:  # the tracker clock jumps back 3 s halfway
                body = {**body, "stamp": stamp - 3.0}
            f.write(json.dumps({"topic": topic, **body}) + "\n")
    files["back"] = d / "clock_back.jsonl"
    dead = generate_streams(0, cfg)
    dead.tactile = np.full_like(dead.tactile, np.nan)  # no valid tactile frame at all
    files["no_tactile"] = write_recording(d / "no_tactile.jsonl", dead, "jsonl")
    swapped = generate_streams(0, cfg)
    swapped.fingertip_pos = swapped.fingertip_pos[:, [0, 4, 3, 2, 1]].copy()  # EMF channels in reverse
    files["swapped"] = write_recording(d / "swapped.jsonl", swapped, "jsonl")
    lines = files["rec"].read_text().splitlines()
    deep = lines[:1] + ['{"topic": "/glove/tactile", "stamp": ' + "[" * 100_000 + "]" * 100_000 + "}"] + lines[1:]
    files["deep_rec"] = d / "deep.jsonl"
    files["deep_rec"].write_text("\n".join(deep) + "\n")
    hot = generate_calibration_streams(0)
    hot.tactile = hot.tactile.copy()
    hot.tactile[0, 5, 5] = 1e30  # a background outside the sensor range
    files["hot_calib"] = write_recording(d / "hot_calib.jsonl", hot, "jsonl")

    # import configs
    for name, doc in (("cfg_type", '{"min_segment": "x"}'), ("cfg_pos", '{"controller_to_wrist_pos": [0.1, 0.2]}'),
                      ("cfg_deep", "[" * 100_000 + "]" * 100_000), ("cfg_list", "[1, 2]"),
                      ("cfg_conf", '{"min_object_confidence": 7}'), ("cfg_nan", '{"max_gap": NaN}')):
        files[name] = d / f"{name}.json"
        files[name].write_text(doc)

    # datasets readable by h5py but breaking the schema
    demos = files["demos"]
    files["str_dtype"] = _h5_copy(demos, d / "str_dtype.h5", lambda g: _replace(
        g, "fingertip_pos", np.array(["x"] * len(g["t"]), dtype=h5py.string_dtype())))
    files["tip_shape"] = _h5_copy(demos, d / "tip_shape.h5", lambda g: _replace(
        g, "fingertip_pos", np.zeros((len(g["t"]), 4, 3))))

    def extras_dataset(g):
        del g["extras"]
        g.create_dataset("extras", data=np.zeros(3))

    files["extras_ds"] = _h5_copy(demos, d / "extras_ds.h5", extras_dataset)

    def declare_frames(g):  # 10^7 frames declared, none stored (chunked, never written)
        del g["tactile"]
        g.create_dataset("tactile", shape=(10_000_000, 24, 32), dtype="f4", chunks=(1, 24, 32))

    files["declared"] = _h5_copy(demos, d / "declared.h5", declare_frames)

    def nan_refs(g):
        T = len(g["t"])
        g.create_dataset("hand_qpos", data=np.full((T, 20), np.nan))
        g.create_dataset("arm_qpos", data=np.zeros((T, 7)))

    files["nan_refs"] = _h5_copy(demos, d / "nan_refs.h5", nan_refs)

    # pickles: OakInk2 annotations that would take gigabytes, or read past their storage
    warnings.filterwarnings("ignore", "TypedStorage is deprecated")
    for name, obj in (("pkl_frozenset", _Reduce(frozenset, range(30_000_000))),
                      ("pkl_bytearray", _Reduce(bytearray, 10**10)),
                      ("pkl_stride0", torch.zeros(1).expand(300_000_000)),
                      ("pkl_overlap", _Reduce(torch._utils._rebuild_tensor_v2, torch.zeros(16).storage(), 0,
                                              (4, 4), (1, 1), False, collections.OrderedDict())),
                      ("pkl_0d", _Reduce(torch._utils._rebuild_tensor_v2, torch.zeros(1).storage(), 5, (), (),
                                         False, collections.OrderedDict()))):
        files[name] = d / f"{name}.pkl"
        files[name].write_bytes(pickle.dumps(obj, protocol=2))
    files["pkl_reversed"] = d / "pkl_reversed.pkl"
    files["pkl_reversed"].write_bytes(pickle.dumps({"mocap_frame_id_list": [30, 20, 10], "obj_transf": {},
                                                    "raw_mano": {}}, protocol=2))

    # deploy manifests
    for name, doc in (("manifest_list", []), ("manifest_kind", {"kind": "robot"})):
        (d / f"{name}.onnx").write_bytes(b"")
        files[name] = d / f"{name}.json"
        files[name].write_text(json.dumps(doc))
    # meshes
    files["huge_mesh"] = _stl_box(d / "huge.stl", 1e30)
    files["box_mesh"] = _stl_box(d / "box.stl", 0.1)
    return files


def _snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry under `folder` (hidden ones included) -> (kind, size, sha256, mode)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        st = p.lstat()
        if p.is_symlink():
            out[str(p.relative_to(folder))] = ("link", os.readlink(p))
        elif p.is_dir():
            out[str(p.relative_to(folder))] = ("dir", st.st_mode)
        else:
            out[str(p.relative_to(folder))] = ("file", st.st_size, hashlib.sha256(p.read_bytes()).hexdigest(),
                                               st.st_mode)
    return out


def assert_refused(argv: list[str], needle: str, folder: Path, capsys) -> str:
    """The command exits 2, prints one line naming `needle`, no traceback, and changes nothing under `folder`."""
    capsys.readouterr()
    before = _snapshot(folder)
    code = main(argv)
    err = capsys.readouterr().err
    # progress bars (tqdm, on stderr) may precede the error on its line: the error is what follows `error: `
    lines = [seg[seg.index("error: "):] for seg in err.splitlines() if "error: " in seg]
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err and needle in lines[0], err
    assert _snapshot(folder) == before
    return lines[0]


# (case id, the command's argv from the corpus, the text the one line must contain: the offending file or flag)
def _cases(c: dict[str, Path]) -> dict[str, tuple[list[str], str]]:
    d, rec, demos = c["dir"], str(c["rec"]), str(c["demos"])
    out = str(d / "new.h5")
    return {
        # 1. an output that is (or resolves to) an input
        "import-out-is-recording": (["data", "import", rec, "--out", rec], rec),
        "import-out-is-symlink": (["data", "import", rec, "--out", str(c["link"])], str(c["link"])),
        "import-out-is-hardlink": (["data", "import", rec, "--out", str(c["hard"])], str(c["hard"])),
        "import-out-is-config": (["data", "import", rec, "--config", str(c["cfg_type"]), "--out",
                                  str(c["cfg_type"])], str(c["cfg_type"])),
        "calibrate-out-is-recording": (["data", "calibrate", str(c["calib"]), "--out", str(c["calib"])],
                                       str(c["calib"])),
        "calibrate-out-is-apply": (["data", "calibrate", str(c["calib"]), "--out", demos, "--apply", demos], demos),
        "inspect-out-is-dataset": (["data", "inspect", demos, "--out", demos], demos),
        "retarget-out-is-dataset": (["retarget", demos, "--out", demos], demos),
        "retarget-out-is-symlinked-input": (["retarget", demos, "--out", str(d / "." / "demos.h5")], "demos.h5"),
        "qa-out-is-dataset": (["data", "qa", demos, "--out", demos], demos),
        # 3. outputs that cannot be files
        "import-out-is-directory": (["data", "import", rec, "--out", str(d / "a_folder")], "a_folder"),
        "import-out-under-a-file": (["data", "import", rec, "--out", str(d / "plain.txt" / "x.h5")], "plain.txt"),
        "import-out-name-too-long": (["data", "import", rec, "--out", str(d / ("n" * 256 + ".h5"))], "n" * 40),
        "retarget-out-is-directory": (["retarget", demos, "--out", str(d / "a_folder")], "a_folder"),
        "inspect-out-is-directory": (["data", "inspect", demos, "--out", str(d / "a_folder")], "a_folder"),
        "scene-show-out-under-a-file": (["scene", "show", "--out", str(d / "plain.txt" / "s.png")], "plain.txt"),
        "plot-out-is-a-file": (["data", "plot", demos, "--out", str(d / "plain.txt")], "plain.txt"),
        "train-out-is-a-file": (["train", "--refs", demos, "--out", str(d / "plain.txt")], "plain.txt"),
        # 3. tracebacks on readable but invalid input
        "config-wrong-type": (["data", "import", rec, "--config", str(c["cfg_type"]), "--out", out],
                              f"{c['cfg_type']}:min_segment"),
        "config-short-position": (["data", "import", rec, "--config", str(c["cfg_pos"]), "--out", out],
                                  f"{c['cfg_pos']}:controller_to_wrist_pos"),
        "config-nested-deep": (["data", "import", rec, "--config", str(c["cfg_deep"]), "--out", out],
                               str(c["cfg_deep"])),
        "config-a-list": (["data", "import", rec, "--config", str(c["cfg_list"]), "--out", out], str(c["cfg_list"])),
        "config-confidence-7": (["data", "import", rec, "--config", str(c["cfg_conf"]), "--out", out],
                                f"{c['cfg_conf']}:min_object_confidence"),
        "config-nan-gap": (["data", "import", rec, "--config", str(c["cfg_nan"]), "--out", out],
                           f"{c['cfg_nan']}:max_gap"),
        "recording-nested-deep": (["data", "import", str(c["deep_rec"]), "--out", out], str(c["deep_rec"])),
        "recording-no-valid-tactile": (["data", "import", str(c["no_tactile"]), "--out", out],
                                       f"{c['no_tactile']}/tactile"),
        "inspect-string-dtype": (["data", "inspect", str(c["str_dtype"])], f"{c['str_dtype']}:"),
        "retarget-string-dtype": (["retarget", str(c["str_dtype"]), "--out", out], f"{c['str_dtype']}:"),
        "retarget-tip-array-4x3": (["retarget", str(c["tip_shape"]), "--out", out], f"{c['tip_shape']}:"),
        "qa-tip-array-4x3": (["data", "qa", str(c["tip_shape"]), "--out", str(d / "qa_new")], f"{c['tip_shape']}:"),
        "inspect-extras-dataset": (["data", "inspect", str(c["extras_ds"])], f"{c['extras_ds']}:"),
        "train-seed-negative": (["train", "--refs", demos, "--seed", "-1", "--out", str(d / "run")], "--seed"),
        "train-noise-correlation": (["train", "--refs", demos, "--model.noise-correlation", "1.5",
                                     "--out", str(d / "run")], "--model.noise-correlation"),
        "train-device-cuda": (["train", "--refs", demos, "--device", "cuda", "--out", str(d / "run")], "--device"),
        "train-device-typo": (["train", "--refs", demos, "--device", "gpu0", "--out", str(d / "run")], "--device"),
        "train-resume-nothing": (["train", "--resume", str(d / "no_run")], "no_run"),
        "deploy-manifest-a-list": (["deploy", "--policy", str(d / "manifest_list.onnx"), "--traj", demos],
                                   str(c["manifest_list"])),
        "deploy-manifest-kind-edited": (["deploy", "--policy", str(d / "manifest_kind.onnx"), "--traj", demos],
                                        str(c["manifest_kind"])),
        "bench-retarget-frames-negative": (["bench", "retarget", "--frames", "-5", "--no-append"], "--frames"),
        # 4. bad data accepted silently
        "recording-clock-jumps-back": (["data", "import", str(c["back"]), "--out", out], f"{c['back']}/tracker"),
        "train-nan-references": (["train", "--refs", str(c["nan_refs"]), "--out", str(d / "run")],
                                 f"{c['nan_refs']}:"),
        "calibrate-background-out-of-range": (["data", "calibrate", str(c["hot_calib"]), "--out", str(d / "bg.npy")],
                                              str(c["hot_calib"])),
        "scene-mesh-huge": (["scene", "mesh", str(c["huge_mesh"])], str(c["huge_mesh"])),
        "scene-mesh-mass-negative": (["scene", "mesh", str(c["box_mesh"]), "--mass", "-1"], "--mass"),
        "scene-mesh-mass-nan": (["scene", "mesh", str(c["box_mesh"]), "--mass", "nan"], "--mass"),
        "scene-mesh-mass-inf": (["scene", "mesh", str(c["box_mesh"]), "--mass", "inf"], "--mass"),
        "scene-mesh-mass-zero": (["scene", "mesh", str(c["box_mesh"]), "--mass", "0"], "--mass"),
        "validate-extras-dataset": (["data", "validate", str(c["extras_ds"])], f"{c['extras_ds']}:"),
        "train-num-envs-zero": (["train", "--refs", demos, "--num-envs", "0", "--out", str(d / "run")],
                                "--num-envs"),
        "import-fps-zero": (["data", "import", rec, "--fps", "0", "--out", out], "--fps"),
        "import-fps-negative": (["data", "import", rec, "--fps", "-50", "--out", out], "--fps"),
        # 2. sizes declared over the budget (here the default budget: 10^7 frames are ~29 GiB of tactile maps)
        "validate-declared-frames": (["data", "validate", str(c["declared"])], f"{c['declared']}:"),
        "inspect-declared-frames": (["data", "inspect", str(c["declared"])], f"{c['declared']}:"),
        # 7. the input at fault is named, not the output that is never written
        "import-fault-names-recording": (["data", "import", str(c["swapped"]), "--out", out], str(c["swapped"])),
        # 8. nothing left behind: calibrate --apply on a bad dataset writes no .npy, qa no folder
        "calibrate-apply-bad-dataset": (["data", "calibrate", str(c["calib"]), "--out", str(d / "bg.npy"),
                                         "--apply", str(c["str_dtype"])], str(c["str_dtype"])),
    }


CASE_IDS = list(_cases(collections.defaultdict(lambda: Path("/x"), dir=Path("/x"))))


@pytest.mark.parametrize("case", CASE_IDS)
def test_hostile_command_is_refused(case, corpus, capsys, monkeypatch):
    if case == "train-device-cuda" and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    monkeypatch.setenv("DEXTAG_MEMORY_BUDGET", "2G")  # the declared-size cases must not depend on the machine
    argv, needle = _cases(corpus)[case]
    line = assert_refused(argv, needle, corpus["dir"], capsys)
    if case == "import-fault-names-recording":
        assert "new.h5" not in line


PICKLE_CASES = ("pkl_frozenset", "pkl_bytearray", "pkl_stride0", "pkl_overlap", "pkl_0d", "pkl_reversed")


@pytest.mark.parametrize("name", PICKLE_CASES)
def test_hostile_annotation_pickle_is_refused(name, corpus, tmp_path, capsys):
    """2, 9: an OakInk2 import whose annotation pickle declares gigabytes or reads outside its storage."""
    from dextag.data.oakink2_fixtures import write_fixture

    root = tmp_path / "oak"
    write_fixture(root, per_category={"cup": 1}, seconds=0.3, seed=0)
    anno = next((root / "anno_preview").glob("*.pkl"))
    shutil.copyfile(corpus[name], anno)
    out = tmp_path / "oak.h5"
    assert_refused(["data", "import", "--format", "oakink2", "--root", str(root), "--objects", "builtin",
                    "--categories", "cup", "--out", str(out)], str(anno), tmp_path, capsys)


def test_oakink2_import_that_skipped_everything_writes_nothing(tmp_path, capsys):
    """8: every primitive skipped (object poses missing) -> exit 2 with the first reason, no 0-demo file."""
    from dextag.data import safe_pickle
    from dextag.data.oakink2_fixtures import write_fixture

    root = tmp_path / "oak"
    write_fixture(root, per_category={"cup": 1}, seconds=0.3, seed=0)
    anno_path = next((root / "anno_preview").glob("*.pkl"))
    anno = safe_pickle.load(anno_path)
    anno["obj_transf"] = {k: {} for k in anno["obj_transf"]}  # no pose of any object in any frame
    anno_path.write_bytes(pickle.dumps(anno, protocol=4))
    assert_refused(["data", "import", "--format", "oakink2", "--root", str(root), "--objects", "builtin",
                    "--categories", "cup", "--out", str(tmp_path / "oak.h5")], "obj_transf", tmp_path, capsys)


def test_qa_failure_leaves_no_folder(corpus, tmp_path, capsys):
    """8: `qa` on a bad dataset creates no (empty) report folder."""
    out = tmp_path / "qa_report"
    assert_refused(["data", "qa", str(corpus["tip_shape"]), "--out", str(out)], str(corpus["tip_shape"]),
                   corpus["dir"], capsys)
    assert not out.exists()
