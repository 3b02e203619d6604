"""`dextag deploy --robot sim|xarm --policy model.onnx --traj traj.h5`: run a policy over a target
object trajectory; in sim, print the Pickup / Grasp pose / Place stage table (best-of-3, per attempt).
Every run writes an MCAP log (`deploy.log`, `--log`); `dextag deploy replay LOG` plays one back in sim.
A hardware run that moves the robot needs the cell's camera (and pose estimator for the tip feedback):
without them it stops before connecting (`deploy.hardware_session`); `--dry-run` prints the loop's timing."""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from pathlib import Path
from typing import Literal

import numpy as np
import tyro

from dextag.constants import CONTROL_DT
from dextag.deploy import replay
from dextag.deploy.hardware import ArmHandRobot, WujiHand, XArm7
from dextag.deploy.hardware_session import HardwareSessionConfig, WatchedRobot, check_sensors, run_hardware
from dextag.deploy.live_sensors import CellConfig
from dextag.deploy.log import DeployLog
from dextag.deploy.metrics import COVER_RADIUS, STAGES, format_stage_table
from dextag.deploy.obs import MujocoWristFK
from dextag.deploy.onnx_io import OnnxPolicy
from dextag.deploy.run import SimSessionConfig, Target, camera_from_manifest, home_qpos, load_target, run_sim, sim_scene
from dextag.deploy.sim_robot import SimRobotConfig
from dextag.deploy.start import demo_relative_start
from dextag.deploy.tip_feedback import TipFeedbackConfig
from dextag.errors import DextagError
from dextag.deploy.timing import LoopTiming
from dextag.paths.segments import point_world
from dextag.sensors.depth import pose_matrix
from dextag.traj.io import pen_tip_local
from dextag.traj.plot import plot_writing
from dextag.utils.atomic import write_text_atomic


@dataclass
class WritingAids:
    """What a writing target gets on top of the student (not in the paper). Measured with the HELLO student,
    3 attempts (results/pen_letters/hello_feedback): the whole word in 3/3 attempts with both, 1/3 with the tip
    feedback alone, 0/3 with neither; the tip 4.3-4.4 mm from the letters with both, 38-40 mm without."""

    # PI feedback from the pen tip to the commanded path (`deploy.tip_feedback`; needs the object pose)
    tip_feedback: TipFeedbackConfig = field(default_factory=lambda: TipFeedbackConfig(gain=3.0, proportional=1.0))
    noslip: int = 10  # MuJoCo noslip iterations in the sim grasp (the pen crept 10 mm / 24 deg in 14 s without)


@dataclass
class Args:
    policy: Path  # ONNX model with its .json manifest (`dextag export`)
    traj: Path  # target trajectory, Demo HDF5 (`dextag traj`, or a dataset)
    robot: Literal["sim", "xarm"] = "sim"
    demo: str | None = None  # demo id in TRAJ (default: the first)
    attempts: int = 3  # sim: best-of-N protocol
    latency_steps: int = 0  # sim: command latency in control periods
    joint_noise: float = 0.0  # sim: joint reading noise, rad
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # sim: object placement offset dx m, dy m, dyaw rad
    video: Path | None = None  # sim: MP4 of the first attempt
    start_from: Path | None = None  # sim: retargeted references; start where the closest-oriented one started
    # relative to the object (`deploy.start`), as in the student's training; default: the `home` keyframe
    dry_run: bool = False  # xarm: never import the SDKs or move anything; log commands, print the loop's timing
    xarm_ip: str = "192.168.1.185"
    cell: tyro.conf.OmitArgPrefixes[CellConfig] = field(default_factory=CellConfig)  # xarm: camera, pose estimator
    anchor: bool = True  # xarm with object poses: move the target path to the object's observed start
    log: Path | None = None  # the run's MCAP log (default runs/deploy/<UTC time>_<demo>_<robot>.mcap)
    velocity_scale: float = 0.3  # xarm: fraction of the joint velocity limits the clamp allows
    out: Path | None = None  # JSON with the stage table and per-attempt results
    writing_png: Path | None = None  # sim, writing target: planned vs written tip path of every attempt
    writing: WritingAids = field(default_factory=WritingAids)  # sim, writing targets only (not the paper's)
    paper: bool = False  # the paper's student alone: no writing aids on a writing target
    seed: int = 0


def main(argv: list[str]) -> int:
    import torch

    if argv[:1] == ["replay"]:
        return replay.main(argv[1:])
    args = tyro.cli(Args, args=argv)
    torch.set_num_threads(1)  # per-step work is tiny; a real-time loop must not wait on a thread pool
    target = load_target(args.traj, args.demo)
    aids = args.writing if target.is_writing and not args.paper else WritingAids(TipFeedbackConfig(), 0)
    hw_cfg = HardwareSessionConfig(dry_run=args.dry_run, velocity_scale=args.velocity_scale,
                                   tip_feedback=aids.tip_feedback, anchor_to_object=args.anchor)
    if args.robot == "xarm":  # refuse before anything starts, let alone connects
        args.cell.check()
        check_sensors(target, hw_cfg, args.cell.has_cloud, args.cell.has_pose)
    policy = OnnxPolicy(args.policy)
    if policy.manifest.get("kind") != "student":
        raise DextagError(f"{args.policy}:kind: expected a student model (the teacher needs privileged tactile and "
                          f"object state a robot does not have), found {policy.manifest.get('kind')!r}")
    print(f"target {target.demo_id} ({target.object}): {len(target.pos)} frames; policy {args.policy} "
          f"({policy.manifest.get('kind')})")
    n_points = next(i["shape"][1] for i in policy.manifest["inputs"] if i["name"] == "student_points")
    log = DeployLog(args.log or Path("runs/deploy") / f"{time.strftime('%Y%m%d-%H%M%S')}_{target.demo_id}_"
                                                     f"{args.robot}.mcap",
                    {"robot": args.robot, "dry_run": args.dry_run, "policy": str(args.policy), "n_points": n_points,
                     "target": {"traj": str(args.traj), "demo": target.demo_id, "object": target.object},
                     "control_rate_hz": 1.0 / CONTROL_DT})
    try:
        if args.robot == "xarm":
            return _hardware(args, policy, target, hw_cfg, n_points, log)
        return _sim(args, policy, target, aids, log)
    finally:
        print(f"log: {log.close()}")


def _hardware(args: Args, policy, target: Target, cfg: HardwareSessionConfig, n_points: int, log: DeployLog) -> int:
    model = sim_scene(target.object)
    fk, home = MujocoWristFK(model), home_qpos(target.object)
    robot = WatchedRobot(ArmHandRobot(XArm7(args.xarm_ip, dry_run=args.dry_run), WujiHand(dry_run=args.dry_run),
                                      q_init=home))

    def palm_in_world() -> np.ndarray:
        return pose_matrix(*fk(home if robot.last is None else robot.last.qpos))

    base = model.body("link_base")  # a child of the world body: its model pose is its world pose
    sensors = args.cell.build(camera_from_manifest(policy.manifest), palm_in_world,
                              pose_matrix(base.pos, base.quat))
    timing, notes = LoopTiming(cfg.loop.rate_hz), list(sensors.notes)
    print(f"sensors: {sensors.describe}")
    try:
        report = run_hardware(policy, target, robot, n_points, sensors, cfg, log=log, timing=timing,
                              notes=notes)
    finally:
        sensors.close()
    for note in notes:
        print(f"note: {note}")
    print(f"sent {report.steps} commands, {report.overruns} late periods (max {1e3 * report.max_lateness:.1f} ms)"
          + (f"; stopped: {report.stopped}" if report.stopped else ""))
    print(timing.format())
    log.event("end", {"steps": report.steps, "stopped": report.stopped, "timing": timing.summary()})
    return 0 if report.stopped is None else 1


def _sim(args: Args, policy, target: Target, aids: WritingAids, log: DeployLog) -> int:
    import json

    start = None
    if args.start_from is not None:
        start, start_id = demo_relative_start(sim_scene(target.object), target.pos[0], target.quat[0],
                                              args.start_from)
        print(f"start: the palm placed relative to the object as in {args.start_from}:{start_id} (frame 0)")
    if target.is_writing:
        print(f"writing aids: {'off (--paper)' if args.paper else aids}")
    cfg = SimSessionConfig(attempts=args.attempts, video=args.video, seed=args.seed, start_qpos=start,
                           tip_feedback=aids.tip_feedback,
                           robot=SimRobotConfig(latency_steps=args.latency_steps, joint_noise_std=args.joint_noise,
                                                noslip_iterations=aids.noslip,
                                                placement_offset=args.offset, seed=args.seed))
    results, table = run_sim(policy, target, cfg, log=log)
    log.event("end", {"table": table})
    for i, r in enumerate(results):
        reached = STAGES[r.stage - 1] if r.stage else "none"
        print(f"attempt {i + 1}: furthest stage {reached} after {r.steps} steps, {100 * r.tracked:.1f} % of the"
              " trajectory tracked"
              + (f" (stopped: {r.stopped})" if r.stopped else ""))
        if r.writing and r.writing["pen_down_frames"] and r.writing["tip_xy_error_mean_mm"] is None:
            print(f"  writing: none of the {r.writing['pen_down_frames']} pen-down frames before the first miss")
        elif r.writing and r.writing["pen_down_frames"]:
            w = r.writing
            print(f"  writing: {100 * w['written_share']:.0f} % of the {w['pen_down_frames']} pen-down frames "
                  f"before the first miss; on them the tip {w['tip_xy_error_mean_mm']} mm from the letters on "
                  f"average (95 %: {w['tip_xy_error_p95_mm']} mm), at the planned height "
                  f"{100 * w['tip_on_table_share']:.0f} % of all pen-down frames; ink within "
                  f"{1000 * COVER_RADIUS:.0f} mm of "
                  f"{100 * w['letters_covered_share']:.0f} % of the letters")
    print(format_stage_table(table))
    if args.writing_png is not None and target.pen_down is not None:
        tip_local = pen_tip_local(target.object)
        png = plot_writing(point_world(target.pos, target.quat, tip_local),
                           [point_world(r.object_pos, r.object_quat, tip_local) for r in results],
                           target.pen_down, 1.0 / CONTROL_DT, args.writing_png,
                           title=f"{target.demo_id}: {args.policy.name}")
        print(f"wrote {png}")
    if args.out:
        payload = {"target": target.demo_id, "table": table,
                   "attempts": [{"stage": r.stage, "steps": r.steps, "stopped": r.stopped,
                                 "tracked": round(r.tracked, 4), "writing": r.writing} for r in results]}
        write_text_atomic(args.out, json.dumps(payload, indent=2) + "\n")
    return 0
