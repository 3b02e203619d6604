"""HDF5 store of many demos plus the background map and the object catalogue (`docs/data-format.md`).

Writes are atomic (temp file + rename) and validated first: a bad demo raises `ValidationError` and
nothing is written. Reads are lazy: `open_dataset` reads the index; `Dataset.load(id)` reads one demo.
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path

import h5py
import numpy as np

from dextag.data.catalogue import check_catalogue, default_catalogue
from dextag.data.demo import FIELDS, SCHEMA_VERSION, UNITS, Demo
from dextag.data.h5 import H5_ERRORS, check_declared, open_h5, read_attrs
from dextag.data.validate import FORMAT, check_background, check_demo, extras_problems, short
from dextag.errors import DextagError, ValidationError
from dextag.glove.layout import GloveLayout, load_layout
from dextag.utils.atomic import atomic_path

DEMO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")


# ----------------------------------------------------------------------------------------------- write
def canonical_arrays(demo: Demo) -> dict[str, np.ndarray]:
    """The demo's arrays in the schema dtypes (lossless for float32 -> float64; ints -> int8 phase)."""
    out = {}
    for name, value in demo.arrays().items():
        try:
            arr = np.asarray(value)
        except (ValueError, TypeError):  # ragged nested lists: reported by the shape rule
            out[name] = value
            continue
        dtype = np.dtype(FIELDS[name][1])
        with np.errstate(over="ignore", invalid="ignore"):  # out-of-range values are reported, not warned
            if arr.dtype.kind in "biuf" and (dtype.kind == "f" or np.array_equal(arr, arr.astype(dtype))):
                arr = arr.astype(dtype, copy=False)
        out[name] = arr
    return out


def demo_attrs(demo: Demo) -> dict:
    fps = float(demo.fps) if isinstance(demo.fps, (int, float, np.number)) else demo.fps  # a bad one is reported
    return {"object": demo.object, "source": demo.source, "fps": fps, "schema_version": SCHEMA_VERSION,
            "units": json.dumps(UNITS)}


_canonical, _demo_attrs = canonical_arrays, demo_attrs  # the names the fuzz tests import


def check_demos(demos: list[Demo], catalogue: dict | None, where: str, layout: GloveLayout | None = None) -> list[str]:
    """Every problem the writer would find in `demos` (named `where`, e.g. the recording they came from)."""
    layout = layout or load_layout()
    if catalogue is None:
        catalogue = default_catalogue((d.object for d in demos if isinstance(d.object, str) and d.object),
                                      f"{where}:/catalogue")
    return _check_demos(demos, dict(catalogue), layout, where)


def _check_demos(demos: list[Demo], catalogue: dict, layout: GloveLayout, where: str, taken=()) -> list[str]:
    problems, seen = [], set(taken)
    for k, demo in enumerate(demos):
        if not isinstance(demo.demo_id, str) or not DEMO_ID.match(demo.demo_id):
            problems.append(f"{where}:demos[{k}]: expected a demo id of letters, digits, '_.-', found {short(demo.demo_id)}")
            continue
        if demo.demo_id in seen:
            problems.append(f"{where}:{demo.demo_id}: expected unique demo ids, found a duplicate")
        seen.add(demo.demo_id)
        problems += check_demo(canonical_arrays(demo), demo_attrs(demo), f"{where}:{demo.demo_id}", layout, catalogue)
        for key, value in demo.extras.items():
            if not DEMO_ID.match(key) or not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
                problems.append(f"{where}:{demo.demo_id}/extras/{key}: expected a numeric array under a plain name, "
                                f"found {type(value).__name__}")
    return problems


def _write_demo(demos_group: h5py.Group, demo: Demo) -> None:
    g = demos_group.create_group(demo.demo_id)
    for name, arr in canonical_arrays(demo).items():
        lzf = "lzf" if name.startswith("tactile") else None
        g.create_dataset(name, data=arr, compression=lzf)
    g.attrs.update(demo_attrs(demo))
    if demo.extras:
        ex = g.create_group("extras")
        for key, value in demo.extras.items():
            ex.create_dataset(key, data=value)


def _write_calibration(f: h5py.File, background, calibration: dict | None) -> None:
    if background is None and not calibration:
        return
    cal = f.require_group("calibration")
    if background is not None:
        if "background" in cal:
            del cal["background"]
        cal.create_dataset("background", data=np.asarray(background, np.float32))
    for key, value in (calibration or {}).items():
        if isinstance(value, np.ndarray):
            if key in cal:
                del cal[key]
            cal.create_dataset(key, data=value)
        else:
            cal.attrs[key] = value


def write_dataset(path: str | Path, demos: Iterable[Demo], background: np.ndarray | None = None,
                  catalogue: dict | None = None, calibration: dict | None = None,
                  layout: GloveLayout | None = None, source: str | Path | None = None) -> Path:
    """Write a new dataset file atomically. `catalogue` None = builtin entries for the demos' objects.

    `background` (24,32) float32; `calibration` extra items (arrays -> datasets, scalars -> attributes).
    Raises `ValidationError` (every problem) before anything is written; the problems name `source` (the input
    the demos came from) when given, else `path`.
    """
    path, demos, layout = Path(path), list(demos), layout or load_layout()
    where = str(source or path)
    if catalogue is None:
        catalogue = default_catalogue((d.object for d in demos if isinstance(d.object, str) and d.object),
                                      f"{where}:/catalogue")
    catalogue = dict(catalogue)
    problems = check_catalogue(catalogue, f"{where}:/catalogue")
    problems += _check_demos(demos, catalogue, layout, where)
    if background is not None:
        problems += check_background(np.asarray(background), f"{where}:/calibration/background", layout)
    if problems:
        raise ValidationError(problems)
    with atomic_path(path, suffix=".h5") as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update({"format": FORMAT, "schema_version": SCHEMA_VERSION, "catalogue": json.dumps(catalogue)})
            group = f.create_group("demos")
            for demo in demos:
                _write_demo(group, demo)
            _write_calibration(f, background, calibration)
    return path


def append_demos(path: str | Path, demos: Iterable[Demo], catalogue: dict | None = None,
                 background: np.ndarray | None = None, calibration: dict | None = None,
                 source: str | Path | None = None) -> Path:
    """Add demos (and catalogue entries / a new background) to an existing dataset, atomically. Problems of the
    new demos name `source` when given."""
    path, demos, layout = Path(path), list(demos), load_layout()
    where = str(source or path)
    ds = open_dataset(path)
    merged = dict(ds.catalogue)
    new_objects = {d.object for d in demos if isinstance(d.object, str) and d.object and d.object not in ds.catalogue}
    merged.update(catalogue if catalogue is not None else default_catalogue(new_objects, f"{path}:/catalogue"))
    problems = check_catalogue(merged, f"{path}:/catalogue")
    problems += _check_demos(demos, merged, layout, where, taken=ds.demo_ids)
    if background is not None:
        problems += check_background(np.asarray(background), f"{where}:/calibration/background", layout)
    if problems:
        raise ValidationError(problems)
    with atomic_path(path, suffix=".h5") as tmp:
        shutil.copyfile(path, tmp)
        with h5py.File(tmp, "r+") as f:
            f.attrs["catalogue"] = json.dumps(merged)
            for demo in demos:
                _write_demo(f["demos"], demo)
            _write_calibration(f, background, calibration)
    return path


# ------------------------------------------------------------------------------------------------ read
class Dataset:
    """A dataset file opened lazily: the index at open, one demo per `load`. Iterating yields Demos."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        with open_h5(self.path) as f:
            try:
                root = read_attrs(f)
                if root.get("format") != FORMAT or root.get("schema_version") != SCHEMA_VERSION:
                    raise DextagError(f"{self.path}:/: expected a {FORMAT} file of schema_version {SCHEMA_VERSION}, "
                                      f"found format={root.get('format')!r} schema_version={root.get('schema_version')!r}")
                self.catalogue: dict = json.loads(root.get("catalogue", "{}"))
                self.demo_ids: list[str] = list(f["demos"].keys()) if "demos" in f else []
                self._info = {i: {**read_attrs(f["demos"][i]), "num_frames": int(f["demos"][i]["t"].shape[0])}
                              for i in self.demo_ids}
                cal = f.get("calibration")
                self.background: np.ndarray | None = None
                if cal is not None and "background" in cal:
                    check_declared(cal["background"], f"{self.path}:/calibration/background")
                    self.background = np.asarray(cal["background"][()])
                    _raise_first(check_background(self.background, f"{self.path}:/calibration/background"),
                                 self.path)
                self.calibration: dict = read_attrs(cal) if cal is not None else {}
                if not isinstance(self.catalogue, dict):
                    raise DextagError(f"{self.path}:/@catalogue: expected a JSON object, found {type(self.catalogue).__name__}")
            except H5_ERRORS + (json.JSONDecodeError, RecursionError) as err:
                raise DextagError(f"{self.path}: expected a readable dataset, found damaged data ({type(err).__name__}); "
                                  f"run `dextag data validate {self.path}`") from None

    def __len__(self) -> int:
        return len(self.demo_ids)

    def __iter__(self) -> Iterator[Demo]:
        return (self.load(i) for i in self.demo_ids)

    def __contains__(self, demo_id: str) -> bool:
        return demo_id in self._info

    def info(self, demo_id: str) -> dict:
        """Attributes and `num_frames` of one demo without reading its arrays."""
        self._require(demo_id)
        return dict(self._info[demo_id])

    def _require(self, demo_id: str) -> None:
        if demo_id not in self._info:
            shown = ", ".join(self.demo_ids[:8]) + (", …" if len(self.demo_ids) > 8 else "")
            raise DextagError(f"{self.path}:{demo_id}: expected a demo id of this file ({shown}), found none")

    def load(self, demo_id: str) -> Demo:
        """Read one demo (all arrays into memory), checked against the schema: a bad file raises
        `ValidationError` naming it, never a traceback further down."""
        self._require(demo_id)
        where = f"{self.path}:{demo_id}"
        with open_h5(self.path) as f:
            try:
                g = f["demos"][demo_id]
                if not isinstance(g, h5py.Group):
                    raise DextagError(f"{where}: expected a demo group, found a {type(g).__name__}")
                check_declared(g, where)
                _raise_first(extras_problems(g, where), self.path)
                arrays = {name: (g[name][()] if isinstance(g.get(name), h5py.Dataset) else g.get(name))
                          for name in FIELDS if name in g}
                extras = {k: g["extras"][k][()] for k in g["extras"]} if "extras" in g else {}
                attrs = read_attrs(g)
                _raise_first(check_demo(arrays, attrs, where, catalogue=self.catalogue), self.path)
                arrays = {name: arrays.get(name) for name in FIELDS}
                return Demo(demo_id=demo_id, object=str(attrs["object"]), fps=float(attrs["fps"]),
                            source=str(attrs.get("source", "unknown")), extras=extras, **arrays)
            except H5_ERRORS as err:
                raise DextagError(f"{self.path}:{demo_id}: expected a readable demo, found damaged data "
                                  f"({type(err).__name__}); run `dextag data validate {self.path}`") from None


def _raise_first(problems: list[str], path: Path) -> None:
    """One line for a file that breaks the schema: the first problem, and how to list them all."""
    if problems:
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        raise DextagError(f"{problems[0]}{more}; run `dextag data validate {path}`")


def open_dataset(path: str | Path) -> Dataset:
    """Open a dataset file lazily; raises `DextagError` for a file that is not a dextag dataset."""
    return Dataset(path)
