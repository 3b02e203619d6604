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
  replacements, which load the storage with `torch.load(..., weights_only=True)` (torch's own
  restricted unpickler) and return the tensor as a **numpy array**. So everything this module returns
  is numpy arrays and builtins, whatever the file used.

Every other global is refused with a one-line `DextagError` naming the file and the global.
"""

from __future__ import annotations

import io
import os
import pickle
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np

from dextag.errors import DextagError


def _storage_from_bytes(data: bytes):
    """Stand-in for `torch.storage._load_from_bytes`: the same bytes, read by torch's safe loader."""
    import torch

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # TypedStorage deprecation: we only read it
        return torch.load(io.BytesIO(data), weights_only=True)


def _tensor_as_numpy(storage, storage_offset, size, stride, requires_grad=False, backward_hooks=None, *rest):
    """Stand-in for `torch._utils._rebuild_tensor_v2`: rebuild the view, return it as a numpy array."""
    import torch

    if backward_hooks:
        raise pickle.UnpicklingError("tensor with backward hooks")
    if not isinstance(storage, torch.TypedStorage):
        raise pickle.UnpicklingError(f"tensor storage of type {type(storage).__name__}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        tensor = torch.empty((0,), dtype=storage.dtype)
        tensor.set_(storage._untyped_storage, storage_offset, tuple(size), tuple(stride))
    return tensor.detach().clone().numpy()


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
        table[(f"numpy._core.{sub}", name)] = table[(f"numpy.core.{sub}", name)] = func
    return table


def _allowed_globals() -> dict[tuple[str, str], Callable[..., Any]]:
    import _codecs
    import collections

    table = {("builtins", n): getattr(__import__("builtins"), n)
             for n in ("set", "frozenset", "complex", "bytearray", "slice", "range")}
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
