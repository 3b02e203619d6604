"""The restricted unpickler: values survive, hostile globals are refused before anything runs."""

import os
import pickle

import numpy as np
import pytest
import torch

from dextag.cli import main as dextag_main
from dextag.data import safe_pickle
from dextag.data.oakink2_fixtures import write_malicious_pickle
from dextag.errors import DextagError


class _System:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("protocol", [2, 4, 5])
def test_numpy_and_torch_values_round_trip_exactly(protocol):
    t = torch.arange(24, dtype=torch.float64).reshape(2, 3, 4) / 7
    data = {"a": np.eye(3, dtype=np.float32), "s": np.float32(1.5), "n": [1, (2, 3), {"k": None}],
            "t": t, "view": t[:, 1, ::2], "transposed": t[0].t(), "long": torch.arange(5),
            "half": torch.tensor([0.5, -2.0]).half(), "bool": torch.tensor([True, False]),
            "bf16": torch.tensor([1.5, -2.25]).bfloat16(), "set": {1, 2}}
    out = safe_pickle.loads(pickle.dumps(data, protocol=protocol))
    np.testing.assert_array_equal(out["a"], data["a"])
    assert out["s"] == np.float32(1.5) and out["n"] == data["n"] and out["set"] == {1, 2}
    for key in ("t", "view", "transposed", "long", "half", "bool"):
        assert isinstance(out[key], np.ndarray)
        np.testing.assert_array_equal(out[key], data[key].numpy())
        assert out[key].dtype == data[key].numpy().dtype
    np.testing.assert_array_equal(out["bf16"], np.array([1.5, -2.25], np.float32))


def test_os_system_reduce_is_refused_and_never_runs(tmp_path):
    marker = tmp_path / "ran"
    blob = pickle.dumps({"x": [np.zeros(2), _System(marker)]})
    with pytest.raises(DextagError, match=r"refused to unpickle global posix\.system|refused to unpickle global os\.system"):
        safe_pickle.loads(blob, where="evil.pkl")
    assert not marker.exists()


def test_hostile_pickle_inside_a_tensor_storage_is_refused(tmp_path):
    """torch's own _load_from_bytes would torch.load(weights_only=False) these bytes; ours refuses them."""
    marker = tmp_path / "ran"
    inner = pickle.dumps(_System(marker))
    import torch.storage  # noqa: F401  (only to name the global in the outer pickle)

    class _Tensor:
        def __reduce__(self):
            return (torch.storage._load_from_bytes, (inner,))

    with pytest.raises(DextagError, match="refused"):
        safe_pickle.loads(pickle.dumps({"t": _Tensor()}))
    assert not marker.exists()


@pytest.mark.parametrize("module,name", [("builtins", "eval"), ("builtins", "getattr"), ("subprocess", "Popen"),
                                         ("torch", "load"), ("numpy", "load"), ("torch._utils", "_rebuild_parameter")])
def test_other_globals_are_refused(module, name):
    blob = b"\x80\x02c" + f"{module}\n{name}\n".encode() + b")R."
    with pytest.raises(DextagError, match=f"refused to unpickle global {module}.{name}"):
        safe_pickle.loads(blob)


def test_truncated_and_non_pickle_files_give_one_line_errors(tmp_path):
    good = pickle.dumps({"a": np.arange(10)})
    for i, blob in enumerate([good[: len(good) // 2], b"not a pickle", b""]):
        path = tmp_path / f"{i}.pkl"
        path.write_bytes(blob)
        with pytest.raises(DextagError) as err:
            safe_pickle.load(path)
        assert str(path) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(DextagError, match="no such file|readable"):
        safe_pickle.load(tmp_path / "missing.pkl")


def test_import_command_on_a_hostile_annotation_exits_2_and_runs_nothing(tmp_path, capsys):
    from dextag.data.oakink2_fixtures import write_fixture

    root = tmp_path / "oakink2"
    write_fixture(root, per_category={"cup": 1}, seconds=0.3, seed=1)
    (pkl,) = (root / "anno_preview").glob("*.pkl")
    marker = tmp_path / "ran"
    write_malicious_pickle(pkl, marker)  # replace the real annotation with a hostile one
    out = tmp_path / "out.h5"
    code = dextag_main(["data", "import", "--format", "oakink2", "--root", str(root), "--out", str(out),
                        "--objects", "builtin"])
    err = capsys.readouterr().err
    assert code == 2
    assert "refused to unpickle global" in err and "Traceback" not in err
    assert len([line for line in err.splitlines() if line.startswith("error:")]) == 1
    assert not marker.exists()
    assert not out.exists()


def test_fuzzed_pickles_give_a_value_or_a_clean_error():
    """Bit flips and truncations of a real annotation-like pickle: never another exception, never a run."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    blob = pickle.dumps({"mocap_frame_id_list": [1, 2], "raw_mano": {1: {"rh__tsl": torch.zeros(1, 3)}},
                         "obj_transf": {"O": {1: np.eye(4, dtype=np.float32)}}}, protocol=4)

    @settings(max_examples=60, deadline=None)
    @given(st.integers(0, len(blob) - 1), st.integers(0, 255), st.integers(1, len(blob)))
    def check(pos, value, cut):
        data = bytearray(blob)
        data[pos] = value
        try:
            safe_pickle.loads(bytes(data[:cut]))
        except DextagError as err:
            assert "\n" not in str(err)

    check()
