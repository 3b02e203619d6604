"""The fixed-rate deploy loop: read → check → observe → policy → clamp → send, every 1/rate_hz s.

Safety: every reading is checked (`robot.check_state`, `robot.check_cloud`), every target is clamped
(`safety.clamp_command`) before it is sent, and on sensor loss, an unsafe command or any exception
the loop calls `robot.hold()` before anything else. Sensor loss and unsafe commands end the run with
`LoopReport.stopped` set; other exceptions are re-raised after holding (they are bugs).
The clock and sleep are injectable: the sim runs on its own clock without sleeping.
Every step is handed to the `recorders` as a `StepRecord` (the MCAP log `deploy.log`, the timing summary
`deploy.timing`): what was read and sent, and each stage's compute time (wall clock, `time.perf_counter`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

import numpy as np

from dextag.constants import CONTROL_DT
from dextag.deploy.robot import PointCloud, PointCloudProvider, Robot, RobotState, SensorLost, check_cloud, check_state
from dextag.deploy.safety import SafetyLimits, UnsafeCommand, clamp_command


class ObsBuilder(Protocol):
    def reset(self, state: RobotState) -> None: ...

    def build(self, step: int, state: RobotState, cloud: PointCloud | None) -> dict[str, np.ndarray]: ...

    def action_to_target(self, action: np.ndarray) -> np.ndarray: ...

    def record(self, state: RobotState, action: np.ndarray) -> None: ...


Policy = Callable[[dict[str, np.ndarray]], np.ndarray]  # obs (batch 1) → (27,) normalised action in [-1, 1]


@dataclass
class StepRecord:
    """One control period: its inputs, outputs and stage latencies."""

    step: int
    stamp: float  # s, loop clock at the start of the period
    state: RobotState
    cloud: PointCloud | None
    obs: dict[str, np.ndarray]
    action: np.ndarray  # (27,) normalised, as the policy returned it
    command: np.ndarray  # (27,) rad, clamped, sent
    latency: dict[str, float]  # s of wall time: read, camera, observe, policy, send


class StepRecorder(Protocol):
    def step(self, record: StepRecord) -> None: ...


@dataclass(frozen=True)
class LoopConfig:
    rate_hz: float = 1.0 / CONTROL_DT  # 50 Hz, the env's control rate
    max_state_age: float = 0.1  # s
    max_cloud_age: float = 0.2  # s
    max_pose_age: float = 0.3  # s: an older object-pose estimate stops a run that uses it (tip feedback)
    resync_after: float = 0.1  # s late: restart the schedule instead of trying to catch up


@dataclass
class LoopReport:
    steps: int = 0
    overruns: int = 0  # periods that ended late
    max_lateness: float = 0.0  # s
    stopped: str | None = None  # reason, when stopped early by a safety check
    commands: list[np.ndarray] = field(default_factory=list)  # sent (27,) targets, rad


class ControlLoop:
    def __init__(self, robot: Robot, policy: Policy, obs: ObsBuilder, limits: SafetyLimits,
                 cfg: LoopConfig = LoopConfig(), cloud: PointCloudProvider | None = None,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                 on_step: Callable[[int, RobotState], None] | None = None, recorders: Sequence[StepRecorder] = ()):
        self.robot, self.policy, self.obs, self.limits, self.cfg = robot, policy, obs, limits, cfg
        self.cloud, self.clock, self.sleep, self.on_step = cloud, clock, sleep, on_step
        self.recorders = tuple(recorders)

    def run(self, n_steps: int) -> LoopReport:
        dt = 1.0 / self.cfg.rate_hz
        report = LoopReport()
        try:
            state = self.robot.read()
            check_state(state, self.clock(), self.cfg.max_state_age)
            last = np.asarray(state.qpos, np.float64).copy()
            self.obs.reset(state)
            deadline = self.clock()
            for step in range(n_steps):
                now = self.clock()
                t0 = time.perf_counter()
                state = self.robot.read()
                check_state(state, now, self.cfg.max_state_age)
                t1 = time.perf_counter()
                cloud = None
                if self.cloud is not None:
                    cloud = self.cloud.get()
                    check_cloud(cloud, now, self.cfg.max_cloud_age)
                t2 = time.perf_counter()
                obs = self.obs.build(step, state, cloud)
                t3 = time.perf_counter()
                action = np.asarray(self.policy(obs), np.float64).reshape(-1)
                t4 = time.perf_counter()
                cmd = clamp_command(self.obs.action_to_target(action), last, self.limits, dt)
                self.robot.send(cmd)
                t5 = time.perf_counter()
                last = cmd
                report.commands.append(cmd)
                report.steps += 1
                self.obs.record(state, action)
                if self.recorders:
                    record = StepRecord(step, now, state, cloud, obs, action, cmd,
                                        {"read": t1 - t0, "camera": t2 - t1, "observe": t3 - t2, "policy": t4 - t3,
                                         "send": t5 - t4})
                    for recorder in self.recorders:
                        recorder.step(record)
                if self.on_step is not None:
                    self.on_step(step, state)
                deadline += dt
                wait = deadline - self.clock()
                if wait > 0:
                    self.sleep(wait)
                else:
                    report.overruns += 1
                    report.max_lateness = max(report.max_lateness, -wait)
                    if -wait > self.cfg.resync_after:
                        deadline = self.clock()
        except (SensorLost, UnsafeCommand) as err:
            self.robot.hold()
            report.stopped = f"{type(err).__name__}: {err}"
        except BaseException:
            self.robot.hold()
            raise
        return report
