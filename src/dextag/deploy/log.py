"""Every deploy run's record: an MCAP file (JSON messages, like the glove recordings), `dextag deploy replay`.

Topics (`stamp` s on the loop clock; arrays as JSON lists, bulk float32 arrays as base64 little-endian):
- `/deploy/header`      {schema "dextag.deploy_log", schema_version, robot, policy, target {traj, demo, object},
                         control_rate_hz, n_points, created_utc}
- `/deploy/attempt`     {attempt, object, start_pos [3], start_quat [4] wxyz (the target's start), sim: null or
                         {robot: SimRobotConfig fields, start_qpos [27] | null} (what a replay needs to rebuild it)}
- `/deploy/step`        {attempt, step, stamp, q_measured [27], qd_measured [27], q_commanded [27], action [27],
                         obs_f32le_b64 {group: base64} (every input but the points), latency_ms {stage: ms}}
- `/deploy/points`      {attempt, step, stamp, n, points_f32le_b64}: the world-frame cloud, every `points_every`
                         steps and every `len // points_keep`-th point (down-sampled)
- `/deploy/object_pose` {attempt, step, stamp, pos [3], quat [4] wxyz, source "sim" | "estimator"}
- `/deploy/event`       {attempt, step, stamp, kind ("start" | "stage" | "stopped" | "end" | "error"), detail}

The file is written as `PATH.partial` and renamed to PATH when closed, also after an error (a crash's log
is the one most worth reading): a file named PATH is always a finished MCAP.
"""

from __future__ import annotations

import base64
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dextag.deploy.loop import StepRecord
from dextag.errors import DextagError

SCHEMA = "dextag.deploy_log"
SCHEMA_VERSION = 1
TOPICS = ("header", "attempt", "step", "points", "object_pose", "event")
MAX_LOG_BYTES = 4 << 30


def b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, "<f4").tobytes()).decode("ascii")


def unb64(s: str, shape: tuple[int, ...]) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s, validate=True), "<f4").reshape(shape).astype(np.float64)


def _floats(a) -> list[float]:
    return [float(x) for x in np.asarray(a, np.float64).reshape(-1)]


class DeployLog:
    """MCAP writer of one deploy session; a `StepRecorder` (`step`) plus attempt / pose / event messages."""

    def __init__(self, path: Path, header: dict, points_every: int = 5, points_keep: int = 64):
        from mcap.writer import Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = self.path.with_name(self.path.name + ".partial")
        self.file = open(self.tmp, "wb")
        self.writer = Writer(self.file)
        self.writer.start(profile="", library="dextag")
        self.schema = self.writer.register_schema(name=SCHEMA, encoding="jsonschema",
                                                  data=json.dumps({"type": "object"}).encode())
        self.channels: dict[str, int] = {}
        self.points_every, self.points_keep = points_every, points_keep
        self.attempt, self.seq, self.last_stamp = 0, 0, 0.0
        self.write("header", 0.0, {"schema": SCHEMA, "schema_version": SCHEMA_VERSION,
                                   "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **header})

    def write(self, topic: str, stamp: float, payload: dict) -> None:
        if topic not in self.channels:
            self.channels[topic] = self.writer.register_channel(topic=f"/deploy/{topic}", message_encoding="json",
                                                                schema_id=self.schema)
        ns = max(int(round(stamp * 1e9)), 0)
        self.writer.add_message(self.channels[topic], log_time=ns, publish_time=ns, sequence=self.seq,
                                data=json.dumps(payload, allow_nan=True).encode())
        self.seq += 1
        self.last_stamp = stamp

    def start_attempt(self, attempt: int, object_name: str, start_pos, start_quat, sim: dict | None) -> None:
        self.attempt = attempt
        self.write("attempt", self.last_stamp, {"attempt": attempt, "object": object_name,
                                                "start_pos": _floats(start_pos), "start_quat": _floats(start_quat),
                                                "sim": sim})

    def step(self, r: StepRecord) -> None:
        self.write("step", r.stamp, {
            "attempt": self.attempt, "step": r.step, "stamp": r.stamp, "q_measured": _floats(r.state.qpos),
            "qd_measured": _floats(r.state.qvel), "q_commanded": _floats(r.command), "action": _floats(r.action),
            "obs_f32le_b64": {k: b64(v) for k, v in r.obs.items() if k != "student_points"},
            "latency_ms": {k: round(1e3 * v, 4) for k, v in r.latency.items()}})
        if r.cloud is not None and r.step % self.points_every == 0:
            pts = np.asarray(r.cloud.points)[::max(1, len(r.cloud.points) // self.points_keep)]
            self.write("points", r.stamp, {"attempt": self.attempt, "step": r.step, "stamp": r.cloud.stamp,
                                           "n": len(pts), "points_f32le_b64": b64(pts)})

    def object_pose(self, step: int, stamp: float, pos, quat, source: str) -> None:
        self.write("object_pose", stamp, {"attempt": self.attempt, "step": step, "stamp": stamp, "pos": _floats(pos),
                                          "quat": _floats(quat), "source": source})

    def event(self, kind: str, detail, step: int | None = None, stamp: float | None = None) -> None:
        stamp = self.last_stamp if stamp is None else stamp
        self.write("event", stamp, {"attempt": self.attempt, "step": step, "stamp": stamp, "kind": kind,
                                    "detail": detail})

    def close(self) -> Path:
        self.writer.finish()
        self.file.close()
        os.replace(self.tmp, self.path)
        return self.path


@dataclass
class LoggedAttempt:
    attempt: int
    object: str
    start_pos: np.ndarray
    start_quat: np.ndarray
    sim: dict | None
    q_measured: np.ndarray  # (n,27) rad
    q_commanded: np.ndarray  # (n,27) rad
    stamps: np.ndarray  # (n,) s
    object_pos: np.ndarray  # (m,3)
    object_steps: np.ndarray  # (m,)
    events: list[dict] = field(default_factory=list)


@dataclass
class DeployLogData:
    header: dict
    attempts: list[LoggedAttempt]


def read_deploy_log(path: str | Path) -> DeployLogData:
    """Parse a deploy log; a file that is not one: one `DextagError` line."""
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        raise DextagError(f"{path}: expected a deploy log (.mcap), found no file")
    if path.stat().st_size > MAX_LOG_BYTES:
        raise DextagError(f"{path}: expected a deploy log under {MAX_LOG_BYTES} bytes, found {path.stat().st_size}")
    header, attempts, rows = None, {}, {}
    with open(path, "rb") as f:
        try:
            messages = [(c.topic, json.loads(m.data)) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
        except Exception as err:  # noqa: BLE001 -- the mcap parser raises many types on damaged input
            raise DextagError(f"{path}: expected a readable MCAP deploy log, found {type(err).__name__}") from None
    for topic, msg in messages:
        name = topic.removeprefix("/deploy/")
        if name == "header":
            header = msg
            continue
        if header is None or header.get("schema") != SCHEMA:
            raise DextagError(f"{path}:/deploy/header: expected schema {SCHEMA!r} first, found "
                              f"{None if header is None else header.get('schema')!r}")
        try:
            if name == "attempt":
                attempts[msg["attempt"]] = msg
                rows[msg["attempt"]] = {"step": [], "pose": [], "event": []}
            elif name in ("step", "object_pose", "event"):
                rows[msg["attempt"]][{"object_pose": "pose"}.get(name, name)].append(msg)
        except (KeyError, TypeError):
            raise DextagError(f"{path}:{topic}: expected a message of an announced attempt, found {str(msg)[:60]}"
                              ) from None
    if header is None:
        raise DextagError(f"{path}:/deploy/header: expected a deploy log header, found none")
    out = []
    for k, a in sorted(attempts.items()):
        steps, poses = rows[k]["step"], rows[k]["pose"]
        try:
            out.append(LoggedAttempt(
                k, a["object"], np.asarray(a["start_pos"], float), np.asarray(a["start_quat"], float), a["sim"],
                np.array([s["q_measured"] for s in steps], float).reshape(-1, 27),
                np.array([s["q_commanded"] for s in steps], float).reshape(-1, 27),
                np.array([s["stamp"] for s in steps], float),
                np.array([p["pos"] for p in poses], float).reshape(-1, 3),
                np.array([p["step"] for p in poses], int), rows[k]["event"]))
        except (KeyError, TypeError, ValueError) as err:
            raise DextagError(f"{path}:attempt {k}: expected steps with 27 measured and commanded joints, found "
                              f"{type(err).__name__}: {str(err)[:60]}") from None
    return DeployLogData(header, out)
