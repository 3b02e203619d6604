"""Write `Streams` as a real glove recording (JSONL or MCAP), and generate random but sensible ones.

`write_recording(path, streams, fmt)` is the one writer: the synthetic generator (`dextag.synth`) and
the test generator below both produce `Streams` and go through it, then through the real importer.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from dextag import geometry
from dextag.data.fixtures import REST_FINGERTIPS
from dextag.data.importers.wuji_glove import CONTROLLER_TO_WRIST_POS, CONTROLLER_TO_WRIST_QUAT
from dextag.data.recording import (DEFAULT_DEVICES, EXTRAS_PREFIX, FORMATS, HEADER_TOPIC, SCHEMA, SCHEMA_VERSION,
                                   TOPICS, Streams, check_streams, encode_tactile, wxyz_to_xyzw)
from dextag.errors import DextagError
from dextag.glove.layout import GloveLayout, load_layout
from dextag.utils.atomic import atomic_path


# ------------------------------------------------------------------------------------------------ write
def _lst(a) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def recording_messages(streams: Streams) -> list[tuple[str, float, dict]]:
    """(topic, stamp s, payload) for every message, header first, then in stamp order."""
    s = streams
    header = {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "demo_id": s.demo_id, "object": s.object,
              "kind": s.kind, "devices": dict(s.devices),
              "extras_devices": {name: dev for name, (dev, _, _) in s.extras.items()}}
    msgs: list[tuple[str, float, dict]] = []
    for k, stamp in enumerate(s.tactile_t):
        msgs.append((TOPICS["tactile"], float(stamp), {"data_f32le_b64": encode_tactile(s.tactile[k])}))
    for k, stamp in enumerate(s.fingertip_t):
        msgs.append((TOPICS["fingertips"], float(stamp), {"pos": _lst(s.fingertip_pos[k]),
                     "quat_xyzw": _lst(wxyz_to_xyzw(s.fingertip_quat[k])), "confidence": _lst(s.fingertip_conf[k])}))
    for k, stamp in enumerate(s.tracker_t):
        msgs.append((TOPICS["tracker"], float(stamp), {"pos": _lst(s.tracker_pos[k]),
                                                       "quat_xyzw": _lst(wxyz_to_xyzw(s.tracker_quat[k]))}))
    for k, stamp in enumerate(s.object_t):
        lost = bool(s.object_lost[k])
        msgs.append((TOPICS["object"], float(stamp), {
            "pos": None if lost else _lst(s.object_pos[k]),
            "quat_xyzw": None if lost else _lst(wxyz_to_xyzw(s.object_quat[k])),
            "confidence": 0.0 if lost else float(s.object_conf[k]), "lost": lost}))
    for name, (_, t, values) in s.extras.items():
        for k, stamp in enumerate(t):
            msgs.append((EXTRAS_PREFIX + name, float(stamp), {"value": np.asarray(values[k]).tolist()}))
    msgs.sort(key=lambda m: m[1])
    return [(HEADER_TOPIC, 0.0, header)] + [(topic, stamp, {"stamp": stamp, **body}) for topic, stamp, body in msgs]


def _write_jsonl(tmp: Path, messages) -> None:
    with open(tmp, "w") as f:
        for topic, _, payload in messages:
            f.write(json.dumps({"topic": topic, **payload}, allow_nan=False) + "\n")


def _write_mcap(tmp: Path, messages) -> None:
    from mcap.writer import Writer

    with open(tmp, "wb") as f:
        writer = Writer(f)
        writer.start(profile="", library="dextag")
        schema_id = writer.register_schema(name=SCHEMA, encoding="jsonschema", data=json.dumps({"type": "object"}).encode())
        channels: dict[str, int] = {}
        for seq, (topic, stamp, payload) in enumerate(messages):
            if topic not in channels:
                channels[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
            ns = max(int(round(stamp * 1e9)), 0)
            writer.add_message(channels[topic], log_time=ns, publish_time=ns, sequence=seq,
                               data=json.dumps(payload, allow_nan=False).encode())
        writer.finish()


def write_recording(path: str | Path, streams: Streams, fmt: str = "jsonl") -> Path:
    """Write `streams` as a glove recording in `fmt` ('jsonl' | 'mcap'), atomically."""
    if fmt not in FORMATS:
        raise DextagError(f"{path}: expected a recording format in {', '.join(FORMATS)}, found {fmt!r}")
    check_streams(streams, str(path))
    messages = recording_messages(streams)
    with atomic_path(path) as tmp:
        (_write_mcap if fmt == "mcap" else _write_jsonl)(tmp, messages)
    return Path(path)


# --------------------------------------------------------------------------------------------- generate
@dataclass
class GenConfig:
    """A random but physically sensible recording: reach, grasp, lift + rotate, place."""

    duration: float = 4.0  # s
    object: str = "pen"
    rates: dict[str, float] = field(default_factory=lambda: {"tactile": 60.0, "fingertips": 100.0,
                                                              "tracker": 90.0, "object": 30.0})  # Hz
    clock_offsets: dict[str, float] = field(default_factory=lambda: {"glove": 0.0, "tracker": 0.0, "camera": 0.0})
    jitter: float = 0.0  # s, std of timestamp jitter
    object_lost_bursts: int = 2  # short bursts of lost object frames (interpolated on import)
    long_gap: tuple[float, float] | None = None  # (start, end) s of a camera dropout that splits the demo
    controller_to_wrist_pos: tuple[float, float, float] = CONTROLLER_TO_WRIST_POS  # m, = ImportConfig default
    controller_to_wrist_quat: tuple[float, float, float, float] = CONTROLLER_TO_WRIST_QUAT


def _smooth(s: np.ndarray) -> np.ndarray:
    """Smoothstep 0 -> 1 on s in [0,1] (clipped)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3 - 2 * s)


def _true_motion(t: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """World wrist/object poses, wrist-frame fingertips and per-finger contact level (T,5) at true times t."""
    u = t / t[-1] if t[-1] > 0 else t
    reach, close, lift, place = _smooth(u / 0.25), _smooth((u - 0.2) / 0.15), _smooth((u - 0.4) / 0.2), _smooth((u - 0.75) / 0.2)
    hold = close * (1 - _smooth((u - 0.9) / 0.08))
    obj0 = np.array([0.5 + rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.01])
    height = 0.12 * lift * (1 - place)
    object_pos = obj0 + np.stack([0 * u, 0 * u, height], -1)
    yaw = rng.uniform(0.4, 0.9) * lift * (1 - place)
    object_quat = np.stack([np.cos(yaw / 2), 0 * u, 0 * u, np.sin(yaw / 2)], -1)
    # wrist above the object, palm facing down (+x palm normal -> world -z): rotate 90 deg about world y
    start = obj0 + np.array([-0.15, 0.0, 0.25])
    above = obj0 + np.array([-0.05, 0.0, 0.09])
    wrist_rel = (1 - reach[:, None]) * start + reach[:, None] * above - obj0
    q_down = torch.tensor([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0], dtype=torch.float64)
    q_yaw = torch.from_numpy(object_quat)
    wrist_quat = geometry.quat_mul(q_yaw, q_down.expand(len(t), 4)).numpy()
    wrist_pos = object_pos + geometry.quat_apply(q_yaw, torch.from_numpy(wrist_rel)).numpy()
    flex = (0.03 * close)[:, None, None] * np.array([1.0, 0.0, -0.3])  # tips move palmar (+x) and back
    fingertip_pos = REST_FINGERTIPS[None] + flex + 0.002 * np.sin(2 * np.pi * (u[:, None, None] * 3 + rng.uniform(0, 1, (1, 5, 1))))
    curl = torch.from_numpy(np.stack([0.6 * close] * 5, -1)[..., None] * np.array([0.0, 1.0, 0.0]))  # about +y
    fingertip_quat = geometry.axis_angle_to_quat(curl).numpy()
    grip = np.clip(2.0 * hold - 1.0, 0.0, 1.0)  # pads touch once the hand is half closed
    strength = np.array([1.0, 1.0, 0.9, 0.6, 0.3]) * rng.uniform(0.8, 1.0, 5) * (rng.uniform(size=5) > [0, 0, 0.1, 0.3, 0.5])
    contact = grip[:, None] * strength[None]
    return {"wrist_pos": wrist_pos, "wrist_quat": wrist_quat, "fingertip_pos": fingertip_pos,
            "fingertip_quat": fingertip_quat, "object_pos": object_pos, "object_quat": object_quat,
            "contact": contact, "curl": close}


def glove_background_profile(layout: GloveLayout, seed: int = 0) -> np.ndarray:
    """The glove's no-contact response at full curl (24,32): sensor offsets + self-contact near creases."""
    rng = np.random.default_rng(seed)
    prof = rng.uniform(0.0, 0.3, layout.valid.shape)
    for i in range(1, 6):
        prof[layout.regions[f"f{i}_proximal"]] += 0.8  # the curled finger presses its base
    prof[layout.regions["palm_distal"]] += 0.5
    return np.where(layout.valid, prof, 0.0).astype(np.float32)


def _tactile(curl: np.ndarray, contact: np.ndarray, layout: GloveLayout, rng, profile) -> np.ndarray:
    """Raw maps (n,24,32): background scaled by curl + pressure on fingertip pads and palm while holding."""
    lo, hi = layout.value_range
    pressure = np.zeros((len(curl), *profile.shape))
    for i in range(5):
        pad = layout.regions[f"f{i + 1}_distal"]
        pressure[:, pad] += (8.0 * contact[:, i])[:, None] * rng.uniform(0.5, 1.0, pad.sum())[None]
    palm = layout.regions["palm_center"]
    pressure[:, palm] += (3.0 * contact[:, 1])[:, None] * rng.uniform(0.2, 1.0, palm.sum())[None]
    pressure += rng.normal(0, 0.05, pressure.shape) * (pressure > 0)  # sensor noise under load
    maps = (0.3 + 0.7 * curl)[:, None, None] * profile[None] + np.maximum(pressure, 0)
    maps = np.clip(maps, lo, hi).astype(np.float32)
    maps[:, ~layout.valid] = np.nan
    return maps


def _stamps(rate: float, duration: float, device: str, cfg: GenConfig, rng) -> tuple[np.ndarray, np.ndarray]:
    """(true times, device stamps): stamps = true - offset(device) + jitter."""
    true = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    jit = rng.normal(0, cfg.jitter, true.shape) if cfg.jitter > 0 else 0.0
    true = np.clip(true + jit, 0.0, duration)
    true = np.maximum.accumulate(true + np.arange(len(true)) * 1e-9)
    return true, true - cfg.clock_offsets.get(device, 0.0)


def generate_streams(seed: int = 0, cfg: GenConfig | None = None, demo_id: str | None = None,
                     layout: GloveLayout | None = None) -> Streams:
    """A random recording (`Streams`) following `cfg`; the same seed gives the same streams."""
    cfg, layout = cfg or GenConfig(), layout or load_layout()
    rng = np.random.default_rng(seed)
    motion_rng = np.random.default_rng(rng.integers(2**31))
    grid = np.linspace(0.0, cfg.duration, 2001)
    truth = _true_motion(grid, motion_rng)

    def at(key, tt):
        x = truth[key]
        flat = x.reshape(len(grid), -1)
        return np.stack([np.interp(tt, grid, flat[:, j]) for j in range(flat.shape[1])], -1).reshape((len(tt),) + x.shape[1:])

    def unit(q):
        return q / np.linalg.norm(q, axis=-1, keepdims=True)

    dev = DEFAULT_DEVICES
    s = Streams(demo_id=demo_id or f"rec{seed:04d}", object=cfg.object)
    true, s.tactile_t = _stamps(cfg.rates["tactile"], cfg.duration, dev["tactile"], cfg, rng)
    s.tactile = _tactile(at("curl", true), at("contact", true), layout, rng, glove_background_profile(layout))
    true, s.fingertip_t = _stamps(cfg.rates["fingertips"], cfg.duration, dev["fingertips"], cfg, rng)
    s.fingertip_pos, s.fingertip_quat = at("fingertip_pos", true), unit(at("fingertip_quat", true))
    s.fingertip_conf = np.clip(rng.normal(0.95, 0.02, (len(true), 5)), 0, 1)
    true, s.tracker_t = _stamps(cfg.rates["tracker"], cfg.duration, dev["tracker"], cfg, rng)
    wrist_q = torch.from_numpy(unit(at("wrist_quat", true)))
    c2w_p = torch.tensor(cfg.controller_to_wrist_pos, dtype=torch.float64)
    c2w_q = torch.tensor(cfg.controller_to_wrist_quat, dtype=torch.float64)
    tracker_q = geometry.quat_mul(wrist_q, geometry.quat_conj(c2w_q).expand_as(wrist_q))
    s.tracker_quat = tracker_q.numpy()
    s.tracker_pos = at("wrist_pos", true) - geometry.quat_apply(tracker_q, c2w_p.expand(len(true), 3)).numpy()
    true, s.object_t = _stamps(cfg.rates["object"], cfg.duration, dev["object"], cfg, rng)
    s.object_pos, s.object_quat = at("object_pos", true), unit(at("object_quat", true))
    s.object_conf = np.clip(rng.normal(0.9, 0.03, len(true)), 0, 1)
    lost = np.zeros(len(true), bool)
    for _ in range(cfg.object_lost_bursts):
        k = rng.integers(1, max(len(true) - 3, 2))
        lost[k:k + 1 + int(rng.integers(2))] = True  # 1-2 frames: <= 0.1 s at 30 Hz
    if cfg.long_gap is not None:
        lost |= (true >= cfg.long_gap[0]) & (true <= cfg.long_gap[1])
    s.object_lost = lost
    s.object_pos[lost] = np.nan
    s.object_quat[lost] = np.nan
    true, ph_t = _stamps(cfg.rates["tactile"], cfg.duration, "glove", cfg, rng)
    u = true / cfg.duration
    phase = np.select([u < 0.2, u < 0.4, u < 0.6, u < 0.75], [1, 2, 3, 4], 5).astype(np.int64)
    s.extras = {"phase": ("glove", ph_t, phase), "true_contact": ("glove", ph_t, (at("contact", true) > 0.05).astype(np.int64))}
    return s


def generate_calibration_streams(seed: int = 0, n_poses: int = 5, layout: GloveLayout | None = None) -> Streams:
    """A no-object calibration recording: `n_poses` held hand poses (open -> fist), 10 frames each."""
    layout = layout or load_layout()
    rng = np.random.default_rng(seed)
    curl = np.repeat(np.linspace(0.0, 1.0, n_poses), 10)
    maps = _tactile(curl, np.zeros((len(curl), 5)), layout, rng, glove_background_profile(layout))
    return Streams(demo_id=f"calib{seed:04d}", object=None, kind="calibration",
                   tactile_t=np.arange(len(curl)) / 10.0, tactile=maps)
