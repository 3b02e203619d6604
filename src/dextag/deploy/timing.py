"""The loop's timing, for checking a cell before enabling motion (`dextag deploy --dry-run` prints it).

`LoopTiming` is a `StepRecorder`: per step the wall-clock latency of each stage (read, camera, observe, policy,
send; `add_latency` for stages outside the loop, e.g. the pose estimate), the age of each observation at the
start of the period (joint reading, point cloud, object pose: loop clock minus the observation's stamp) and
the period's start on the loop clock, from which the achieved rate follows. `summary()` is a dict (also
stored in the deploy log's end event), `format()` three lines.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from dextag.deploy.loop import StepRecord


class LoopTiming:
    def __init__(self, rate_hz: float):
        self.rate_hz = rate_hz
        self.latency: dict[str, list[float]] = defaultdict(list)
        self.age: dict[str, list[float]] = defaultdict(list)
        self.stamps: list[float] = []

    def step(self, record: StepRecord) -> None:
        self.stamps.append(record.stamp)
        for name, seconds in record.latency.items():
            self.latency[name].append(seconds)
        self.age["joints"].append(record.stamp - record.state.stamp)
        if record.cloud is not None:
            self.age["cloud"].append(record.stamp - record.cloud.stamp)

    def add_latency(self, name: str, seconds: float) -> None:
        self.latency[name].append(seconds)

    def add_age(self, name: str, seconds: float) -> None:
        self.age[name].append(seconds)

    def achieved_hz(self) -> float | None:
        if len(self.stamps) < 2 or self.stamps[-1] <= self.stamps[0]:
            return None
        return (len(self.stamps) - 1) / (self.stamps[-1] - self.stamps[0])

    def summary(self) -> dict:
        def ms(values):
            v = 1e3 * np.asarray(values)
            return {"mean": round(float(v.mean()), 3), "p95": round(float(np.percentile(v, 95)), 3),
                    "max": round(float(v.max()), 3)}

        rate = self.achieved_hz()
        return {"steps": len(self.stamps), "rate_hz": self.rate_hz, "achieved_hz": None if rate is None else round(rate, 2),
                "age_ms": {k: ms(v) for k, v in self.age.items() if v},
                "latency_ms": {k: ms(v) for k, v in self.latency.items() if v}}

    def format(self) -> str:
        s = self.summary()
        achieved = "n/a" if s["achieved_hz"] is None else f"{s['achieved_hz']:.1f} Hz"
        lines = [f"loop: {s['steps']} periods, {achieved} achieved of {self.rate_hz:g} Hz"]
        lines.append("observation age ms (mean / p95 / max): " + ", ".join(
            f"{k} {v['mean']:.1f} / {v['p95']:.1f} / {v['max']:.1f}" for k, v in s["age_ms"].items()))
        lines.append("stage latency ms (mean / p95 / max): " + ", ".join(
            f"{k} {v['mean']:.2f} / {v['p95']:.2f} / {v['max']:.2f}" for k, v in s["latency_ms"].items()))
        return "\n".join(lines)
