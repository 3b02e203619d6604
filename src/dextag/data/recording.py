"""Glove recording message schema (JSONL and MCAP) and the reader: file -> `Streams` (device clocks).

Both formats carry the same JSON messages, one per line (JSONL: `{"topic": …, **payload}`) or one per
MCAP message (channel = topic, message encoding `json`, log_time = stamp in ns). Quaternions on disk
are **xyzw** (ROS/Foxglove order); in memory (`Streams`) they are wxyz like everywhere in dextag.
Topics (see docs/data-format.md for the full schema):

- `/header`             {schema, schema_version, demo_id, object|null, kind: demo|calibration, devices}
- `/glove/tactile`      {stamp, data_f32le_b64: 768 float32 little-endian, row-major 24x32, NaN = masked}
- `/glove/fingertips`   {stamp, pos: 5x[x,y,z] m wrist frame, quat_xyzw: 5x[4], confidence: 5x[0..1]}
- `/tracker/pose`       {stamp, pos: [3] m world, quat_xyzw: [4]}  (the controller on the back of the glove)
- `/camera/object_pose` {stamp, pos: [3]|null, quat_xyzw: [4]|null, confidence, lost: bool}
- `/extras/<name>`      {stamp, value: number or nested list}  (e.g. phase labels, synthetic ground truth)

`stamp` is seconds on the clock of the stream's device (`header.devices[stream]`); the importer adds
the per-device clock offset from its config.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dextag.constants import N_FINGERS, TACTILE_COLS, TACTILE_ROWS
from dextag.errors import DextagError

SCHEMA = "dextag.glove_recording"
SCHEMA_VERSION = 1
STREAMS = ("tactile", "fingertips", "tracker", "object")
TOPICS = {"tactile": "/glove/tactile", "fingertips": "/glove/fingertips", "tracker": "/tracker/pose",
          "object": "/camera/object_pose"}
DEFAULT_DEVICES = {"tactile": "glove", "fingertips": "glove", "tracker": "tracker", "object": "camera"}
HEADER_TOPIC = "/header"
EXTRAS_PREFIX = "/extras/"
FORMATS = ("jsonl", "mcap")


def _empty(*shape):
    return np.zeros((0, *shape))


@dataclass
class Streams:
    """One recording as raw streams, each on its own device clock (s). Quaternions wxyz.

    A calibration recording has `kind="calibration"`, `object=None` and only tactile frames.
    """

    demo_id: str
    object: str | None
    kind: str = "demo"  # "demo" | "calibration"
    devices: dict[str, str] = field(default_factory=lambda: dict(DEFAULT_DEVICES))  # stream -> device
    tactile_t: np.ndarray = field(default_factory=lambda: _empty())  # (n,) s
    tactile: np.ndarray = field(default_factory=lambda: np.zeros((0, TACTILE_ROWS, TACTILE_COLS), np.float32))
    fingertip_t: np.ndarray = field(default_factory=lambda: _empty())  # (n,) s
    fingertip_pos: np.ndarray = field(default_factory=lambda: _empty(N_FINGERS, 3))  # (n,5,3) m, wrist frame
    fingertip_quat: np.ndarray = field(default_factory=lambda: _empty(N_FINGERS, 4))  # (n,5,4) wxyz
    fingertip_conf: np.ndarray = field(default_factory=lambda: _empty(N_FINGERS))  # (n,5) in [0,1]
    tracker_t: np.ndarray = field(default_factory=lambda: _empty())  # (n,) s
    tracker_pos: np.ndarray = field(default_factory=lambda: _empty(3))  # (n,3) m, world
    tracker_quat: np.ndarray = field(default_factory=lambda: _empty(4))  # (n,4) wxyz, world
    object_t: np.ndarray = field(default_factory=lambda: _empty())  # (n,) s
    object_pos: np.ndarray = field(default_factory=lambda: _empty(3))  # (n,3) m, world (NaN when lost)
    object_quat: np.ndarray = field(default_factory=lambda: _empty(4))  # (n,4) wxyz (NaN when lost)
    object_conf: np.ndarray = field(default_factory=lambda: _empty())  # (n,) in [0,1]
    object_lost: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (n,) True = no estimate
    extras: dict[str, tuple[str, np.ndarray, np.ndarray]] = field(default_factory=dict)  # name -> (device, t, values)


STREAM_FIELDS = {  # stream -> (time field, [(field, trailing shape)])
    "tactile": ("tactile_t", [("tactile", (TACTILE_ROWS, TACTILE_COLS))]),
    "fingertips": ("fingertip_t", [("fingertip_pos", (N_FINGERS, 3)), ("fingertip_quat", (N_FINGERS, 4)),
                                   ("fingertip_conf", (N_FINGERS,))]),
    "tracker": ("tracker_t", [("tracker_pos", (3,)), ("tracker_quat", (4,))]),
    "object": ("object_t", [("object_pos", (3,)), ("object_quat", (4,)), ("object_conf", ()), ("object_lost", ())]),
}


def check_streams(s: Streams, where: str = "<streams>") -> None:
    """Raise `DextagError` (one line) unless every stream array has the documented shape and length."""
    def fail(field_: str, expected: str, found: object) -> None:
        raise DextagError(f"{where}:{field_}: expected {expected}, found {found}")

    if not isinstance(s.demo_id, str) or not s.demo_id:
        fail("demo_id", "a non-empty string", repr(s.demo_id))
    if s.kind not in ("demo", "calibration"):
        fail("kind", "'demo' or 'calibration'", repr(s.kind))
    if not isinstance(s.devices, dict) or not all(isinstance(s.devices.get(k), str) for k in STREAMS):
        fail("devices", f"a device name for each of {', '.join(STREAMS)}", repr(s.devices))
    for stream, (t_name, fields) in STREAM_FIELDS.items():
        t = getattr(s, t_name)
        if not isinstance(t, np.ndarray) or t.ndim != 1 or t.dtype.kind not in "iuf":
            fail(t_name, "a (n,) numeric array of seconds", getattr(t, "shape", type(t).__name__))
        for name, trailing in fields:
            arr = getattr(s, name)
            if not isinstance(arr, np.ndarray) or arr.shape != (len(t), *trailing) or arr.dtype.kind not in "biuf":
                fail(name, f"a numeric array of shape ({len(t)}{''.join(f',{d}' for d in trailing)})",
                     getattr(arr, "shape", type(arr).__name__))
    for name, value in s.extras.items():
        if not (isinstance(value, tuple) and len(value) == 3 and isinstance(value[0], str)
                and np.ndim(value[1]) == 1 and np.shape(value[2])[:1] == np.shape(value[1])):
            fail(f"extras/{name}", "(device, t (n,), values (n,…))", type(value).__name__)


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def encode_tactile(frame: np.ndarray) -> str:
    return base64.b64encode(np.asarray(frame, "<f4").tobytes()).decode("ascii")


# ---------------------------------------------------------------------------------------------- reading
class _Reader:
    """Collects messages into per-stream lists; every malformed message raises `FILE:where: expected …`."""

    def __init__(self, path: str):
        self.path = path
        self.header: dict | None = None
        self.rows: dict[str, list] = {s: [] for s in STREAMS}
        self.extras: dict[str, list] = {}

    def fail(self, where: str, expected: str, found: object) -> None:
        raise DextagError(f"{self.path}:{where}: expected {expected}, found {str(found)[:60]}")

    def number(self, msg: dict, key: str, where: str) -> float:
        value = msg.get(key)
        try:
            ok = not isinstance(value, bool) and isinstance(value, (int, float)) and bool(np.isfinite(float(value)))
        except OverflowError:
            ok = False
        if not ok:
            self.fail(f"{where}/{key}", "a finite number", repr(value)[:40])
        return float(value)

    def array(self, msg: dict, key: str, shape: tuple, where: str, allow_null: bool = False) -> np.ndarray:
        value = msg.get(key)
        if value is None and allow_null:
            return np.full(shape, np.nan)
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            arr = None
        if arr is None or arr.shape != shape or not np.isfinite(arr).all():
            self.fail(f"{where}/{key}", f"finite numbers of shape {shape}", repr(value))
        return arr

    def add(self, topic: object, msg: object, where: str) -> None:
        if not isinstance(msg, dict):
            self.fail(where, "a JSON object message", type(msg).__name__)
        if not isinstance(topic, str):
            self.fail(f"{where}/topic", "a topic string", repr(topic))
        where = f"{where} {topic}"
        if topic == HEADER_TOPIC:
            return self.add_header(msg, where)
        if self.header is None:
            self.fail(where, f"the {HEADER_TOPIC} message first", "a data message")
        stamp = self.number(msg, "stamp", where)
        if topic == TOPICS["tactile"]:
            data = msg.get("data_f32le_b64")
            try:
                frame = np.frombuffer(base64.b64decode(data, validate=True), "<f4")
            except (TypeError, ValueError):
                frame = None
            if frame is None or frame.size != TACTILE_ROWS * TACTILE_COLS:
                self.fail(f"{where}/data_f32le_b64", f"base64 of {TACTILE_ROWS * TACTILE_COLS} float32", repr(data)[:30])
            self.rows["tactile"].append((stamp, frame.reshape(TACTILE_ROWS, TACTILE_COLS).astype(np.float32)))
        elif topic == TOPICS["fingertips"]:
            pos = self.array(msg, "pos", (N_FINGERS, 3), where)
            quat = xyzw_to_wxyz(self.array(msg, "quat_xyzw", (N_FINGERS, 4), where))
            conf = self.array(msg, "confidence", (N_FINGERS,), where)
            self.rows["fingertips"].append((stamp, pos, quat, conf))
        elif topic == TOPICS["tracker"]:
            pos = self.array(msg, "pos", (3,), where)
            self.rows["tracker"].append((stamp, pos, xyzw_to_wxyz(self.array(msg, "quat_xyzw", (4,), where))))
        elif topic == TOPICS["object"]:
            lost = msg.get("lost", False)
            if not isinstance(lost, bool):
                self.fail(f"{where}/lost", "true or false", repr(lost))
            pos = self.array(msg, "pos", (3,), where, allow_null=lost)
            quat = xyzw_to_wxyz(self.array(msg, "quat_xyzw", (4,), where, allow_null=lost))
            conf = 0.0 if lost else self.number(msg, "confidence", where)
            self.rows["object"].append((stamp, pos, quat, conf, lost))
        elif topic.startswith(EXTRAS_PREFIX) and len(topic) > len(EXTRAS_PREFIX):
            try:
                value = np.asarray(msg.get("value"))
            except (TypeError, ValueError, OverflowError):
                value = np.asarray(None)
            if value.dtype.kind not in "biuf":
                self.fail(f"{where}/value", "a number or nested list of numbers", repr(msg.get("value")))
            self.extras.setdefault(topic[len(EXTRAS_PREFIX):], []).append((stamp, value))
        else:
            self.fail(where, f"a topic in {HEADER_TOPIC}, {', '.join(TOPICS.values())}, {EXTRAS_PREFIX}<name>", topic)

    def add_header(self, msg: dict, where: str) -> None:
        if self.header is not None:
            self.fail(where, "one header", "a second one")
        if msg.get("schema") != SCHEMA or msg.get("schema_version") != SCHEMA_VERSION:
            self.fail(where, f"schema {SCHEMA!r} version {SCHEMA_VERSION}", f"{msg.get('schema')!r} {msg.get('schema_version')!r}")
        if not isinstance(msg.get("demo_id"), str) or not msg["demo_id"]:
            self.fail(f"{where}/demo_id", "a non-empty string", repr(msg.get("demo_id")))
        if msg.get("kind", "demo") not in ("demo", "calibration"):
            self.fail(f"{where}/kind", "'demo' or 'calibration'", repr(msg.get("kind")))
        obj = msg.get("object")
        if not (obj is None or isinstance(obj, str)) or (obj is None and msg.get("kind", "demo") == "demo"):
            self.fail(f"{where}/object", "an object name (null only for calibration)", repr(obj))
        devices = msg.get("devices", DEFAULT_DEVICES)
        if not isinstance(devices, dict) or set(devices) != set(STREAMS) or not all(isinstance(v, str) for v in devices.values()):
            self.fail(f"{where}/devices", f"a device name for each of {', '.join(STREAMS)}", repr(devices))
        self.header = msg

    def extras_device(self, name: str) -> str:
        devices = self.header.get("extras_devices", {})
        device = devices.get(name, "glove") if isinstance(devices, dict) else None
        if not isinstance(device, str):
            self.fail(f"{HEADER_TOPIC}/extras_devices", "a device name per extra stream", repr(devices))
        return device

    def streams(self) -> Streams:
        if self.header is None:
            self.fail("/", f"a {HEADER_TOPIC} message", "none")
        h = self.header
        s = Streams(demo_id=h["demo_id"], object=h.get("object"), kind=h.get("kind", "demo"), devices=dict(h.get("devices", DEFAULT_DEVICES)))
        if self.rows["tactile"]:
            s.tactile_t = np.array([r[0] for r in self.rows["tactile"]])
            s.tactile = np.stack([r[1] for r in self.rows["tactile"]])
        if self.rows["fingertips"]:
            s.fingertip_t, s.fingertip_pos, s.fingertip_quat, s.fingertip_conf = (
                np.array([r[k] for r in self.rows["fingertips"]]) for k in range(4))
        if self.rows["tracker"]:
            s.tracker_t, s.tracker_pos, s.tracker_quat = (np.array([r[k] for r in self.rows["tracker"]]) for k in range(3))
        if self.rows["object"]:
            s.object_t, s.object_pos, s.object_quat, s.object_conf = (
                np.array([r[k] for r in self.rows["object"]], dtype=float) for k in range(4))
            s.object_lost = np.array([r[4] for r in self.rows["object"]], bool)
        for name, rows in self.extras.items():
            shapes = {r[1].shape for r in rows}
            if len(shapes) != 1:
                self.fail(f"{EXTRAS_PREFIX}{name}", "values of one shape", sorted(shapes))
            s.extras[name] = (self.extras_device(name), np.array([r[0] for r in rows]), np.stack([r[1] for r in rows]))
        return s


def detect_format(path: str | Path) -> str:
    """'mcap' or 'jsonl' from the file's first bytes (MCAP magic `\\x89MCAP`)."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as err:
        raise DextagError(f"{path}: expected a readable recording, found {err.strerror}") from None
    if head.startswith(b"\x89MCAP"):
        return "mcap"
    if head.lstrip()[:1] == b"{":
        return "jsonl"
    raise DextagError(f"{path}: expected a JSONL or MCAP glove recording, found another file type")


def _read_jsonl(path: str, reader: _Reader) -> None:
    with open(path, "rb") as f:
        for lineno, raw in enumerate(f, start=1):
            if not raw.strip():
                continue
            try:
                msg = json.loads(raw)
            except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
                reader.fail(f"line {lineno}", "one JSON object per line", getattr(err, "msg", type(err).__name__))
            if not isinstance(msg, dict):
                reader.fail(f"line {lineno}", "a JSON object", type(msg).__name__)
            reader.add(msg.pop("topic", None), msg, f"line {lineno}")


def _read_mcap(path: str, reader: _Reader) -> None:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        try:
            messages = list(make_reader(f).iter_messages(log_time_order=False))  # order: by stamp later
        except Exception as err:  # noqa: BLE001 -- the mcap parser raises many types on damaged input
            reader.fail("/", "a readable MCAP file", f"a damaged one ({type(err).__name__})")
    messages.sort(key=lambda m: m[1].topic != HEADER_TOPIC)  # the header first, the rest in file order
    for k, (_, channel, message) in enumerate(messages):
        if channel.message_encoding != "json":
            reader.fail(f"message {k}", "json message encoding", channel.message_encoding)
        try:
            msg = json.loads(message.data)
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
            reader.fail(f"message {k}", "a JSON payload", type(err).__name__)
        reader.add(channel.topic, msg, f"message {k}")


def read_recording(path: str | Path, fmt: str = "auto") -> Streams:
    """Parse a JSONL or MCAP glove recording. Raises `DextagError` (one line) for any bad content."""
    path = str(path)
    fmt = detect_format(path) if fmt == "auto" else fmt
    if fmt not in FORMATS:
        raise DextagError(f"{path}: expected format in auto, {', '.join(FORMATS)}, found {fmt!r}")
    reader = _Reader(path)
    (_read_mcap if fmt == "mcap" else _read_jsonl)(path, reader)
    return reader.streams()
