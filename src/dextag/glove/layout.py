"""The glove layout: which of the 24x32 tactile cells belong to which hand region.

One JSON data file (`dextag/glove/glove_layout.json`, replaceable with `load_layout(path)`) holds a
character grid, a legend char -> region name (`null` = no sensor cell) and the sensor range. It is
validated on load: every problem is reported as `FILE:where: expected …, found …`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from dextag.constants import N_FINGERS, TACTILE_COLS, TACTILE_ROWS
from dextag.errors import DextagError, ValidationError

DEFAULT_LAYOUT_PATH = Path(__file__).with_name("glove_layout.json")
PALM_REGIONS = ("palm_thenar", "palm_center", "palm_hypothenar", "palm_distal")
PHALANGES = ("proximal", "middle", "distal")
FINGER_REGIONS = tuple(f"f{i}_{p}" for i in range(1, N_FINGERS + 1) for p in PHALANGES)
REGION_NAMES = PALM_REGIONS + FINGER_REGIONS  # the canonical order of `GloveLayout.region_names`
FINGERTIP_REGIONS = tuple(f"f{i}_distal" for i in range(1, N_FINGERS + 1))


@dataclass(frozen=True)
class GloveLayout:
    """The 24x32 glove map's regions. All masks are `(24, 32)` bool in the glove's own orientation."""

    regions: dict[str, np.ndarray]  # region name -> (24,32) bool
    valid: np.ndarray  # (24,32) bool; False = the cell does not exist
    fingertip_pixels: list[np.ndarray]  # 5 int arrays of flat indices into 768, thumb -> little (P_1..P_5)
    region_map: np.ndarray  # (24,32) int, index into region_names, -1 for missing cells
    region_names: tuple[str, ...]
    value_range: tuple[float, float]  # sensor range of one cell, in `units`
    units: str
    path: str

    @property
    def n_valid(self) -> int:
        return int(self.valid.sum())


def _expect(problems: list[str], where: str, ok: bool, expected: str, found: object) -> bool:
    if not ok:
        problems.append(f"{where}: expected {expected}, found {found}")
    return ok


def parse_layout(doc: object, path: str) -> GloveLayout:
    """Build a `GloveLayout` from the parsed JSON `doc`; raises `ValidationError` listing every problem."""
    problems: list[str] = []
    if not _expect(problems, f"{path}:/", isinstance(doc, dict), "a JSON object", type(doc).__name__):
        raise ValidationError(problems)
    for key in ("rows", "cols"):
        want = TACTILE_ROWS if key == "rows" else TACTILE_COLS
        _expect(problems, f"{path}:{key}", doc.get(key) == want, str(want), doc.get(key))
    legend = doc.get("legend")
    grid = doc.get("grid")
    if not _expect(problems, f"{path}:legend", isinstance(legend, dict), "an object char -> region name|null", type(legend).__name__):
        legend = {}
    for char, name in legend.items():
        _expect(problems, f"{path}:legend/{char}", len(char) == 1, "a single character", repr(char))
        _expect(problems, f"{path}:legend/{char}", name is None or name in REGION_NAMES,
                f"null or a region name in {', '.join(REGION_NAMES)}", repr(name))
    named = [n for n in legend.values() if n is not None]
    for name in REGION_NAMES:
        _expect(problems, f"{path}:legend", named.count(name) == 1, f"region {name} exactly once", named.count(name))
    grid_ok = _expect(problems, f"{path}:grid", isinstance(grid, list) and len(grid) == TACTILE_ROWS,
                      f"a list of {TACTILE_ROWS} strings", type(grid).__name__ if not isinstance(grid, list) else f"{len(grid)} rows")
    region_map = np.full((TACTILE_ROWS, TACTILE_COLS), -1, dtype=np.int64)
    if grid_ok:
        for r, row in enumerate(grid):
            if not _expect(problems, f"{path}:grid/{r}", isinstance(row, str) and len(row) == TACTILE_COLS,
                           f"a string of {TACTILE_COLS} characters", repr(row)[:40]):
                continue
            for c, char in enumerate(row):
                if not _expect(problems, f"{path}:grid/{r}/{c}", char in legend, "a character of the legend", repr(char)):
                    continue
                if legend[char] is not None:
                    region_map[r, c] = REGION_NAMES.index(legend[char])
    for i, name in enumerate(REGION_NAMES):
        if not problems:
            _expect(problems, f"{path}:grid", bool((region_map == i).any()), f"at least one cell of {name}", "none")
    tips = doc.get("fingertip_regions", list(FINGERTIP_REGIONS))
    tips_ok = _expect(problems, f"{path}:fingertip_regions",
                      isinstance(tips, list) and len(tips) == N_FINGERS and len(set(tips)) == N_FINGERS
                      and all(t in REGION_NAMES for t in tips),
                      f"{N_FINGERS} distinct region names, thumb -> little", tips)
    sensor = doc.get("sensor", {})
    lo, hi = (sensor.get("min"), sensor.get("max")) if isinstance(sensor, dict) else (None, None)
    _expect(problems, f"{path}:sensor", isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and lo < hi,
            "{min: number, max: number} with min < max", sensor)
    if problems:
        raise ValidationError(problems)
    regions = {name: region_map == i for i, name in enumerate(REGION_NAMES)}
    fingertip_pixels = [np.flatnonzero(regions[t].ravel()) for t in tips] if tips_ok else []
    for arr in (region_map, *regions.values(), *fingertip_pixels):
        arr.setflags(write=False)
    valid = region_map >= 0
    valid.setflags(write=False)
    return GloveLayout(regions=regions, valid=valid, fingertip_pixels=fingertip_pixels, region_map=region_map,
                       region_names=REGION_NAMES, value_range=(float(lo), float(hi)),
                       units=str(sensor.get("units", "")), path=path)


@lru_cache(maxsize=8)
def _load_cached(path: str) -> GloveLayout:
    try:
        text = Path(path).read_text()
    except OSError as err:
        raise DextagError(f"{path}: expected a readable glove layout JSON file, found {err.strerror}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise DextagError(f"{path}:{err.lineno}: expected JSON, found {err.msg}") from None
    return parse_layout(doc, path)


def load_layout(path: str | Path | None = None) -> GloveLayout:
    """Load and validate a glove layout (default: the packaged `glove_layout.json`). Cached per path."""
    return _load_cached(str(Path(path) if path is not None else DEFAULT_LAYOUT_PATH))
