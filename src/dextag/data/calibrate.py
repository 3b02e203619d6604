"""Tactile background calibration (paper §Tactile background calibration).

From no-object calibration maps (the demonstrator holds representative poses, e.g. a half-closed fist):
background = pixelwise max over all maps, cells the layout marks as missing ignored (-> 0);
corrected frame = max(raw - background, 0), 0 at missing cells.
"""

from __future__ import annotations


import numpy as np

from dextag.data.recording import read_recording
from dextag.data.store import open_dataset
from dextag.errors import DextagError
from dextag.utils.memory_budget import check_allocation


def background(maps: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Pixelwise max of `maps` (K,24,32) over K, NaN/masked ignored; missing cells (`valid` False) -> 0.

    Returns (24,32) float32 in the maps' units. A cell with no finite reading in any map -> 0.
    """
    maps = np.asarray(maps, dtype=np.float32)
    if maps.ndim != 3 or maps.shape[1:] != valid.shape or maps.shape[0] == 0:
        raise ValueError(f"expected calibration maps (K>=1,{valid.shape[0]},{valid.shape[1]}), found {maps.shape}")
    finite = np.where(np.isfinite(maps), np.maximum(maps, 0.0), -np.inf).max(axis=0)  # dead cells (-1) -> 0
    return np.where(valid & np.isfinite(finite), finite, 0.0).astype(np.float32)


def correct(raw: np.ndarray, bg: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """max(raw - bg, 0) for maps (...,24,32); NaN (masked) -> 0, and cells outside `valid` -> 0. float32."""
    out = np.maximum(np.asarray(raw, np.float32) - np.asarray(bg, np.float32), 0.0)
    out = np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)
    if valid is not None:
        out = np.where(valid, out, 0.0)
    return out.astype(np.float32)


def calibration_maps(paths, fmt: str = "auto", value_range: tuple[float, float] | None = None) -> np.ndarray:
    """Stack the tactile frames (K,24,32) of calibration recordings (.jsonl/.mcap, kind "calibration")
    or of `.npy` arrays (K,24,32). Raises `DextagError` for anything else, and (with `value_range`, the sensor's)
    for a file with readings outside the sensor range, which would make a background no demo can be corrected by."""
    stacks = []
    for path in map(str, paths):
        if path.endswith(".npy"):
            try:
                maps = np.load(path, allow_pickle=False, mmap_mode="r")
                check_allocation(maps.nbytes * 2, path, "calibration maps")
                maps = np.asarray(maps)
            except (OSError, ValueError) as err:
                raise DextagError(f"{path}: expected a .npy array of maps (K,24,32), found {err}") from None
            if maps.ndim == 2:
                maps = maps[None]
        else:
            rec = read_recording(path, fmt)
            if rec.kind != "calibration":
                raise DextagError(f"{path}:/header/kind: expected 'calibration' (no-object recording), found {rec.kind!r}")
            maps = rec.tactile
        if maps.ndim != 3 or maps.shape[1:] != (24, 32) or len(maps) == 0 or maps.dtype.kind != "f":
            raise DextagError(f"{path}: expected calibration maps (K>=1,24,32) float, found {maps.shape} {maps.dtype}")
        if value_range is not None:
            finite = maps[np.isfinite(maps)]
            lo, hi = value_range
            if finite.size and (finite.max() > hi or finite.min() < min(lo, -1.0)):  # dead cells read -1
                raise DextagError(f"{path}: expected calibration readings in the sensor range [{lo:g}, {hi:g}], "
                                  f"found [{finite.min():.4g}, {finite.max():.4g}]")
        stacks.append(maps.astype(np.float32))
    if not stacks:
        raise DextagError("calibrate: expected at least one calibration recording, found none")
    return np.concatenate(stacks)


def load_background(path) -> np.ndarray:
    """A background map (24,32) float32 from a `.npy` file or from a dataset's /calibration/background."""
    path = str(path)
    if path.endswith(".npy"):
        try:
            bg = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as err:
            raise DextagError(f"{path}: expected a .npy background map (24,32), found {err}") from None
    else:
        bg = open_dataset(path).background
        if bg is None:
            raise DextagError(f"{path}:/calibration/background: expected a background map, found none")
    if bg.shape != (24, 32) or bg.dtype.kind != "f" or not np.isfinite(bg).all():
        raise DextagError(f"{path}: expected a finite (24,32) background map, found {bg.shape} {bg.dtype}")
    return bg.astype(np.float32)
