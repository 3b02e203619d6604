"""Opening a dataset file: `open_h5` (one-line `DextagError`s for a missing, foreign or damaged file), `read_attrs`,
and `H5_ERRORS`, what h5py raises on damaged content. Shared by the store (`data.store`) and the validator
(`data.validate`), which reads a file without trusting it.
"""

from __future__ import annotations

from pathlib import Path

import h5py

from dextag.errors import DextagError
from dextag.utils.memory_budget import check_allocation

H5_ERRORS = (OSError, KeyError, ValueError, TypeError, RuntimeError, IndexError, AttributeError)


def read_attrs(obj) -> dict:
    """The attributes of an h5py file, group or dataset as a dict (bytes decoded)."""
    out = {}
    for key in obj.attrs:
        value = obj.attrs[key]
        out[key] = value.decode() if isinstance(value, bytes) else value
    return out


def open_h5(path: str | Path) -> h5py.File:
    """The file opened read-only; `DextagError` (one line) when it is missing, not HDF5, or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise DextagError(f"{path}: expected an HDF5 dataset file, found {'a directory' if path.exists() else 'no such file'}")
    try:
        if not h5py.is_hdf5(path):
            raise DextagError(f"{path}: expected an HDF5 dataset file, found another file type")
        return h5py.File(path, "r")
    except H5_ERRORS as err:
        detail = (str(err).splitlines() or [type(err).__name__])[0].replace("Unable to synchronously open file", "")
        raise DextagError(f"{path}: expected a readable HDF5 file, found a damaged or truncated one "
                          f"[{detail.strip(' ()')[:60]}]") from None


def declared_bytes(obj) -> int:
    """Bytes that reading an h5py dataset (or every dataset of a group, recursively) would allocate."""
    if isinstance(obj, h5py.Dataset):
        return int(obj.size) * obj.dtype.itemsize
    if isinstance(obj, h5py.Group):
        return sum(declared_bytes(obj[k]) for k in obj.keys())
    return 0


def check_declared(obj, where: str) -> None:
    """`DextagError` when the dataset(s) of `obj` declare more data than the memory budget, before any read."""
    check_allocation(declared_bytes(obj), where, "declared datasets")
