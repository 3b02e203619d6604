"""Running a policy over a target object trajectory in sim: attempts, stage metrics, video, the deploy log.
The hardware session is `deploy.hardware_session`; `deploy/cli.py` only parses arguments."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dextag.assets.objects import get_object
from dextag.assets.scene import build_scene
from dextag.data.demo import PHASES
from dextag.data.store import open_dataset
from dextag.deploy.log import DeployLog
from dextag.deploy.loop import ControlLoop, LoopConfig, LoopReport
from dextag.deploy.metrics import STAGES, StageConfig, first_miss, furthest_stage, stage_table, writing_error
from dextag.deploy.obs import StudentObsBuilder
from dextag.deploy.safety import SafetyLimits
from dextag.deploy.sim_robot import SimPointCloud, SimRobot, SimRobotConfig
from dextag.deploy.tip_feedback import TipFeedback, TipFeedbackConfig
from dextag.errors import DextagError
from dextag.paths.segments import point_world, rotate_np
from dextag.sensors.camera import WristCameraConfig, add_wrist_camera
from dextag.traj.io import pen_tip_local
from dextag.utils.atomic import atomic_path


@dataclass
class Target:
    """The target object trajectory of one demo (rule-based or collected)."""

    demo_id: str
    object: str
    pos: np.ndarray  # (T,3) m world
    quat: np.ndarray  # (T,4) wxyz
    functional_start: int  # first frame of the functional phase (Grasp pose is scored there)
    pen_down: np.ndarray | None = None  # (T,) bool: a writing target's tip is on the table (`dextag traj pen`)
    functional: np.ndarray | None = None  # (T,) bool: the functional-phase frames

    @property
    def is_writing(self) -> bool:
        """A writing target: pen-down frames and a functional phase (`dextag traj pen`)."""
        return self.pen_down is not None and self.functional is not None and bool(self.functional.any())


def load_target(path: Path, demo_id: str | None = None) -> Target:
    ds = open_dataset(path)
    ids = list(ds.demo_ids)
    if demo_id is None:
        demo_id = ids[0]
    if demo_id not in ids:
        raise DextagError(f"{path}:demo: expected one of {', '.join(ids[:10])}, found {demo_id!r}")
    d = ds.load(demo_id)
    phase = d.phase if d.phase is not None else np.zeros(d.num_frames, np.int8)
    func = np.flatnonzero(phase == PHASES.index("functional"))
    down = d.extras.get("pen_down") if d.extras else None
    return Target(demo_id, d.object, d.object_pos, d.object_quat, int(func[0]) if len(func) else d.num_frames // 2,
                  None if down is None else np.asarray(down).astype(bool), phase == PHASES.index("functional"))


@dataclass
class SimSessionConfig:
    attempts: int = 3  # best-of-3 protocol
    offset_std: tuple[float, float, float] = (0.01, 0.01, 0.1)  # m, m, rad: placement error of attempts 2..n
    robot: SimRobotConfig = field(default_factory=SimRobotConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    velocity_scale: float = 1.0  # of the joints' velocity limits (safety clamp)
    video: Path | None = None  # MP4 of the first attempt
    video_every: int = 2  # frames
    seed: int = 0
    start_qpos: np.ndarray | None = None  # (27,) rad arm + hand at the start (`deploy.start`); None: `home`
    tip_feedback: TipFeedbackConfig = field(default_factory=TipFeedbackConfig)  # writing targets (opt-in)


@dataclass
class AttemptResult:
    stage: int
    steps: int
    stopped: str | None
    tracked: float  # share of the reference tracked within the limits before the first miss
    object_pos: np.ndarray
    object_quat: np.ndarray
    writing: dict | None = None  # a writing target: `metrics.writing_error` of this attempt


def sim_scene(object_name: str):
    spec = build_scene(object_name)
    add_wrist_camera(spec)
    return spec.compile()


def camera_from_manifest(manifest: dict):
    """The wrist camera the student was trained with (manifest `camera`), with its input's point count."""
    import dataclasses

    cam = manifest.get("camera") or {}
    cfg = WristCameraConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in cam.items()})
    n = next((i["shape"][1] for i in manifest["inputs"] if i["name"] == "student_points"), cfg.n_points)
    return dataclasses.replace(cfg, n_points=int(n))


def home_qpos(object_name: str) -> np.ndarray:
    """(27,) rad: the scene's `home` keyframe arm + hand joints (the dry-run robot starts there)."""
    model = sim_scene(object_name)
    return np.array(model.key_qpos[0][:27])


def run_sim(policy, target: Target, cfg: SimSessionConfig, camera_cfg=None, stage_cfg: StageConfig | None = None,
            log: DeployLog | None = None) -> tuple[list[AttemptResult], dict]:
    """Up to `attempts` runs of `policy` on the target in sim, stopping after a full Place; stage table. With a
    `log`, each attempt's setup, steps, object poses and stage events go into it (`dextag deploy replay`)."""
    import dataclasses

    model = sim_scene(target.object)
    camera_cfg = camera_cfg or camera_from_manifest(policy.manifest)
    stage_cfg = stage_cfg or StageConfig(symmetry_axis=get_object(target.object).symmetry_axis)
    low, high = policy.ctrl_range
    rng = np.random.default_rng(cfg.seed)
    results: list[AttemptResult] = []
    for k in range(cfg.attempts):
        offset = cfg.robot.placement_offset if k == 0 else tuple(
            np.asarray(cfg.robot.placement_offset) + rng.normal(0, 1, 3) * np.asarray(cfg.offset_std))
        robot = SimRobot(model, dataclasses.replace(cfg.robot, placement_offset=tuple(map(float, offset)),
                                                    seed=cfg.robot.seed + k))
        robot.reset(target.pos[0], target.quat[0], qpos=cfg.start_qpos)
        if log is not None:
            log.start_attempt(k, target.object, target.pos[0], target.quat[0], sim={
                "robot": dataclasses.asdict(robot.cfg),
                "start_qpos": None if cfg.start_qpos is None else [float(x) for x in cfg.start_qpos]})
            log.event("start", {"target": target.demo_id}, step=0, stamp=robot.time())
        cloud = SimPointCloud(robot, camera_cfg, seed=cfg.seed + k)
        obs = StudentObsBuilder(target.pos, target.quat, low, high)
        poses = [robot.object_pose()]
        frames: list[np.ndarray] = []
        renderer = _renderer(model) if (cfg.video is not None and k == 0) else None
        ink = None if target.pen_down is None else WritingView(target)
        feedback = tip_feedback(target, cfg.tip_feedback)

        def on_step(step, _state):
            poses.append(robot.object_pose())
            if log is not None:
                log.object_pose(step + 1, robot.time(), *poses[-1], source="sim")
            if feedback is not None:  # the robot is now at target frame step + 1
                obs.path_offset = feedback.update(step + 1, *poses[-1])
            if ink is not None:
                ink.write(*poses[-1])
            if renderer is not None and step % cfg.video_every == 0:
                renderer.update_scene(robot.data, camera="overview" if ink is None else ink.camera)
                if ink is not None:
                    ink.draw(renderer.scene)
                frames.append(renderer.render())

        loop = ControlLoop(robot, policy, obs, SafetyLimits.default(cfg.velocity_scale), cfg.loop, cloud=cloud,
                           clock=robot.time, sleep=lambda s: None, on_step=on_step,
                           recorders=() if log is None else (log,))
        report: LoopReport = loop.run(len(target.pos) - 1)
        pos = np.array([p for p, _ in poses])
        quat = np.array([q for _, q in poses])
        stage = furthest_stage(pos, quat, target.pos, target.quat, target.functional_start, stage_cfg)
        until = first_miss(pos, quat, target.pos, target.quat, stage_cfg)
        tracked = until / len(target.pos)
        writing = None if target.pen_down is None else writing_error(
            pos, quat, target.pos, target.quat, target.pen_down, pen_tip_local(target.object), until=until)
        results.append(AttemptResult(stage, report.steps, report.stopped, tracked, pos, quat, writing))
        if log is not None:
            if report.stopped:
                log.event("stopped", report.stopped, step=report.steps)
            log.event("stage", {"stage": stage, "name": STAGES[stage - 1] if stage else None,
                                "tracked": round(tracked, 4)}, step=report.steps)
        if renderer is not None:
            renderer.close()
            _write_video(cfg.video, frames, fps=50.0 / cfg.video_every)
        if stage == 3:
            break
    return results, stage_table({target.demo_id: [r.stage for r in results]})


def tip_feedback(target: Target, cfg: TipFeedbackConfig) -> TipFeedback | None:
    """The tip feedback of a writing target (None when off or not a writing target)."""
    if cfg.gain <= 0:
        return None
    if not target.is_writing:
        raise DextagError(f"{target.demo_id}:tip_feedback: expected a writing target (pen_down and a functional "
                          "phase, `dextag traj pen`), found none")
    return TipFeedback(cfg, target.pos, target.quat, target.functional, pen_tip_local(target.object))


def _renderer(model):
    import mujoco

    return mujoco.Renderer(model, 360, 480)


class WritingView:
    """The video of a writing target: a camera over the letters (looking along the letters' up direction, so
    they read upright), the planned strokes in light grey and ink (drawn on the table) where the pen points down
    with its tip within `ink_tol` of the planned writing height (on the table, or `write_height` above it)."""

    INK_RGBA = (0.05, 0.1, 0.6, 1.0)
    PLAN_RGBA = (0.75, 0.75, 0.75, 0.6)

    def __init__(self, target: Target, distance: float = 0.42, elevation_deg: float = -62.0, ink_tol: float = 0.004):
        import mujoco

        self.tip_local = pen_tip_local(target.object)
        planned = point_world(target.pos, target.quat, self.tip_local)
        down = planned[target.pen_down]
        self.plan_points = down[::3]
        self.write_z, self.ink_tol = float(np.median(down[:, 2])), ink_tol  # the tip height that leaves ink
        self.ink: list[np.ndarray] = []
        # the letters' baseline: the first to the last pen-down point; their up is 90 deg to its left
        base = down[-1, :2] - down[0, :2]
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.lookat[:] = [*down[:, :2].mean(0), 0.0]
        self.camera.distance, self.camera.elevation = distance, elevation_deg
        self.camera.azimuth = float(np.degrees(np.arctan2(base[1], base[0]))) + 90.0

    def write(self, pos: np.ndarray, quat: np.ndarray) -> None:
        offset = rotate_np(quat, self.tip_local)
        tip = pos + offset
        tip_down = offset[2] < -0.5 * np.linalg.norm(self.tip_local)  # not a pen lying flat
        at_height = abs(tip[2] - self.write_z) < self.ink_tol
        if tip_down and at_height and (not self.ink or np.linalg.norm(tip - self.ink[-1]) > 0.001):
            self.ink.append(tip.copy())

    def draw(self, scene) -> None:
        import mujoco

        for points, rgba, radius in ((self.plan_points, self.PLAN_RGBA, 0.0012), (self.ink, self.INK_RGBA, 0.0016)):
            for p in points:
                if scene.ngeom >= scene.maxgeom:
                    return
                mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0, 0]),
                                    np.array([p[0], p[1], 0.0005]), np.eye(3).reshape(-1), np.asarray(rgba, np.float32))
                scene.ngeom += 1


def _write_video(path: Path, frames: list[np.ndarray], fps: float) -> None:
    import shutil

    import mediapy

    if shutil.which("ffmpeg") is None:  # no system ffmpeg: the binary shipped by imageio-ffmpeg
        import imageio_ffmpeg

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())

    with atomic_path(path, suffix=".mp4") as tmp:
        mediapy.write_video(tmp, frames, fps=fps)
