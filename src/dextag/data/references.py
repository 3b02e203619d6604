"""The check of a reference file before training starts: a dataset whose demos are all retargeted (finite
`hand_qpos`, `arm_qpos`); every demo is read through the store, which applies the schema (NaN, shapes, dtypes)."""

from __future__ import annotations

from pathlib import Path

from dextag.data.store import open_dataset
from dextag.errors import DextagError


def check_references(path: str | Path, flag: str = "--refs") -> int:
    """The number of references in `path`; `DextagError` (one line naming the file and demo) otherwise."""
    if not path:
        raise DextagError(f"{flag}: expected a reference HDF5 file (retargeted demos), found nothing")
    ds = open_dataset(path)
    if len(ds) == 0:
        raise DextagError(f"{path}: expected at least one reference demo, found none")
    for demo_id in ds.demo_ids:
        demo = ds.load(demo_id)
        if not demo.is_reference:
            raise DextagError(f"{path}:{demo_id}: expected a retargeted demo (hand_qpos and arm_qpos; run "
                              f"`dextag retarget`), found none")
    return len(ds)
