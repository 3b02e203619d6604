"""WUJI glove recordings (JSONL / MCAP, `dextag.data.recording`) -> time-aligned `Demo`s.

Per-device clock offsets are added to the stamps; every stream is resampled onto one clock at
`cfg.fps` (linear, slerp for rotations); the wrist is the tracker pose composed with the fixed
controller-to-wrist transform. Short dropouts (<= `cfg.max_gap`) are interpolated and flagged in
`extras["filled_<stream>"]`; longer ones split the demo (`long_gaps="split"`, each split reported)
or raise (`"error"`). Nothing is filled silently.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from dextag import geometry
from dextag.constants import DEMO_FPS
from dextag.data.calibrate import correct
from dextag.data.demo import PHASES, Demo
from dextag.data.recording import Streams, check_streams, read_recording
from dextag.data.timesync import (Bracket, bracket, check_monotonic, covered_intervals, filled, grid_pieces,
                                  interp_linear, interp_nearest, interp_slerp, intersect_intervals, sort_unique)
from dextag.data.store import canonical_arrays, demo_attrs
from dextag.data.validate import check_demo, short
from dextag.errors import DextagError
from dextag.glove.layout import GloveLayout, load_layout
from dextag.utils.json_file import read_json
from dextag.utils.memory_budget import check_allocation

CONTROLLER_TO_WRIST_POS = (0.06, 0.0, 0.02)  # m, wrist in the controller frame: placeholder mount calibration
CONTROLLER_TO_WRIST_QUAT = (1.0, 0.0, 0.0, 0.0)  # wxyz
TACTILE_RATE = (1.0, 120.0)  # Hz, the glove's frame-rate range
MAX_FRAMES = 2_000_000  # ~11 h at 50 Hz: longer means broken stamps, not a demo
MAX_FPS = 10_000.0  # Hz: a common clock faster than any device is a typo


@dataclass
class ImportConfig:
    """How glove recordings become demos. Defaults: the control rate and a plausible glove mount."""

    fps: float = DEMO_FPS  # Hz of the common clock
    clock_offsets: dict[str, float] = field(default_factory=lambda: {"glove": 0.0, "tracker": 0.0, "camera": 0.0})
    """s added to each device's stamps to put it on the common clock"""
    controller_to_wrist_pos: tuple[float, float, float] = CONTROLLER_TO_WRIST_POS
    """m, the wrist (palm frame origin) in the controller frame; from the glove mount calibration"""
    controller_to_wrist_quat: tuple[float, float, float, float] = CONTROLLER_TO_WRIST_QUAT  # wxyz
    max_gap: float = 0.15  # s; a stream gap up to this is interpolated (a few lost camera frames)
    long_gaps: str = "split"  # "split" the demo at longer gaps (reported) or "error"
    min_segment: float = 0.5  # s; pieces shorter than this after a split are dropped (reported)
    min_fingertip_confidence: float = 0.5
    min_object_confidence: float = 0.5

    def check(self, where: str = "ImportConfig") -> None:
        """Raise a one-line `DextagError` naming `where` (the config file) and the first bad field."""
        def number(value) -> bool:
            return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)

        def fail(name: str, expected: str) -> None:
            raise DextagError(f"{where}:{name}: expected {expected}, found {short(getattr(self, name))}")

        if not number(self.fps) or not 0 < self.fps <= MAX_FPS:
            fail("fps", f"a rate in (0, {MAX_FPS:g}] Hz")
        if not (isinstance(self.clock_offsets, dict)
                and all(isinstance(k, str) and number(v) for k, v in self.clock_offsets.items())):
            fail("clock_offsets", "an object of device name -> finite seconds")
        for name, n in (("controller_to_wrist_pos", 3), ("controller_to_wrist_quat", 4)):
            value = getattr(self, name)
            if not (isinstance(value, (list, tuple)) and len(value) == n and all(map(number, value))):
                fail(name, f"{n} finite numbers")
        if abs(math.sqrt(sum(v * v for v in self.controller_to_wrist_quat)) - 1.0) > 1e-3:
            fail("controller_to_wrist_quat", "a unit quaternion wxyz")
        if not number(self.max_gap) or self.max_gap < 0:
            fail("max_gap", "seconds >= 0")
        if self.long_gaps not in ("split", "error"):
            fail("long_gaps", "'split' or 'error'")
        if not number(self.min_segment) or self.min_segment < 0:
            fail("min_segment", "seconds >= 0")
        for name in ("min_fingertip_confidence", "min_object_confidence"):
            if not number(getattr(self, name)) or not 0 <= getattr(self, name) <= 1:
                fail(name, "a confidence in [0, 1]")
        self.controller_to_wrist_pos = tuple(float(v) for v in self.controller_to_wrist_pos)
        self.controller_to_wrist_quat = tuple(float(v) for v in self.controller_to_wrist_quat)


@dataclass
class _Stream:
    """One resampled stream: its valid samples on the common clock and their bracket at output times."""

    t: np.ndarray
    values: tuple[np.ndarray, ...]
    b: Bracket | None = None


def _valid_streams(s: Streams, cfg: ImportConfig, layout: GloveLayout, where: str) -> dict[str, _Stream]:
    """Valid samples per stream (per finger for fingertips), stamps moved to the common clock."""
    def clock(name: str, t: np.ndarray) -> np.ndarray:
        check_monotonic(t, f"{where}/{name}")  # device clocks never run backwards: never re-sorted silently
        return np.asarray(t, np.float64) + float(cfg.clock_offsets.get(s.devices[name], 0.0))

    tac_ok = np.isfinite(s.tactile[:, layout.valid]).all(axis=1) if len(s.tactile) else np.zeros(0, bool)
    # dead cells of a real glove read -1: no reading -> 0 (engineer D, synthetic dead cells)
    tactile = np.where(layout.valid, np.maximum(np.nan_to_num(s.tactile), 0.0), 0.0).astype(np.float32)
    out = {"tactile": _Stream(*_unique(clock("tactile", s.tactile_t)[tac_ok], tactile[tac_ok]))}
    ft_t = clock("fingertips", s.fingertip_t)
    for f in range(5):
        ok = (s.fingertip_conf[:, f] >= cfg.min_fingertip_confidence) & np.isfinite(s.fingertip_pos[:, f]).all(-1)
        out[f"finger{f}"] = _Stream(*_unique(ft_t[ok], s.fingertip_pos[ok, f], s.fingertip_quat[ok, f]))
    out["tracker"] = _Stream(*_unique(clock("tracker", s.tracker_t), s.tracker_pos, s.tracker_quat))
    ok = ~s.object_lost & (s.object_conf >= cfg.min_object_confidence) & np.isfinite(s.object_pos).all(-1)
    out["object"] = _Stream(*_unique(clock("object", s.object_t)[ok], s.object_pos[ok], s.object_quat[ok]))
    for name, st in out.items():
        if len(st.t) < 2:
            raise DextagError(f"{where}/{name}: expected at least 2 valid samples, found {len(st.t)}")
    return out


def _unique(t, *values):
    t, *values = sort_unique(t, *values)
    return t, tuple(values)


def _wrist(pos: np.ndarray, quat: np.ndarray, cfg: ImportConfig) -> tuple[np.ndarray, np.ndarray]:
    """Tracker world pose (T,3),(T,4) composed with the controller-to-wrist transform -> wrist pose."""
    q = torch.from_numpy(quat)
    c_pos = torch.tensor(cfg.controller_to_wrist_pos, dtype=torch.float64).expand(len(q), 3)
    c_quat = torch.tensor(cfg.controller_to_wrist_quat, dtype=torch.float64).expand(len(q), 4)
    return pos + geometry.quat_apply(q, c_pos).numpy(), geometry.quat_normalize(geometry.quat_mul(q, c_quat)).numpy()


def _extras(s: Streams, cfg: ImportConfig, t_out: np.ndarray, where: str = "<streams>") -> dict[str, np.ndarray]:
    """Extra streams at the output times: linear for floats, nearest for integer/bool labels."""
    out = {}
    for name, (device, t, values) in s.extras.items():
        check_monotonic(t, f"{where}/extras/{name}")
        t, values = sort_unique(np.asarray(t, float) + cfg.clock_offsets.get(device, 0.0), np.asarray(values))
        b = bracket(t, np.clip(t_out, t[0], t[-1]), np.inf)
        out[name] = interp_linear(values, b) if values.dtype.kind == "f" else interp_nearest(values, b)
    return out


def import_streams(s: Streams, cfg: ImportConfig | None = None, background: np.ndarray | None = None,
                   layout: GloveLayout | None = None, where: str = "<streams>",
                   report: list[str] | None = None, source: str = "wuji_glove") -> list[Demo]:
    """Resample one recording's streams into demos (one per gap-free segment). See module docstring."""
    cfg, layout = cfg or ImportConfig(), layout or load_layout()
    cfg.check(where)
    check_streams(s, where)
    report = report if report is not None else []
    if s.kind != "demo" or not s.object:
        raise DextagError(f"{where}: expected a demo recording with an object, found kind={s.kind!r} object={s.object!r}")
    streams = _valid_streams(s, cfg, layout, where)
    rate = 1.0 / float(np.median(np.diff(streams["tactile"].t)))
    if not TACTILE_RATE[0] * 0.9 <= rate <= TACTILE_RATE[1] * 1.1:
        report.append(f"{where}/tactile: expected a glove rate of {TACTILE_RATE[0]:g}-{TACTILE_RATE[1]:g} Hz, "
                      f"found {rate:.1f} Hz (imported anyway)")
    start, stop = max(st.t[0] for st in streams.values()), min(st.t[-1] for st in streams.values())
    if (stop - start) * cfg.fps > MAX_FRAMES:
        raise DextagError(f"{where}: expected streams overlapping for at most {MAX_FRAMES} frames, "
                          f"found {stop - start:.4g} s at {cfg.fps:g} fps (check the stamps and clock offsets)")
    n = int(np.floor((stop - start) * cfg.fps + 1e-9)) + 1 if stop >= start else 0
    if n < 2:
        raise DextagError(f"{where}: expected streams that overlap in time, found an overlap of {n} frames")
    # the covered pieces of the common clock from the streams' sample runs, before anything is interpolated:
    # memory follows the covered frames, not the span between the first and the last stamp
    intervals = {name: covered_intervals(st.t, cfg.max_gap) for name, st in streams.items()}
    common = (np.array([start]), np.array([stop]))
    for iv in intervals.values():
        common = intersect_intervals(common, iv)
    pieces = grid_pieces(start, cfg.fps, n, *common)
    gaps = [(a, b) for a, b in zip([0] + [p[1] for p in pieces], [p[0] for p in pieces] + [n]) if b > a]
    for a, b in gaps:
        ta, tb = start + a / cfg.fps, start + (b - 1) / cfg.fps
        names = [name for name, (lo, hi) in intervals.items() if not _covers(lo, hi, ta, tb)]
        line = f"{where}: gap longer than {cfg.max_gap:g} s in {', '.join(names)} at t = {ta:.3f}..{tb:.3f} s"
        if cfg.long_gaps == "error":
            raise DextagError(line + f" ({len(gaps)} such gaps; use long_gaps='split' to split the demo)")
        report.append(line + ": demo split")
    segments = []
    for a, b in pieces:
        if (b - a) / cfg.fps < cfg.min_segment:
            report.append(f"{where}: dropped a {(b - a) / cfg.fps:.2f} s piece at t = {start + a / cfg.fps:.3f} s "
                          f"(shorter than min_segment {cfg.min_segment:g} s)")
        else:
            segments.append((a, b))
    if not segments:
        raise DextagError(f"{where}: expected at least one gap-free piece of {cfg.min_segment:g} s, found none")
    check_allocation(sum(b - a for a, b in segments) * TACTILE_BYTES_PER_FRAME, where, "resampled frames")
    demos = [_segment(s, streams, cfg, layout, background, start + np.arange(a, b) / cfg.fps, source, where)
             for a, b in segments]
    if len(demos) > 1:
        for k, demo in enumerate(demos):
            demo.demo_id = f"{s.demo_id}-{k}"
    for demo in demos:  # faults are the recording's: named here, not at the output that is never written
        problems = check_demo(canonical_arrays(demo), demo_attrs(demo), f"{where}:{demo.demo_id}", layout)
        if problems:
            raise DextagError(problems[0] + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
    return demos


TACTILE_BYTES_PER_FRAME = 4 * 24 * 32 * 4  # raw + corrected maps (float32) and their interpolation temporaries


def _covers(lo: np.ndarray, hi: np.ndarray, ta: float, tb: float) -> bool:
    """Whether one of the intervals (lo, hi) holds all of [ta, tb]."""
    k = int(np.searchsorted(lo, ta, side="right")) - 1
    return k >= 0 and hi[k] >= tb


def _segment(s: Streams, streams: dict[str, _Stream], cfg: ImportConfig, layout: GloveLayout,
             background: np.ndarray | None, t_out: np.ndarray, source: str, where: str) -> Demo:
    """One gap-free piece of the common clock `t_out` resampled into a Demo."""
    for st in streams.values():
        st.b = bracket(st.t, t_out, cfg.max_gap)
    tac = streams["tactile"]
    raw = interp_linear(tac.values[0], tac.b)
    raw[:, ~layout.valid] = np.nan
    bg = np.zeros(layout.valid.shape, np.float32) if background is None else np.asarray(background, np.float32)
    fingers = [streams[f"finger{f}"] for f in range(5)]
    fp = np.stack([interp_linear(st.values[0], st.b) for st in fingers], axis=1)
    fq = np.stack([interp_slerp(st.values[1], st.b) for st in fingers], axis=1)
    tr = streams["tracker"]
    wrist_pos, wrist_quat = _wrist(interp_linear(tr.values[0], tr.b), interp_slerp(tr.values[1], tr.b), cfg)
    ob = streams["object"]
    extras = _extras(s, cfg, t_out, where)
    phase = extras.pop("phase", np.zeros(len(t_out), np.int64))
    phase = np.clip(phase, 0, len(PHASES) - 1).astype(np.int8)
    extras.update({f"filled_{name}": filled(st.b, st.t) for name, st in
                   (("tactile", tac), ("tracker", tr), ("object", ob))})
    extras["filled_fingertips"] = np.stack([filled(st.b, st.t) for st in fingers], axis=1)
    return Demo(demo_id=s.demo_id, object=s.object, fps=cfg.fps, t=t_out, wrist_pos=wrist_pos, wrist_quat=wrist_quat,
                fingertip_pos=fp, fingertip_quat=fq, tactile_raw=raw, tactile=correct(raw, bg, layout.valid),
                object_pos=interp_linear(ob.values[0], ob.b), object_quat=interp_slerp(ob.values[1], ob.b),
                phase=phase, source=source, extras=extras)


def import_recording(path: str | Path, cfg: ImportConfig | None = None, background: np.ndarray | None = None,
                     fmt: str = "auto", layout: GloveLayout | None = None, report: list[str] | None = None) -> list[Demo]:
    """Read a `.jsonl` / `.mcap` glove recording and resample it into demos."""
    streams = read_recording(path, fmt)
    return import_streams(streams, cfg, background, layout, where=str(path), report=report)


def load_import_config(path: str | None, fps: float | None = None) -> ImportConfig:
    """ImportConfig from a JSON file of its fields (unknown keys rejected), then the `fps` override; every field
    checked here, each problem one line naming the file and the field."""
    doc, where = {}, str(path) if path else "ImportConfig"
    if path:
        doc = read_json(path, "an import config JSON object")
        names = {f.name for f in dataclasses.fields(ImportConfig)}
        if not isinstance(doc, dict) or set(doc) - names:
            found = sorted(set(doc) - names) if isinstance(doc, dict) else type(doc).__name__
            raise DextagError(f"{path}: expected keys among {', '.join(sorted(names))}, found {found}")
    cfg = ImportConfig(**{**doc, **({"fps": fps} if fps is not None else {})})
    cfg.check(where if fps is None else f"{where} (--fps)" if path else "--fps")
    return cfg
