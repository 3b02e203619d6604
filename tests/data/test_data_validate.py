"""One test per validation rule, plus the five `dextag data validate` bad-file cases (exit 2, one line)."""

import subprocess
import sys

import h5py
import numpy as np
import pytest

from dextag.cli import main
from dextag.data.fixtures import example_demo
from dextag.data.store import write_dataset
from dextag.data.validate import validate_file


@pytest.fixture
def good(tmp_path):
    return write_dataset(tmp_path / "good.h5", [example_demo("a", T=20), example_demo("b", T=12, seed=1)])


def _edit(path, fn):
    with h5py.File(path, "r+") as f:
        fn(f)
    return validate_file(str(path))


def _replace(g, name, data):
    del g[name]
    g.create_dataset(name, data=data)


def test_good_file_is_valid(good):
    assert validate_file(str(good)) == []


def test_rule_shape(good):
    problems = _edit(good, lambda f: _replace(f["demos/a"], "object_pos", np.zeros((20, 2))))
    assert len(problems) == 1 and "a/object_pos: expected shape (20,3), found (20,2)" in problems[0]


def test_rule_dtype(good):
    problems = _edit(good, lambda f: _replace(f["demos/a"], "wrist_pos", f["demos/a/wrist_pos"][()].astype(np.float32)))
    assert problems == [f"{good}:a/wrist_pos: expected dtype float64, found float32"]


def test_rule_finite(good):
    def f_(f):
        x = f["demos/b/object_quat"][()]
        x[2, 1] = np.inf
        _replace(f["demos/b"], "object_quat", x)
    problems = _edit(good, f_)
    assert len(problems) == 1 and "b/object_quat: expected finite values" in problems[0]


def test_rule_unit_quaternion(good):
    problems = _edit(good, lambda f: _replace(f["demos/a"], "wrist_quat", 1.1 * f["demos/a/wrist_quat"][()]))
    assert len(problems) == 1 and "a/wrist_quat: expected unit quaternions" in problems[0]


def test_rule_increasing_time(good):
    def f_(f):
        t = f["demos/a/t"][()]
        t[5] = t[3]
        _replace(f["demos/a"], "t", t)
    problems = _edit(good, f_)
    assert len(problems) == 1 and "a/t: expected strictly increasing time" in problems[0]


def test_rule_fps_consistent(good):
    problems = _edit(good, lambda f: f["demos/a"].attrs.__setitem__("fps", 30.0))
    assert len(problems) == 1 and "a/t: expected steps of 1/fps" in problems[0]


def test_rule_tactile_range(good):
    def f_(f):
        x = f["demos/a/tactile"][()]
        x[0, 20, 10] = 1e4
        _replace(f["demos/a"], "tactile", x)
    problems = _edit(good, f_)
    assert len(problems) == 1 and "a/tactile: expected values in the sensor range" in problems[0]


def test_rule_masked_cells_only_where_layout_says(good):
    def f_(f):
        x = f["demos/a/tactile_raw"][()]
        x[4, 20, 10] = np.nan  # (20,10) is a palm cell: it exists
        _replace(f["demos/a"], "tactile_raw", x)
    problems = _edit(good, f_)
    assert len(problems) == 1 and "expected finite values at existing cells" in problems[0]
    assert "frame 4, cell (20,10)" in problems[0]


def test_rule_missing_cells_zero_in_corrected(good):
    def f_(f):
        x = f["demos/a/tactile"][()]
        x[:, 0, 0] = 1.0  # (0,0) has no cell
        _replace(f["demos/a"], "tactile", x)
    problems = _edit(good, f_)
    assert len(problems) == 1 and "expected 0 at cells the layout marks as missing" in problems[0]


def test_rule_fingertip_order(good):
    problems = _edit(good, lambda f: _replace(f["demos/a"], "fingertip_pos", f["demos/a/fingertip_pos"][()][:, ::-1]))
    assert len(problems) == 1 and "a/fingertip_pos: expected fingertips thumb -> little" in problems[0]


def test_fingertip_order_tolerates_small_overlaps_only():
    from dextag.data.validate import FINGER_ORDER_TOL, fingertips_in_order

    fp = np.zeros((4, 5, 3))
    fp[:, 1:, 1] = [0.03, 0.01, -0.01, -0.03]  # index..little 20 mm apart
    assert fingertips_in_order(fp)
    crossed = fp.copy()
    crossed[:, 2, 1] = 0.03 + FINGER_ORDER_TOL / 2  # middle 3 mm past the index: soft fingers squeezed together
    assert fingertips_in_order(crossed)
    crossed[:, 2, 1] = 0.03 + FINGER_ORDER_TOL * 1.5  # 9 mm past it: crossed (or swapped channels)
    assert not fingertips_in_order(crossed)
    assert not fingertips_in_order(fp, tol=-0.025)  # tol < 0 demands a minimum spacing


def test_rule_object_in_catalogue(good):
    problems = _edit(good, lambda f: f["demos/b"].attrs.__setitem__("object", "banana"))
    assert len(problems) == 1 and "b/@object: expected an object of the catalogue" in problems[0]


def test_rule_phase_labels(good):
    problems = _edit(good, lambda f: _replace(f["demos/a"], "phase", np.full(20, 9, np.int8)))
    assert len(problems) == 1 and "a/phase: expected labels in 0..5" in problems[0]


def test_all_failures_listed(good):
    def f_(f):
        _replace(f["demos/a"], "object_pos", np.zeros((20, 2)))
        f["demos/b"].attrs["object"] = "banana"
        _replace(f["demos/b"], "wrist_quat", 2 * f["demos/b/wrist_quat"][()])
    problems = _edit(good, f_)
    assert len(problems) == 3


# --- the five CLI bad-file cases: exit 2, one line naming the file, nothing written ------------------
def _truncated(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _nan_fingertips(path):
    with h5py.File(path, "r+") as f:
        x = f["demos/a/fingertip_pos"][()]
        x[3, 2, 1] = np.nan
        _replace(f["demos/a"], "fingertip_pos", x)


def _non_monotonic(path):
    with h5py.File(path, "r+") as f:
        _replace(f["demos/a"], "t", f["demos/a/t"][()][::-1].copy())


def _wrong_tactile(path):
    with h5py.File(path, "r+") as f:
        _replace(f["demos/a"], "tactile", np.zeros((20, 32, 24), np.float32))


def _not_hdf5(path):
    path.write_text("t,x\n0,1\n")


@pytest.mark.parametrize("breaker", [_truncated, _nan_fingertips, _non_monotonic, _wrong_tactile, _not_hdf5])
def test_cli_bad_files_exit_2_one_line(tmp_path, capsys, breaker):
    path = write_dataset(tmp_path / "f.h5", [example_demo("a", T=20)])
    breaker(path)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["data", "validate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "Traceback" not in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_cli_subprocess_no_traceback(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 50)
    proc = subprocess.run([sys.executable, "-m", "dextag.cli", "data", "validate", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and str(bad) in proc.stderr
