"""A restricted unpickler for data files we did not write (OakInk2 `anno_preview/*.pkl`).

Plain `pickle.load` runs whatever a file names (`os.system`, `subprocess.Popen`, …). This loader
resolves globals only from an explicit allow-list, so a hostile pickle fails *before* any of its
code runs:

- builtins that only build plain values (`set`, `frozenset`, `complex`, `bytearray`, `slice`, `range`),
  `collections.OrderedDict`, and `_codecs.encode` (protocol-2 pickles use it to carry bytes);
- the numpy array / dtype / scalar reconstructors (both the `numpy.core` and `numpy._core` spellings);
- torch tensors, which the OakInk2 toolkit stores in `raw_mano` / `raw_smplx`. Their pickled form calls
  `torch._utils._rebuild_tensor_v2(torch.storage._load_from_bytes(b), …)`, and torch's own
  `_load_from_bytes` calls `torch.load(..., weights_only=False)`, which would run arbitrary code
  again. We therefore never hand out those torch functions: the two names are mapped to *our*
  replacements, which parse the storage bytes themselves (torch's legacy storage layout; the inner
  pickles may only name `torch.<Type>Storage`) and return the tensor as a **numpy array**, without
  importing torch. (torch's own `weights_only=True` loader would also be safe, but costs ~1 ms per
  tensor: ~45 s per real sequence.) So everything this module returns is numpy arrays and builtins.

Every other global is refused with a one-line `DextagError` naming the file and the global.
"""

from __future__ import annotations

import _compat_pickle
import io
import os
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from dextag.errors import DextagError
from dextag.utils.memory_budget import human, memory_budget


# torch's legacy storage format (what `torch.storage._load_from_bytes` reads): five pickles (magic number,
# protocol version, sys info, the storage as a persistent id, the storage keys), then per key an int64
# element count and the raw little-endian data.
_TORCH_MAGIC = 0x1950A86A20F9469CFC6C
_STORAGE_DTYPES = {
    "DoubleStorage": np.float64, "FloatStorage": np.float32, "HalfStorage": np.float16, "LongStorage": np.int64,
    "IntStorage": np.int32, "ShortStorage": np.int16, "CharStorage": np.int8, "ByteStorage": np.uint8,
    "BoolStorage": np.bool_, "BFloat16Storage": "bfloat16",
}


@dataclass
class _Storage:
    """A tensor storage read without torch: a flat numpy array."""

    data: np.ndarray


class _StorageUnpickler(pickle.Unpickler):
    """Reads the inner pickles of a serialized storage: only `torch.<Type>Storage` names, as dtype tags."""

    def find_class(self, module: str, name: str):
        if module == "torch" and name in _STORAGE_DTYPES:
            return ("dtype", name)
        raise RefusedGlobal(f"{module}.{name}")

    def persistent_load(self, pid):
        if (isinstance(pid, tuple) and len(pid) in (5, 6) and pid[0] == "storage" and isinstance(pid[1], tuple)
                and (len(pid) == 5 or pid[5] is None)):
            return ("storage", pid[1][1], str(pid[2]), int(pid[4]))
        raise pickle.UnpicklingError(f"unsupported storage id {str(pid):.60}")


def _storage_from_bytes(data: bytes) -> _Storage:
    """Stand-in for `torch.storage._load_from_bytes` (which would call torch.load(weights_only=False)):
    parse the legacy storage format ourselves; no torch, no code from the file."""
    f = io.BytesIO(data)
    unpickler = _StorageUnpickler(f)
    if unpickler.load() != _TORCH_MAGIC:
        raise pickle.UnpicklingError("tensor storage: bad magic number")
    unpickler.load()  # protocol version
    sys_info = unpickler.load()
    if isinstance(sys_info, dict) and sys_info.get("little_endian") is False:
        raise pickle.UnpicklingError("tensor storage: big-endian data")
    ref = unpickler.load()
    keys = unpickler.load()
    if not (isinstance(ref, tuple) and ref[0] == "storage" and keys == [ref[2]]):
        raise pickle.UnpicklingError("tensor storage: expected exactly one storage")
    numel = int(np.frombuffer(f.read(8), "<i8")[0])
    if numel != ref[3] or numel < 0:
        raise pickle.UnpicklingError("tensor storage: size mismatch")
    kind = _STORAGE_DTYPES[ref[1]]
    if kind == "bfloat16":  # numpy has no bfloat16: widen to float32 exactly
        raw = np.frombuffer(f.read(2 * numel), "<u2")
        return _Storage((raw.astype(np.uint32) << 16).view(np.float32))
    dtype = np.dtype(kind).newbyteorder("<")
    buf = f.read(dtype.itemsize * numel)
    if len(buf) != dtype.itemsize * numel:
        raise pickle.UnpicklingError("tensor storage: truncated data")
    return _Storage(np.frombuffer(buf, dtype).astype(dtype.newbyteorder("=")))


def _tensor_as_numpy(storage, storage_offset, size, stride, requires_grad=False, backward_hooks=None, *rest):
    """Stand-in for `torch._utils._rebuild_tensor_v2`: the strided view of the storage, as a numpy array.

    The view must lie inside the storage and must not overlap itself (stride 0 or interleaved strides would make
    the copy larger than the file: a few hundred bytes could declare gigabytes)."""
    if not isinstance(storage, _Storage):
        raise pickle.UnpicklingError(f"tensor storage of type {type(storage).__name__}")
    if backward_hooks:
        raise pickle.UnpicklingError("tensor with backward hooks")
    size, stride, offset = tuple(int(s) for s in size), tuple(int(s) for s in stride), int(storage_offset)
    data = storage.data
    if len(size) != len(stride) or min(size, default=0) < 0 or offset < 0:
        raise pickle.UnpicklingError(f"tensor view size {size} stride {stride} offset {offset}")
    numel = int(np.prod(size, dtype=np.int64)) if size else 1
    if numel > 0:
        if min(stride, default=1) < 0:
            raise pickle.UnpicklingError("tensor view with a negative stride")
        last = offset + sum((n - 1) * st for n, st in zip(size, stride))
        if last >= len(data):  # 0-d tensors included: their one element is data[offset]
            raise pickle.UnpicklingError("tensor view outside its storage")
        extent = 1  # no overlap: each dim's stride at least the extent of the faster dims (size-1 dims free)
        for n, st in sorted(((n, st) for n, st in zip(size, stride) if n > 1), key=lambda x: x[1]):
            if st < extent:
                raise pickle.UnpicklingError(f"tensor view overlapping itself (size {size}, stride {stride})")
            extent = st * n
    flat = data[offset:]
    return np.lib.stride_tricks.as_strided(flat, size, [st * data.itemsize for st in stride]).copy()


MAX_ELEMENTS = 1_000_000
"""Most elements a `set`/`frozenset`/`bytearray`/`range` of a pickle may hold (the constructor's argument can
be tiny while the result is not: `frozenset(range(3e7))` is 66 bytes)."""


def _bounded(make: Callable[..., Any]) -> Callable[..., Any]:
    def build(*args):
        arg = args[0] if args else None
        if make is range:
            n = len(range(*args))
        elif isinstance(arg, range) or (isinstance(arg, int) and not isinstance(arg, bool)):
            n = len(arg) if isinstance(arg, range) else arg  # bytearray(n): n zero bytes
        else:
            n = 0  # an iterable the pickle itself holds: bounded by the file's size
        if n > MAX_ELEMENTS:
            raise pickle.UnpicklingError(f"{make.__name__} of {n} elements (at most {MAX_ELEMENTS})")
        return make(*args)
    build.__name__ = make.__name__
    return build


def _bounded_array(make: Callable[..., Any]) -> Callable[..., Any]:
    """numpy's `_reconstruct(cls, shape, dtype)` allocates the declared shape: check it against the budget."""
    def build(*args, **kwargs):
        shape, dtype = _shape_dtype(make, args, kwargs)
        try:
            dims = (int(shape),) if np.ndim(shape) == 0 else tuple(int(d) for d in shape)
            nbytes = float(np.prod([float(d) for d in dims])) * np.dtype(dtype if dtype is not None else float).itemsize
        except (TypeError, ValueError) as err:
            raise pickle.UnpicklingError(f"array of shape {shape!r:.40} dtype {dtype!r:.40}: {err}") from None
        if nbytes > memory_budget():
            raise pickle.UnpicklingError(f"array of shape {dims} ({human(nbytes)}, over the memory budget "
                                         f"{human(memory_budget())})")
        return make(*args, **kwargs)
    return build


def _shape_dtype(make, args, kwargs):
    return (args[1] if len(args) > 1 else ()), (args[2] if len(args) > 2 else None)  # _reconstruct(cls, shape, dtype)


def _numpy_globals() -> dict[tuple[str, str], Callable[..., Any]]:
    """numpy's reconstructors, under both the numpy>=2 (`numpy._core`) and numpy<2 (`numpy.core`) names."""
    import importlib

    table: dict[tuple[str, str], Callable[..., Any]] = {("numpy", "ndarray"): np.ndarray, ("numpy", "dtype"): np.dtype}
    for sub, name in (("multiarray", "_reconstruct"), ("multiarray", "scalar"), ("numeric", "_frombuffer")):
        for core in ("numpy._core", "numpy.core"):
            try:
                func = getattr(importlib.import_module(f"{core}.{sub}"), name)
                break
            except (ImportError, AttributeError):
                continue
        else:
            continue
        func = _bounded_array(func) if name == "_reconstruct" else func
        table[(f"numpy._core.{sub}", name)] = table[(f"numpy.core.{sub}", name)] = func
    return table


def _allowed_globals() -> dict[tuple[str, str], Callable[..., Any]]:
    import _codecs
    import collections

    table = {("builtins", n): getattr(__import__("builtins"), n) for n in ("complex", "slice")}
    table.update({("builtins", n): _bounded(getattr(__import__("builtins"), n))
                  for n in ("set", "frozenset", "bytearray", "range")})
    table[("collections", "OrderedDict")] = collections.OrderedDict
    table[("_codecs", "encode")] = _codecs.encode
    table.update(_numpy_globals())
    table[("torch.storage", "_load_from_bytes")] = _storage_from_bytes
    table[("torch._utils", "_rebuild_tensor_v2")] = _tensor_as_numpy
    return table


ALLOWED_GLOBALS = _allowed_globals()
"""(module, name) -> the callable the unpickler may use. Everything else is refused."""


class RefusedGlobal(pickle.UnpicklingError):
    """The pickle named a global outside `ALLOWED_GLOBALS`."""


class RestrictedUnpickler(pickle.Unpickler):
    """`pickle.Unpickler` whose `find_class` only resolves `ALLOWED_GLOBALS`; persistent ids are refused."""

    def find_class(self, module: str, name: str):
        # python-2 names (`__builtin__.set` in protocol <= 2), mapped as pickle's own find_class does;
        # the result must still be on the allow-list
        module, name = _compat_pickle.NAME_MAPPING.get((module, name), (module, name))
        module = _compat_pickle.IMPORT_MAPPING.get(module, module)
        try:
            return ALLOWED_GLOBALS[(module, name)]
        except KeyError:
            raise RefusedGlobal(f"{module}.{name}") from None

    def persistent_load(self, pid):
        raise pickle.UnpicklingError(f"persistent id {pid!r}")


def loads(data: bytes, where: str = "<bytes>") -> Any:
    """Unpickle `data` with the allow-list. Raises `DextagError` (one line) on a refused or broken pickle."""
    try:
        return RestrictedUnpickler(io.BytesIO(data)).load()
    except RefusedGlobal as err:
        raise DextagError(
            f"{where}: refused to unpickle global {err}: only numpy arrays, builtins and torch tensors are "
            "allowed (not an OakInk2 annotation, or a malicious file); nothing was executed") from None
    except DextagError:
        raise
    except Exception as err:  # truncated, corrupt, or a bad argument to an allowed constructor
        raise DextagError(f"{where}: expected a pickle of numpy arrays and builtins, found an unreadable "
                          f"pickle ({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})") from None


def load(path: str | os.PathLike) -> Any:
    """Read and restricted-unpickle one file (see `loads`)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise DextagError(f"{path}: expected a readable pickle file, found {err.strerror or err}") from None
    return loads(data, where=str(path))
