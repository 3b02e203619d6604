"""Schema rules of a demo dataset. Every failure is one line `FILE:demo/field: expected …, found …`.

`check_demo` works on plain arrays (a `Demo` before writing, or a group read from a file), so the writer
and `dextag data validate` apply the same rules; `validate_file` lists every problem of a file (`read_raw` reads
it without trusting it).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from dextag.data.catalogue import check_catalogue
from dextag.data.demo import ATTRS, FIELDS, PHASES, QUAT_FIELDS, SCHEMA_VERSION
from dextag.data.h5 import H5_ERRORS, check_declared, open_h5, read_attrs
from dextag.errors import DextagError
from dextag.glove.layout import GloveLayout, load_layout

QUAT_NORM_TOL = 1e-3  # | |q| - 1 | allowed
FPS_REL_TOL = 1e-3  # |dt - 1/fps| <= FPS_REL_TOL / fps
# m: adjacent fingertips (index..little) may overlap sideways by this much on average (soft fingers squeezed
# together in a power grasp); swapped EMF channels reverse them by a whole finger spacing, ~18-20 mm
FINGER_ORDER_TOL = 0.006
FORMAT = "dextag-demos"


def _shape_str(shape) -> str:
    return "(" + ",".join(str(s) for s in shape) + ")"


def short(value: object, n: int = 60) -> str:
    """A one-line, bounded repr of a found value for error messages."""
    text = " ".join(repr(value).split())
    return text if len(text) <= n else text[: n - 3] + "..."


def _check_attrs(attrs: Mapping, where: str, catalogue: Mapping | None) -> list[str]:
    problems = []
    for key in ATTRS:
        if key not in attrs:
            problems.append(f"{where}/@{key}: expected an attribute, found none")
    obj, fps = attrs.get("object"), attrs.get("fps")
    for key in ("object", "source"):
        if key in attrs and not (isinstance(attrs[key], str) and attrs[key]):
            problems.append(f"{where}/@{key}: expected a non-empty string, found {short(attrs[key])}")
    if isinstance(obj, str) and obj and catalogue is not None and obj not in catalogue:
        problems.append(f"{where}/@object: expected an object of the catalogue ({', '.join(sorted(catalogue)) or 'empty'}), found {obj!r}")
    if "fps" in attrs and not (isinstance(fps, (int, float, np.number)) and not isinstance(fps, bool)
                               and np.isfinite(fps) and fps > 0):
        problems.append(f"{where}/@fps: expected a positive number, found {short(fps)}")
    if "schema_version" in attrs and attrs["schema_version"] != SCHEMA_VERSION:
        problems.append(f"{where}/@schema_version: expected {SCHEMA_VERSION}, found {short(attrs['schema_version'])}")
    return problems


def check_demo(arrays: Mapping[str, np.ndarray], attrs: Mapping, where: str,
               layout: GloveLayout | None = None, catalogue: Mapping | None = None) -> list[str]:
    """All rule violations of one demo. `where` = "FILE:demo_id"; `catalogue` None skips the object rule."""
    layout = layout or load_layout()
    problems = _check_attrs(attrs, where, catalogue)
    t = arrays.get("t")
    T = t.shape[0] if isinstance(t, np.ndarray) and t.ndim == 1 else None
    if T is not None and T < 2:
        problems.append(f"{where}/t: expected at least 2 frames, found {T}")
    good: dict[str, np.ndarray] = {}
    for name, (shape, dtype, required) in FIELDS.items():
        arr = arrays.get(name)
        if arr is None:
            if required:
                problems.append(f"{where}/{name}: expected a dataset {_shape_str(shape)} {dtype}, found none")
            continue
        want = tuple(T if s == "T" else s for s in shape)
        if not isinstance(arr, np.ndarray) or arr.shape != want or T is None:
            found = _shape_str(arr.shape) if isinstance(arr, np.ndarray) else type(arr).__name__
            problems.append(f"{where}/{name}: expected shape {_shape_str(shape).replace('T', str(T))}, found {found}")
            continue
        if arr.dtype != np.dtype(dtype):
            problems.append(f"{where}/{name}: expected dtype {dtype}, found {arr.dtype}")
            continue
        good[name] = arr
    for name, arr in good.items():
        if name in ("phase",):
            continue
        finite = np.isfinite(arr)
        if name == "tactile_raw":  # masked (NaN) cells are allowed only where the layout has no cell
            bad = ~finite & layout.valid
            if bad.any():
                k, r, c = np.argwhere(bad)[0]
                problems.append(f"{where}/{name}: expected finite values at existing cells, found {int(bad.sum())} "
                                f"non-finite (first: frame {k}, cell ({r},{c}))")
        elif not finite.all():
            first = np.argwhere(~finite)[0]
            problems.append(f"{where}/{name}: expected finite values, found {int((~finite).sum())} non-finite "
                            f"(first at {tuple(int(i) for i in first)})")
            continue
        if name in QUAT_FIELDS:
            err = np.abs(np.linalg.norm(arr, axis=-1) - 1.0)
            if np.nanmax(err) > QUAT_NORM_TOL:
                problems.append(f"{where}/{name}: expected unit quaternions (| |q|-1 | <= {QUAT_NORM_TOL}), "
                                f"found | |q|-1 | up to {np.nanmax(err):.3g}")
        if name in ("tactile_raw", "tactile"):
            lo, hi = layout.value_range
            vals = arr[finite]
            if vals.size and (vals.min() < lo or vals.max() > hi):
                problems.append(f"{where}/{name}: expected values in the sensor range [{lo:g}, {hi:g}] {layout.units}, "
                                f"found [{vals.min():.4g}, {vals.max():.4g}]")
        if name == "tactile" and np.any(arr[:, ~layout.valid] != 0):
            problems.append(f"{where}/{name}: expected 0 at cells the layout marks as missing, found nonzero values")
    if "t" in good and np.isfinite(good["t"]).all() and T and T >= 2:
        dt = np.diff(good["t"])
        if not (dt > 0).all():
            k = int(np.argmax(dt <= 0))
            problems.append(f"{where}/t: expected strictly increasing time, found t[{k + 1}]={good['t'][k + 1]:.6g} "
                            f"after t[{k}]={good['t'][k]:.6g}")
        else:
            fps = attrs.get("fps")
            if isinstance(fps, (int, float, np.number)) and fps > 0:
                dev = np.abs(dt - 1.0 / fps).max()
                if dev > FPS_REL_TOL / fps:
                    problems.append(f"{where}/t: expected steps of 1/fps = {1.0 / fps:.6g} s, found steps "
                                    f"{dt.min():.6g}..{dt.max():.6g} s")
    if "phase" in good:
        ph = good["phase"]
        if ph.size and (ph.min() < 0 or ph.max() >= len(PHASES)):
            problems.append(f"{where}/phase: expected labels in 0..{len(PHASES) - 1} ({', '.join(PHASES)}), "
                            f"found {int(ph.min())}..{int(ph.max())}")
    fp = good.get("fingertip_pos")
    if fp is not None and np.isfinite(fp).all() and not fingertips_in_order(fp):
        problems.append(f"{where}/fingertip_pos: expected fingertips thumb -> little (index..little at decreasing "
                        f"wrist-frame y, overlaps up to {FINGER_ORDER_TOL * 1000:g} mm), found mean y "
                        f"{np.round(fp[:, 1:, 1].mean(axis=0), 4).tolist()}")
    return problems


def fingertips_in_order(fingertip_pos: np.ndarray, tol: float = FINGER_ORDER_TOL) -> bool:
    """Index..little (T,5,3 wrist frame, thumb first) at decreasing mean y, each pair overlapping by < `tol` m."""
    lateral = np.asarray(fingertip_pos)[:, 1:, 1].mean(axis=0)  # mean +y (thumb side) of index, middle, ring, little
    return bool((np.diff(lateral) < tol).all())


def check_background(bg: object, where: str, layout: GloveLayout | None = None) -> list[str]:
    layout = layout or load_layout()
    if not isinstance(bg, np.ndarray) or bg.shape != layout.valid.shape or bg.dtype != np.float32:
        found = f"{_shape_str(bg.shape)} {bg.dtype}" if isinstance(bg, np.ndarray) else type(bg).__name__
        return [f"{where}: expected a (24,32) float32 map, found {found}"]
    lo, hi = layout.value_range
    if not np.isfinite(bg).all() or bg.min() < lo or bg.max() > hi:
        return [f"{where}: expected finite values in [{lo:g}, {hi:g}], found range [{np.nanmin(bg):.4g}, {np.nanmax(bg):.4g}]"]
    return []


@dataclass
class RawFile:
    """A dataset file read without trusting it (for validation): arrays and attrs per demo."""

    catalogue: dict | None
    background: np.ndarray | None
    demos: dict[str, tuple[dict[str, np.ndarray], dict]] = field(default_factory=dict)


def read_raw(path: str | Path, problems: list[str]) -> RawFile | None:
    """Read everything, appending one line per unreadable part to `problems`. None if not a dataset at all."""
    try:
        f = open_h5(path)
    except DextagError as err:
        problems.append(str(err))
        return None
    raw = RawFile(catalogue=None, background=None)
    with f:
        try:
            root = read_attrs(f)
            if root.get("format") != FORMAT:
                problems.append(f"{path}:/@format: expected {FORMAT!r}, found {root.get('format')!r}")
            if root.get("schema_version") != SCHEMA_VERSION:
                problems.append(f"{path}:/@schema_version: expected {SCHEMA_VERSION}, found {root.get('schema_version')!r}")
            try:
                raw.catalogue = json.loads(root.get("catalogue", "null"))
            except (TypeError, json.JSONDecodeError, RecursionError):
                raw.catalogue = None
            cat_problems = check_catalogue(raw.catalogue, f"{path}:/catalogue")
            if cat_problems:
                problems += cat_problems
                raw.catalogue = None
            if "calibration" in f and "background" in f["calibration"]:
                try:
                    check_declared(f["calibration/background"], f"{path}:/calibration/background")
                    raw.background = np.asarray(f["calibration/background"][()])
                except DextagError as err:
                    problems.append(str(err))
            if "demos" not in f or not isinstance(f["demos"], h5py.Group):
                problems.append(f"{path}:/demos: expected a group of demos, found none")
                return raw
            names = list(f["demos"].keys())
        except H5_ERRORS as err:
            problems.append(f"{path}:/: expected a readable dataset, found a damaged file ({type(err).__name__})")
            return raw
        for demo_id in names:
            try:
                g = f["demos"][demo_id]
                if not isinstance(g, h5py.Group):
                    problems.append(f"{path}:{demo_id}: expected a demo group, found a {type(g).__name__}")
                    continue
                try:
                    check_declared(g, f"{path}:{demo_id}")
                except DextagError as err:
                    problems.append(str(err))
                    continue
                problems += extras_problems(g, f"{path}:{demo_id}")
                arrays = {k: (np.asarray(g[k][()]) if isinstance(g[k], h5py.Dataset) else g[k])  # a Group is reported
                          for k in g.keys() if isinstance(g[k], h5py.Dataset) or k in FIELDS}
                raw.demos[demo_id] = (arrays, read_attrs(g))
            except H5_ERRORS as err:
                problems.append(f"{path}:{demo_id}: expected a readable demo group, found damaged data ({type(err).__name__})")
    return raw


def extras_problems(group: h5py.Group, where: str) -> list[str]:
    """`extras` of a demo group: a group of numeric datasets (anything else is one line each)."""
    if "extras" not in group:
        return []
    ex = group["extras"]
    if not isinstance(ex, h5py.Group):
        return [f"{where}/extras: expected a group of numeric datasets, found a {type(ex).__name__}"]
    return [f"{where}/extras/{k}: expected a numeric dataset, found "
            f"{ex[k].dtype if isinstance(ex[k], h5py.Dataset) else type(ex[k]).__name__}"
            for k in ex.keys() if not (isinstance(ex[k], h5py.Dataset) and ex[k].dtype.kind in "biuf")]


def validate_file(path: str, layout: GloveLayout | None = None) -> list[str]:
    """Every problem of an HDF5 dataset file; [] when it is valid. Never raises for bad content."""
    layout = layout or load_layout()
    problems: list[str] = []
    raw = read_raw(path, problems)
    if raw is None:
        return problems
    if raw.background is not None:
        problems += check_background(raw.background, f"{path}:/calibration/background", layout)
    for demo_id, (arrays, attrs) in raw.demos.items():
        problems += check_demo(arrays, attrs, f"{path}:{demo_id}", layout, raw.catalogue)
    return problems
