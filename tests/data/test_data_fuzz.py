"""Hypothesis fuzzing: damaged recordings and datasets give a clean `DextagError`, never a crash."""

import json
import os

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dextag.data.importers.wuji_glove import import_recording
from dextag.data.recording_gen import GenConfig, generate_streams, write_recording
from dextag.data.store import write_dataset
from dextag.data.fixtures import example_demo
from dextag.data.validate import check_demo, validate_file
from dextag.data.store import _canonical, _demo_attrs
from dextag.errors import DextagError

FUZZ = settings(max_examples=int(os.environ.get("DEXTAG_FUZZ_EXAMPLES", 30)), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzzrec")
    s = generate_streams(5, GenConfig(duration=0.6, rates={"tactile": 20.0, "fingertips": 30.0, "tracker": 30.0, "object": 15.0}))
    return {fmt: write_recording(d / f"r.{fmt}", s, fmt) for fmt in ("jsonl", "mcap")}


@pytest.fixture(scope="module")
def dataset_bytes(tmp_path_factory):
    path = write_dataset(tmp_path_factory.mktemp("fuzzh5") / "d.h5", [example_demo("a", T=8), example_demo("b", T=6)])
    return path


def _import_is_clean(path):
    """Import either succeeds (and the demos pass or fail validation cleanly) or raises DextagError."""
    try:
        demos = import_recording(path)
    except DextagError as err:
        assert str(err) and "\n" not in str(err)
        return
    for d in demos:
        check_demo(_canonical(d), _demo_attrs(d), f"{path}:{d.demo_id}")


def _damage(data: bytes, cut: float, flips: list[tuple[float, int]]) -> bytes:
    buf = bytearray(data[: max(1, int(len(data) * cut))])
    for pos, bit in flips:
        buf[int(pos * (len(buf) - 1))] ^= 1 << bit
    return bytes(buf)


damage = dict(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0, 1), st.integers(0, 7)), max_size=6))


@FUZZ
@given(fmt=st.sampled_from(["jsonl", "mcap"]), **damage)
def test_importer_truncation_and_bit_flips(tmp_path, recordings, fmt, cut, flips):
    path = tmp_path / f"f.{fmt}"
    path.write_bytes(_damage(recordings[fmt].read_bytes(), cut, flips))
    _import_is_clean(path)


junk = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True),
                 st.text(max_size=5), st.lists(st.floats(allow_nan=True), max_size=6),
                 st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@FUZZ
@given(line=st.integers(0, 40), key=st.sampled_from(["stamp", "pos", "quat_xyzw", "confidence", "lost", "data_f32le_b64",
                                                     "value", "topic", "schema", "demo_id", "object", "devices", "kind"]),
       value=junk)
def test_importer_wrong_types(tmp_path, recordings, line, key, value):
    lines = recordings["jsonl"].read_text().splitlines()
    k = line % len(lines)
    msg = json.loads(lines[k])
    msg[key] = value
    lines[k] = json.dumps(msg)
    path = tmp_path / "f.jsonl"
    path.write_text("\n".join(lines))
    _import_is_clean(path)


@FUZZ
@given(**damage)
def test_validator_truncation_and_bit_flips(tmp_path, dataset_bytes, cut, flips):
    path = tmp_path / "d.h5"
    path.write_bytes(_damage(dataset_bytes.read_bytes(), cut, flips))
    problems = validate_file(str(path))  # never raises
    assert all(isinstance(p, str) and str(path) in p for p in problems)
    if cut < 0.5:
        assert problems


@FUZZ
@given(field=st.sampled_from(["t", "wrist_pos", "tactile", "tactile_raw", "phase", "object_quat", "fingertip_pos"]),
       kind=st.sampled_from(["string", "int", "scalar", "group", "attr_fps", "attr_object", "empty"]))
def test_validator_wrong_types(tmp_path, dataset_bytes, field, kind):
    path = tmp_path / "d.h5"
    path.write_bytes(dataset_bytes.read_bytes())
    with h5py.File(path, "r+") as f:
        g = f["demos/a"]
        if kind == "attr_fps":
            g.attrs["fps"] = "fast"
        elif kind == "attr_object":
            g.attrs["object"] = np.int64(3)
        else:
            del g[field]
            if kind == "string":
                g.create_dataset(field, data="not an array")
            elif kind == "int":
                g.create_dataset(field, data=np.ones((8, 3), np.int32))
            elif kind == "scalar":
                g.create_dataset(field, data=1.0)
            elif kind == "group":
                g.create_group(field)
            elif kind == "empty":
                g.create_dataset(field, shape=(0,), dtype="f8")
    problems = validate_file(str(path))
    assert problems and all(p.startswith(f"{path}:") and "\n" not in p for p in problems)


@FUZZ
@given(field=st.sampled_from(["t", "wrist_pos", "wrist_quat", "fingertip_pos", "tactile", "tactile_raw", "object_pos",
                              "phase", "hand_qpos", "fps", "object", "demo_id", "source"]),
       value=st.one_of(junk, st.integers(0, 3).map(lambda n: np.zeros((n, 3))),
                       st.sampled_from([np.full((8, 3), np.nan), np.zeros((8, 24, 32), np.int64), np.array(["a"] * 8)])))
def test_writer_wrong_python_values(tmp_path, field, value):
    demo = example_demo("a", T=8)
    setattr(demo, field, value)
    (tmp_path / "w.h5").unlink(missing_ok=True)  # tmp_path is shared by the examples
    try:
        write_dataset(tmp_path / "w.h5", [demo])
    except DextagError as err:
        assert all(line.startswith(str(tmp_path / "w.h5")) for line in str(err).splitlines())
        assert not (tmp_path / "w.h5").exists()
    else:
        assert validate_file(str(tmp_path / "w.h5")) == []
