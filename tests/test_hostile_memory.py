"""Tiny files that declare huge allocations (issue 23, class 2), each run in a subprocess under a 3 GiB address-space
limit (`resource.RLIMIT_AS`) with the default memory budget (half of that limit): the command must exit as stated,
print no traceback, and its peak resident memory must stay under `PEAK_MB`."""

from __future__ import annotations

import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
import torch

from dextag.data.recording_gen import GenConfig, generate_streams, write_recording

LIMIT = 3 * 2**30
# importing torch + mujoco + dextag alone peaks at ~1.2-1.3 GB; the hostile files took 2.25-28.6 GB before the
# checks, so this bound separates the two
PEAK_MB = 1600

WRAPPER = f"""
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, ({LIMIT}, {LIMIT}))
if sys.argv[1] == "--pickle":
    from dextag.data import safe_pickle
    from dextag.errors import DextagError
    try:
        safe_pickle.load(sys.argv[2]); code = 0
    except DextagError as err:
        print(f"error: {{err}}", file=sys.stderr); code = 2
else:
    from dextag.cli import main
    code = main(sys.argv[1:])
print(f"maxrss_kb={{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}", file=sys.stderr)
sys.exit(code)
"""


def _run(args: list[str]) -> tuple[int, list[str], float]:
    proc = subprocess.run([sys.executable, "-c", WRAPPER, *args], capture_output=True, text=True, timeout=600,
                          env={k: v for k, v in __import__("os").environ.items() if k != "DEXTAG_MEMORY_BUDGET"})
    lines = proc.stderr.strip().splitlines()
    assert lines and lines[-1].startswith("maxrss_kb="), proc.stderr
    assert "Traceback" not in proc.stderr and "MemoryError" not in proc.stderr, proc.stderr
    return proc.returncode, [line for line in lines[:-1] if "error: " in line], int(lines[-1].split("=")[1]) / 1024


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("memory")
    streams = generate_streams(2, GenConfig(duration=1.0))
    rec = write_recording(d / "rec.jsonl", streams)
    far = generate_streams(2, GenConfig(duration=1.0))
    for name in ("tactile_t", "fingertip_t", "tracker_t", "object_t"):  # each stream's last sample 4000 s later
        t = getattr(far, name).copy()
        t[-1] += 4000.0
        setattr(far, name, t)
    out = {"far": write_recording(d / "far.jsonl", far), "demos": d / "demos.h5"}
    from dextag.cli import main

    assert main(["data", "import", str(rec), "--out", str(out["demos"])]) == 0
    out["declared"] = d / "declared.h5"
    shutil.copyfile(out["demos"], out["declared"])
    with h5py.File(out["declared"], "r+") as f:
        g = f["demos"][next(iter(f["demos"]))]
        del g["tactile"]
        g.create_dataset("tactile", shape=(10_000_000, 24, 32), dtype="f4", chunks=(1, 24, 32))

    class Reduce:
        def __init__(self, *r):
            self.r = r

        def __reduce__(self):
            return self.r

    out["frozenset"] = d / "frozenset.pkl"
    out["frozenset"].write_bytes(pickle.dumps(Reduce(frozenset, (range(30_000_000),)), protocol=2))
    out["stride0"] = d / "stride0.pkl"
    out["stride0"].write_bytes(pickle.dumps(torch.zeros(1).expand(300_000_000), protocol=2))
    return out


@pytest.mark.parametrize("command", ["validate", "inspect"])
def test_a_file_declaring_ten_million_frames_is_refused_before_reading(files, command):
    code, errors, peak = _run(["data", command, str(files["declared"])])
    assert code == 2 and len(errors) == 1 and str(files["declared"]) in errors[0] and "memory budget" in errors[0]
    assert peak < PEAK_MB


@pytest.mark.parametrize("name", ["frozenset", "stride0"])
def test_a_tiny_pickle_declaring_gigabytes_is_refused(files, name):
    assert files[name].stat().st_size < 1000
    code, errors, peak = _run(["--pickle", str(files[name])])
    assert code == 2 and len(errors) == 1 and str(files[name]) in errors[0]
    assert peak < PEAK_MB


def test_a_recording_whose_last_samples_are_4000_s_later_imports_in_bounded_memory(files, tmp_path):
    """The gap is found from the sample stamps before anything is interpolated: the far samples are a piece too
    short to keep (reported), the demo is imported, memory follows the covered frames."""
    out = tmp_path / "far.h5"
    code, errors, peak = _run(["data", "import", str(files["far"]), "--out", str(out)])
    assert code == 0 and errors == [] and out.is_file()
    assert peak < PEAK_MB
