"""The fixed-rate deploy loop: read → check → observe → policy → clamp → send, every 1/rate_hz s.

Safety: every reading is checked (`robot.check_state`, `robot.check_cloud`), every target is clamped
(`safety.clamp_command`) before it is sent, and on sensor loss, an unsafe command or any exception
the loop calls `robot.hold()` before anything else. Sensor loss and unsafe commands end the run with
`LoopReport.stopped` set; other exceptions are re-raised after holding (they are bugs).
The clock and sleep are injectable: the sim runs on its own clock without sleeping.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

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


@dataclass(frozen=True)
class LoopConfig:
    rate_hz: float = 1.0 / CONTROL_DT  # 50 Hz, the env's control rate
    max_state_age: float = 0.1  # s
    max_cloud_age: float = 0.2  # s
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
                 on_step: Callable[[int, RobotState], None] | None = None):
        self.robot, self.policy, self.obs, self.limits, self.cfg = robot, policy, obs, limits, cfg
        self.cloud, self.clock, self.sleep, self.on_step = cloud, clock, sleep, on_step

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
                state = self.robot.read()
                check_state(state, now, self.cfg.max_state_age)
                cloud = None
                if self.cloud is not None:
                    cloud = self.cloud.get()
                    check_cloud(cloud, now, self.cfg.max_cloud_age)
                action = np.asarray(self.policy(self.obs.build(step, state, cloud)), np.float64).reshape(-1)
                cmd = clamp_command(self.obs.action_to_target(action), last, self.limits, dt)
                self.robot.send(cmd)
                last = cmd
                report.commands.append(cmd)
                report.steps += 1
                self.obs.record(state, action)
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
