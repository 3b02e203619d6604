"""The hardware session: a student on the xArm7 + WUJI hand (`ArmHandRobot`), real sensors, refusal without them.

A run that moves the robot needs a real point cloud (`HardwareSensors.cloud`, e.g. `live_sensors.DepthCameraCloud`
on a RealSense) and, when the tip feedback is on, an object-pose source; without them `check_sensors` raises
one `DextagError` line **before anything connects to the robot**. `FixedPointCloud` (every point at the
object's start) exists only for `--dry-run`, which never moves anything. With a pose source the target path is
anchored to the object's observed start pose (`anchor.anchor_target`, in the table plane), and the pose drives
the tip feedback of a writing target (`deploy.tip_feedback`); an estimate older than `LoopConfig.max_pose_age`
stops the run (sensor loss). Every step goes to the recorders (the MCAP log, the timing summary).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from dextag.deploy.anchor import anchor_target
from dextag.deploy.live_sensors import HardwareSensors, ObjectPoseSource
from dextag.deploy.log import DeployLog
from dextag.deploy.loop import ControlLoop, LoopConfig, LoopReport
from dextag.deploy.obs import MujocoWristFK, StudentObsBuilder
from dextag.deploy.robot import PointCloud, RobotState, SensorLost
from dextag.deploy.run import Target, sim_scene, tip_feedback
from dextag.deploy.safety import SafetyLimits
from dextag.deploy.timing import LoopTiming
from dextag.deploy.tip_feedback import TipFeedbackConfig
from dextag.errors import DextagError


class FixedPointCloud:
    """Rehearsal provider for `--dry-run` without a camera: every point at `pos`. Never drives a real robot."""

    def __init__(self, pos: np.ndarray, n_points: int, clock):
        self.points, self.clock = np.tile(np.asarray(pos, np.float64), (n_points, 1)), clock

    def get(self) -> PointCloud:
        return PointCloud(points=self.points.copy(), stamp=self.clock())


@dataclass(frozen=True)
class HardwareSessionConfig:
    dry_run: bool = False
    loop: LoopConfig = field(default_factory=LoopConfig)
    velocity_scale: float = 0.3
    tip_feedback: TipFeedbackConfig = field(default_factory=TipFeedbackConfig)  # a writing target's (gain 0: off)
    anchor_to_object: bool = True  # with a pose source: move the target path to the object's observed start
    max_anchor_shift: float = 0.1  # m (+ rad): a larger anchor is a calibration or placement error, refused
    first_observation_timeout: float = 3.0  # s to wait for the first cloud and object pose before refusing


def needs_pose(target: Target, cfg: HardwareSessionConfig) -> list[str]:
    """What of this session needs the object's pose."""
    return ["the tip feedback (--writing.tip-feedback.gain > 0)"] if (cfg.tip_feedback.gain > 0
                                                                       and target.is_writing) else []


def check_sensors(target: Target, cfg: HardwareSessionConfig, has_cloud: bool, has_pose: bool) -> None:
    """Refuse (one `DextagError` line) a run that would move the robot without the observations it needs."""
    if cfg.dry_run:
        return
    if not has_cloud:
        raise DextagError("deploy --robot xarm:camera: expected a point-cloud source for a run that moves the robot "
                          "(--camera realsense --camera-calibration FILE), found none; a stand-in cloud is for "
                          "--dry-run only")
    need = needs_pose(target, cfg)
    if need and not has_pose:
        raise DextagError(f"deploy --robot xarm:object-poses: expected an object-pose source for {need[0]} "
                          "(--object-poses DIR or --pose-source MODULE:FACTORY, with --pose-calibration FILE), "
                          "found none; or turn it off (--paper)")


class WatchedRobot:
    """A `Robot` that keeps its newest reading (a wrist camera is placed with the palm pose of it)."""

    def __init__(self, robot):
        self.robot, self.last = robot, None
        self.joint_names = robot.joint_names

    def connect(self) -> None:
        self.robot.connect()

    def read(self) -> RobotState:
        self.last = self.robot.read()
        return self.last

    def send(self, q) -> None:
        self.robot.send(q)

    def hold(self) -> None:
        self.robot.hold()

    def close(self) -> None:
        self.robot.close()


def first_reading(get: Callable, what: str, timeout: float, clock: Callable[[], float] = time.monotonic,
                  sleep: Callable[[float], None] = time.sleep):
    """The first non-None `get()` within `timeout` s (a camera or estimator warming up), else a `DextagError`."""
    start = clock()
    while clock() - start <= timeout:
        got = get()
        if got is not None:
            return got
        sleep(0.01)
    raise DextagError(f"deploy:{what}: expected a first reading within {timeout:g} s before the run, found none")


def run_hardware(policy, target: Target, robot, n_points: int, sensors: HardwareSensors,
                 cfg: HardwareSessionConfig = HardwareSessionConfig(), log: DeployLog | None = None,
                 timing: LoopTiming | None = None, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, notes: list[str] | None = None) -> LoopReport:
    """Stream the policy to `robot` at the loop rate (FK of the scene gives the wrist pose). Refuses before
    `robot.connect()` when a needed sensor is missing; `notes` collects what the dry run left out."""
    notes = notes if notes is not None else []
    check_sensors(target, cfg, sensors.cloud is not None, sensors.pose is not None)
    feedback_cfg = cfg.tip_feedback
    if needs_pose(target, cfg) and sensors.pose is None:  # only a dry run gets here
        notes.append("dry run without an object-pose source: tip feedback off")
        feedback_cfg = TipFeedbackConfig()
    if sensors.pose is not None and cfg.anchor_to_object:
        pose = first_reading(sensors.pose.get, "object-poses", cfg.first_observation_timeout, clock, sleep)
        target, shift, turn = anchor_target(target, pose.pos, pose.quat)
        if shift + turn > cfg.max_anchor_shift:
            raise DextagError(f"deploy:object-poses: expected the object within {cfg.max_anchor_shift:g} (m + rad) "
                              f"of the target's start, found it {1e3 * shift:.0f} mm and {np.degrees(turn):.1f} deg "
                              "away (placement or calibration?)")
        notes.append(f"target anchored to the observed object: {1e3 * shift:.1f} mm, {np.degrees(turn):.2f} deg")
    cloud = sensors.cloud
    if cloud is not None:
        first_reading(cloud.get, "camera", cfg.first_observation_timeout, clock, sleep)
    else:
        notes.append("dry run without a camera: a fixed stand-in cloud at the object's start")
        cloud = FixedPointCloud(target.pos[0], n_points, clock)
    low, high = policy.ctrl_range
    obs = StudentObsBuilder(target.pos, target.quat, low, high, wrist_fk=MujocoWristFK(sim_scene(target.object)))
    feedback = tip_feedback(target, feedback_cfg)
    if log is not None:
        log.start_attempt(0, target.object, target.pos[0], target.quat[0], sim=None)

    def on_step(step: int, _state) -> None:
        if sensors.pose is None:
            return
        t0 = time.perf_counter()
        pose = sensors.pose.get()
        if timing is not None:
            timing.add_latency("pose", time.perf_counter() - t0)
        if pose is None:
            if feedback is not None:
                raise SensorLost("object pose: none received")
            return
        age = clock() - pose.stamp
        if timing is not None:
            timing.add_age("object_pose", age)
        if log is not None:
            log.object_pose(step + 1, pose.stamp, pose.pos, pose.quat, source="estimator")
        if feedback is not None:
            if age > cfg.loop.max_pose_age:
                raise SensorLost(f"object pose is {age:.3f} s old (limit {cfg.loop.max_pose_age:.3f} s)")
            obs.path_offset = feedback.update(step + 1, pose.pos, pose.quat)

    recorders = tuple(r for r in (timing, log) if r is not None)
    robot.connect()
    try:
        if log is not None:
            log.event("start", {"dry_run": cfg.dry_run, "sensors": sensors.describe, "notes": notes}, step=0,
                      stamp=clock())
        report = ControlLoop(robot, policy, obs, SafetyLimits.default(cfg.velocity_scale), cfg.loop, cloud=cloud,
                             clock=clock, sleep=sleep, on_step=on_step, recorders=recorders).run(len(target.pos) - 1)
        if log is not None and report.stopped:
            log.event("stopped", report.stopped, step=report.steps, stamp=clock())
        return report
    finally:
        robot.hold()
        robot.close()
