import h5py
import numpy as np
import pytest

from dextag.data.demo import FIELDS
from dextag.data.fixtures import example_demo
from dextag.data.store import append_demos, open_dataset, write_dataset
from dextag.errors import DextagError, ValidationError


def _assert_same(a, b):
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert x.tobytes() == y.tobytes(), name  # bit-exact, NaNs included
    assert (a.demo_id, a.object, a.fps, a.source) == (b.demo_id, b.object, b.fps, b.source)
    assert a.extras.keys() == b.extras.keys()
    for k in a.extras:
        assert a.extras[k].dtype == b.extras[k].dtype and a.extras[k].tobytes() == b.extras[k].tobytes()


def test_roundtrip_bit_exact(tmp_path):
    demos = [example_demo("a", T=30, seed=1), example_demo("b", T=17, seed=2, object="hammer", tactile=False)]
    demos[0].hand_qpos = np.random.default_rng(0).normal(size=(30, 20))
    bg = np.random.default_rng(3).uniform(0, 1, (24, 32)).astype(np.float32)
    path = write_dataset(tmp_path / "d.h5", demos, background=bg, calibration={"n_maps": 4})
    ds = open_dataset(path)
    assert ds.demo_ids == ["a", "b"] and len(ds) == 2
    assert ds.background.tobytes() == bg.tobytes() and ds.calibration["n_maps"] == 4
    assert set(ds.catalogue) == {"pen", "hammer"}
    for want, got in zip(demos, ds):
        _assert_same(want, got)
    assert ds.info("a")["num_frames"] == 30


def test_append_and_duplicate(tmp_path):
    path = write_dataset(tmp_path / "d.h5", [example_demo("a")])
    append_demos(path, [example_demo("b", object="cup")])
    ds = open_dataset(path)
    assert ds.demo_ids == ["a", "b"] and "cup" in ds.catalogue
    before = path.read_bytes()
    with pytest.raises(ValidationError, match="duplicate"):
        append_demos(path, [example_demo("a")])
    assert path.read_bytes() == before  # nothing half-written


def test_bad_demo_writes_nothing(tmp_path):
    demo = example_demo()
    demo.wrist_pos[3, 0] = np.nan
    with pytest.raises(ValidationError, match="wrist_pos"):
        write_dataset(tmp_path / "d.h5", [demo])
    assert list(tmp_path.iterdir()) == []


def test_lazy_load_unknown_id_and_not_hdf5(tmp_path):
    path = write_dataset(tmp_path / "d.h5", [example_demo("a")])
    with pytest.raises(DextagError, match="a demo id"):
        open_dataset(path).load("zzz")
    junk = tmp_path / "x.h5"
    junk.write_text("hello")
    with pytest.raises(DextagError, match="HDF5"):
        open_dataset(junk)


def test_schema_layout_on_disk(tmp_path):
    path = write_dataset(tmp_path / "d.h5", [example_demo("a")])
    with h5py.File(path) as f:
        assert f.attrs["schema_version"] == 1 and f.attrs["format"] == "dextag-demos"
        assert f["demos/a"].attrs["object"] == "pen"
        assert f["demos/a/tactile"].shape[1:] == (24, 32)


def test_writer_reports_bad_python_values(tmp_path):
    demo = example_demo()
    demo.fps = "fast"
    demo.wrist_pos = demo.wrist_pos.tolist()  # lists are accepted and converted
    demo.extras["note"] = np.array(["text"])
    demo.object_pos = [[0.0, 0.0, 0.0], [1.0]]  # ragged
    with pytest.raises(ValidationError) as err:
        write_dataset(tmp_path / "d.h5", [demo])
    text = str(err.value)
    assert "@fps: expected a positive number" in text and "extras/note" in text and "wrist_pos" not in text
    assert "object_pos: expected shape (40,3), found list" in text
    assert list(tmp_path.iterdir()) == []
