"""A real cell: refusal without real observations, the MCAP log and its sim replay, the dry-run rehearsal with
live camera and pose providers, the object anchor."""

import json
import re

import mujoco
import numpy as np
import pytest
import torch

from dextag.data.camera_calibration import CameraCalibration
from dextag.data.importers.foundationpose import pose_to_matrix, write_pose_dir
from dextag.deploy.anchor import anchor_target
from dextag.deploy.hardware_session import HardwareSessionConfig, run_hardware
from dextag.deploy.live_sensors import HardwareSensors
from dextag.deploy.log import read_deploy_log
from dextag.deploy.onnx_io import OnnxPolicy, export_student
from dextag.deploy.replay import replay_attempt
from dextag.deploy.run import Target, load_target
from dextag.deploy.tip_feedback import TipFeedbackConfig
from dextag.errors import DextagError
from dextag.rl.student_models import StudentModelConfig, StudentPolicy

SMALL = StudentModelConfig(hidden=(64,), future_latent=16, point_hidden=(16,), point_latent=32)


@pytest.fixture(scope="module")
def policy_path(tmp_path_factory):
    torch.manual_seed(0)
    student = StudentPolicy(736, (16, 7), SMALL)
    student.update_normalization(torch.randn(64, 736) * 2 + 1, torch.randn(64, 16, 7))
    return export_student(student, tmp_path_factory.mktemp("onnx") / "student.onnx", n_points=64)


@pytest.fixture(scope="module")
def writing_traj(tmp_path_factory):
    """A short `dextag traj pen` target writing "I" (a writing target: the tip feedback needs object poses)."""
    from dextag.cli import main

    traj = tmp_path_factory.mktemp("traj") / "i.h5"
    assert main(["traj", "pen", "--out", str(traj), "--plan.text", "I", "--plan.hold-time", "0.1",
                 "--plan.transfer-time", "0.3", "--plan.transfer-speed", "0.5", "--plan.write-speed", "0.1",
                 "--plan.travel-speed", "0.2"]) == 0
    return traj


class RecordingRobot:
    """A fake arm + hand that records every call made to it (and would follow commands if it were driven)."""

    instances: list["RecordingRobot"] = []

    def __init__(self, *args, **kwargs):
        from dextag.deploy.robot import JOINT_NAMES

        self.joint_names, self.calls = JOINT_NAMES, [("init",)]
        RecordingRobot.instances.append(self)

    def __getattr__(self, name):  # connect, read, send, hold, close
        def call(*args):
            self.calls.append((name,))
        return call


def test_a_hardware_run_without_a_point_cloud_exits_2_before_connecting(policy_path, writing_traj, tmp_path, capsys,
                                                                         monkeypatch):
    from dextag.cli import main

    monkeypatch.setattr("dextag.deploy.cli.ArmHandRobot", RecordingRobot)
    RecordingRobot.instances.clear()
    code = main(["deploy", "--robot", "xarm", "--policy", str(policy_path), "--traj", str(writing_traj),
                 "--paper", "--log", str(tmp_path / "run.mcap")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "point-cloud source" in err and "--dry-run" in err
    assert RecordingRobot.instances == [] and not (tmp_path / "run.mcap").exists()  # nothing built, nothing written
    # the session itself refuses too, and never calls the robot
    robot = RecordingRobot()
    with pytest.raises(DextagError, match="point-cloud source"):
        run_hardware(OnnxPolicy(policy_path), load_target(writing_traj), robot, 64, HardwareSensors(),
                     HardwareSessionConfig(dry_run=False))
    assert robot.calls == [("init",)]


def test_tip_feedback_on_hardware_needs_an_object_pose_source(policy_path, writing_traj):
    from fakes import FakeClock, FakeCloud

    clock = FakeClock()
    robot = RecordingRobot()
    cfg = HardwareSessionConfig(dry_run=False, tip_feedback=TipFeedbackConfig(gain=3.0))
    with pytest.raises(DextagError, match="object-pose source for the tip feedback"):
        run_hardware(OnnxPolicy(policy_path), load_target(writing_traj), robot, 64,
                     HardwareSensors(cloud=FakeCloud(clock, n=64)), cfg)
    assert robot.calls == [("init",)]


@pytest.mark.parametrize("content, field", [("{}", "schema"), ("not json", "JSONDecodeError"),
                                            (CameraCalibration("palm", np.diag([1.0, 1, 1, 1]) * 2).to_json(),
                                             "last row")])
def test_a_bad_calibration_file_stops_a_deploy_with_one_line(policy_path, writing_traj, tmp_path, capsys, content,
                                                             field):
    from dextag.cli import main

    bad = tmp_path / "camera.json"
    bad.write_text(content)
    code = main(["deploy", "--robot", "xarm", "--dry-run", "--camera", "realsense", "--camera-calibration", str(bad),
                 "--policy", str(policy_path), "--traj", str(writing_traj), "--log", str(tmp_path / "l.mcap")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and str(bad) in err and field in err


def test_a_sim_run_writes_a_log_that_replays_to_the_same_joints(policy_path, writing_traj, tmp_path, capsys):
    from dextag.cli import main

    log_path = tmp_path / "sim.mcap"
    # latency, joint noise and a placement offset: the replay must rebuild all of them
    assert main(["deploy", "--robot", "sim", "--policy", str(policy_path), "--traj", str(writing_traj),
                 "--attempts", "2", "--latency-steps", "1", "--joint-noise", "0.002", "--offset", "0.01", "0", "0.1",
                 "--log", str(log_path)]) == 0
    assert f"log: {log_path}" in capsys.readouterr().out
    log = read_deploy_log(log_path)
    assert log.header["robot"] == "sim" and [a.attempt for a in log.attempts][:1] == [0]
    n_frames = len(load_target(writing_traj).pos)
    for a in log.attempts:
        assert a.q_commanded.shape == a.q_measured.shape == (n_frames - 1, 27)
        assert len(a.object_pos) == n_frames - 1 and any(e["kind"] == "stage" for e in a.events)
        result = replay_attempt(a)
        assert result.from_sim and result.steps == n_frames - 1
        assert result.max_error < 1e-4, (result.max_error, result.worst_joint, result.worst_step)
    assert main(["deploy", "replay", str(log_path), "--attempt", str(log.attempts[-1].attempt),
                 "--plot", str(tmp_path / "replay.png")]) == 0
    out = capsys.readouterr().out
    err = float(re.search(r"max \|q_replay - q_logged\| = (\S+) rad", out).group(1))
    assert err < 1e-4 and (tmp_path / "replay.png").stat().st_size > 1000
    # the log's point clouds are down-sampled world points, every 5th step
    from mcap.reader import make_reader

    with open(log_path, "rb") as f:
        points = [json.loads(m.data) for _, c, m in make_reader(f).iter_messages() if c.topic == "/deploy/points"]
    assert points and all(p["n"] == 64 and p["step"] % 5 == 0 for p in points)


def test_a_replay_that_does_not_reproduce_exits_1(policy_path, writing_traj, tmp_path, capsys):
    from dextag.cli import main

    log_path = tmp_path / "sim.mcap"
    assert main(["deploy", "--policy", str(policy_path), "--traj", str(writing_traj), "--attempts", "1",
                 "--log", str(log_path)]) == 0
    a = read_deploy_log(log_path).attempts[0]
    a.sim["robot"]["latency_steps"] = 3  # another robot than the one logged
    assert replay_attempt(a).max_error > 1e-3
    bad = tmp_path / "not_a_log.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n garbage")
    assert main(["deploy", "replay", str(bad)]) == 2
    assert capsys.readouterr().err.strip().count("\n") == 0


def _wrist_calibration(tmp_path, policy):
    from dextag.deploy.run import camera_from_manifest
    from dextag.sensors.depth import trained_camera_in_palm

    path = tmp_path / "wrist.json"
    path.write_text(CameraCalibration("palm", trained_camera_in_palm(camera_from_manifest(policy.manifest))).to_json())
    return path


def _overhead(tmp_path, target: Target, n: int = 400):
    """An overhead camera's FoundationPose directory: the target's start pose, 30 Hz, camera frame."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 0.9]
    cal = tmp_path / "overhead.json"
    cal.write_text(CameraCalibration("world", T).to_json())
    obj = pose_to_matrix(np.tile(target.pos[0] + [0.004, -0.003, 0.0], (n, 1)), np.tile(target.quat[0], (n, 1)))
    poses = write_pose_dir(tmp_path / "ob_in_cam", np.arange(n) / 30.0, np.linalg.inv(T) @ obj)
    return cal, poses


def test_dry_run_with_a_pose_estimator_prints_the_loop_timing_and_anchors_the_target(policy_path, writing_traj,
                                                                                      tmp_path, capsys):
    from dextag.cli import main

    cal, poses = _overhead(tmp_path, load_target(writing_traj))
    log_path = tmp_path / "dry.mcap"
    # --paper: no tip feedback, so a stall of this shared box (seen: 300 ms) cannot stop the rehearsal on a stale
    # pose (that stop is tested on a fake clock below); the poses still anchor the target and are timed
    assert main(["deploy", "--robot", "xarm", "--dry-run", "--paper", "--policy", str(policy_path), "--traj",
                 str(writing_traj), "--object-poses", str(poses), "--pose-calibration", str(cal),
                 "--log", str(log_path)]) == 0
    out = capsys.readouterr().out
    assert "target anchored to the observed object: 5.0 mm" in out
    assert re.search(r"loop: \d+ periods, [\d.]+ Hz achieved of 50 Hz", out)
    ages = re.search(r"observation age ms \(mean / p95 / max\): (.*)", out).group(1)
    assert "joints" in ages and "cloud" in ages and "object_pose" in ages
    assert all(s in out for s in ("read", "camera", "observe", "policy", "send", "pose"))
    log = read_deploy_log(log_path)
    end = [e for e in log.attempts[0].events if e["kind"] == "end"]
    assert end and end[0]["detail"]["timing"]["achieved_hz"] > 0  # real time on a shared 2-core box: no rate bar
    assert len(log.attempts[0].object_pos) > 0 and log.header["dry_run"] is True


def test_dry_run_with_a_realsense_recording_of_rendered_frames(policy_path, writing_traj, tmp_path, capsys):
    """The rehearsal's camera path end to end: frames rendered at a RealSense's intrinsics from the scene at the
    home pose, recorded through pyrealsense2, played back as the live camera on the palm mount."""
    pytest.importorskip("pyrealsense2")
    from dextag.cli import main
    from dextag.deploy.run import camera_from_manifest, home_qpos, sim_scene
    from dextag.sensors.depth import Intrinsics, pose_matrix, trained_camera_in_palm
    from dextag.sensors.realsense import record_depth_frames
    from dextag.sensors.sim_depth import render_depth

    policy = OnnxPolicy(policy_path)
    target = load_target(writing_traj)
    model = sim_scene(target.object)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[:27] = home_qpos(target.object)
    mujoco.mj_forward(model, data)
    palm = model.body("right_palm_link").id
    T = pose_matrix(data.xpos[palm], data.xquat[palm]) @ trained_camera_in_palm(camera_from_manifest(policy.manifest))
    frame = render_depth(model, data, Intrinsics(212, 120, 106.0, 106.0, 106.0, 60.0), T)
    recording = record_depth_frames(tmp_path / "rendered.db3", [frame] * 45, fps=30)
    calibration = _wrist_calibration(tmp_path, policy)
    code = main(["deploy", "--robot", "xarm", "--dry-run", "--paper", "--policy", str(policy_path), "--traj",
                 str(writing_traj), "--camera", "realsense", "--realsense-recording", str(recording),
                 "--camera-calibration", str(calibration), "--log", str(tmp_path / "rs.mcap")])
    out = capsys.readouterr().out
    # a 1.5 s recording ends before the 3.7 s target: the loop stops on a stale cloud (exit 1) unless load made
    # it stop even earlier; either way the rehearsal reports the camera's timing
    assert code == 1 and "stopped: SensorLost: point cloud is" in out
    assert "sensors: RealSense" in out and "(palm mount)" in out
    assert re.search(r"observation age ms .*cloud [\d.]+ /", out) and re.search(r"camera [\d.]+ /", out)
    # the provider itself on the same recording, the palm where the frames were rendered: points on the pen
    from dextag.data.camera_calibration import load_camera_calibration
    from dextag.deploy.hardware_session import first_reading
    from dextag.deploy.live_sensors import DepthCameraCloud
    from dextag.sensors.realsense import RealSenseSource

    source = RealSenseSource(bag=recording)
    try:
        provider = DepthCameraCloud(source, load_camera_calibration(calibration), camera_from_manifest(policy.manifest),
                                    palm_in_world=lambda: pose_matrix(data.xpos[palm], data.xquat[palm]))
        cloud = first_reading(provider.get, "camera", 5.0)
    finally:
        source.close()
    assert cloud.points.shape == (64, 3) and (cloud.points[:, 2] >= 0.005).all()
    assert (np.abs(cloud.points[:, 1]) < 0.02).mean() > 0.2  # on the pen (y ~ 0), the table cut away


def test_anchor_moves_the_path_rigidly_in_the_table_plane_hand_computed():
    pos = np.array([[0.0, 0.0, 0.01], [0.1, 0.0, 0.05]])
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    target = Target("t", "pen", pos, quat, 1)
    yaw = np.pi / 2
    observed_q = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    moved, shift, turn = anchor_target(target, np.array([0.02, -0.01, 0.3]), observed_q)
    np.testing.assert_allclose(moved.pos[0], [0.02, -0.01, 0.01], atol=1e-12)  # start at the object, z of the plan
    np.testing.assert_allclose(moved.pos[1], [0.02, 0.09, 0.05], atol=1e-12)  # +x turned 90 deg to +y
    np.testing.assert_allclose(moved.quat, np.tile(observed_q, (2, 1)), atol=1e-12)
    assert shift == pytest.approx(np.hypot(0.02, 0.01)) and turn == pytest.approx(yaw)


def test_a_stale_object_pose_stops_a_run_that_feeds_it_back(policy_path, writing_traj):
    from fakes import FakeClock, FakeCloud, FakeRobot

    from dextag.deploy.live_sensors import ObjectPose

    clock, target = FakeClock(), load_target(writing_traj)

    class FrozenEstimator:  # the estimator hangs after its first pose: the stamp stays at 0
        def get(self):
            return ObjectPose(target.pos[0].copy(), target.quat[0].copy(), 0.0)

    robot = FakeRobot(clock)
    cfg = HardwareSessionConfig(dry_run=False, tip_feedback=TipFeedbackConfig(gain=3.0))
    report = run_hardware(OnnxPolicy(policy_path), target, robot, 64,
                          HardwareSensors(cloud=FakeCloud(clock, n=64), pose=FrozenEstimator()), cfg,
                          clock=clock, sleep=clock.sleep)
    assert report.stopped.startswith("SensorLost: object pose is") and robot.holds >= 1
    # 50 Hz periods: the pose turns older than 0.3 s after ~15 of them, long before the 186 of the target
    assert 10 <= report.steps <= 20 and len(robot.sent) == report.steps
