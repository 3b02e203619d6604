import json

import numpy as np
import pytest
import torch

from dextag.deploy.onnx_io import MANIFEST_SCHEMA_VERSION, OnnxPolicy, export_student
from dextag.deploy.robot import JOINT_NAMES
from dextag.errors import DextagError
from dextag.rl.student_models import StudentModelConfig, StudentPolicy

SMALL = StudentModelConfig(hidden=(64,), future_latent=16, point_hidden=(16,), point_latent=32)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch.manual_seed(0)
    student = StudentPolicy(736, (16, 7), SMALL)
    student.update_normalization(torch.randn(64, 736) * 2 + 1, torch.randn(64, 16, 7))
    path = export_student(student, tmp_path_factory.mktemp("onnx") / "student.onnx", n_points=64,
                          ctrl_range=(-np.ones(27), np.ones(27)))
    return student.eval(), path


def test_onnxruntime_matches_torch_on_random_inputs(exported):
    student, path = exported
    policy = OnnxPolicy(path)
    g = torch.Generator().manual_seed(1)
    x = {"student": torch.randn(16, 736, generator=g) * 3, "student_future": torch.randn(16, 16, 7, generator=g),
         "student_points": torch.randn(16, 64, 3, generator=g) * 0.2}
    with torch.no_grad():
        ref = student(*x.values()).numpy()
    out = policy.run({k: v.numpy() for k, v in x.items()})
    assert out.shape == (16, 27)
    assert np.abs(out - ref).max() < 1e-5
    assert policy.check_golden(1e-5) < 1e-5


def test_manifest_describes_inputs_joint_order_and_actions(exported):
    _, path = exported
    m = json.loads(path.with_suffix(".json").read_text())
    assert m["schema_version"] == MANIFEST_SCHEMA_VERSION and m["kind"] == "student"
    assert [i["name"] for i in m["inputs"]] == ["student", "student_future", "student_points"]
    assert m["inputs"][0]["shape"] == [-1, 736] and m["inputs"][2]["shape"] == [-1, 64, 3]
    terms = {t["name"]: (t["start"], t["stop"]) for t in m["inputs"][0]["terms"]}
    assert terms["joint_pos"] == (0, 27) and terms["last_action"] == (61, 88) and terms["history"] == (88, 736)
    assert m["joint_names"] == list(JOINT_NAMES) and m["future_offsets"][:2] == [2, 4]
    assert m["action_space"]["ctrl_low"] == [-1.0] * 27 and m["control_rate_hz"] == pytest.approx(50.0)


def test_a_manifest_that_does_not_match_is_rejected(exported, tmp_path):
    _, path = exported
    m = json.loads(path.with_suffix(".json").read_text())
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(path.read_bytes())
    m["joint_names"] = m["joint_names"][::-1]
    bad.with_suffix(".json").write_text(json.dumps(m))
    with pytest.raises(DextagError, match="joint_names"):
        OnnxPolicy(bad)


def test_teacher_actor_exports_with_parity(tmp_path):
    from tensordict import TensorDict

    from dextag.deploy.onnx_io import _export
    from dextag.rl.models import TactileTCNActor

    obs = TensorDict({"policy": torch.randn(8, 951), "future": torch.randn(8, 16, 56)}, batch_size=[8])
    actor = TactileTCNActor(obs, {"actor": ["policy", "future"]}, "actor", 27, hidden_dims=[64],
                            tactile_slices=[[183, 951]], tactile_hidden=32, tactile_latent=8, tcn_channels=16,
                            tcn_layers=2, tcn_latent=16, distribution_cfg={"class_name": "GaussianDistribution"})
    actor.update_normalization(obs)
    module = actor.as_onnx().eval()
    path = _export(module, {"obs": torch.zeros(1, 951), "future": torch.zeros(1, 16, 56)}, tmp_path / "teacher.onnx",
                   {"kind": "teacher", "terms": {}, "action_space": {"ctrl_low": [-1.0] * 27, "ctrl_high": [1.0] * 27}})
    policy = OnnxPolicy(path)
    with torch.no_grad():
        ref = module(obs["policy"], obs["future"]).numpy()
    out = policy.run({"obs": obs["policy"].numpy(), "future": obs["future"].numpy()})
    assert np.abs(out - ref).max() < 1e-5


@pytest.fixture(scope="module")
def scene_model():
    from dextag.deploy.run import sim_scene

    return sim_scene("pen")


def test_sim_robot_latency_noise_and_placement_offset(scene_model):
    from dextag.deploy.sim_robot import SimRobot, SimRobotConfig

    robot = SimRobot(scene_model, SimRobotConfig(latency_steps=2, placement_offset=(0.02, -0.01, 0.5)))
    robot.reset(object_pos=[0.0, 0.0, 0.007], object_quat=[1.0, 0, 0, 0])
    pos, quat = robot.object_pose()
    np.testing.assert_allclose(pos, [0.02, -0.01, 0.007], atol=1e-9)
    assert 2 * np.arccos(quat[0]) == pytest.approx(0.5)
    q0 = robot.read().qpos
    ctrl0 = robot.data.ctrl.copy()
    target = q0.copy()
    target[0] += 0.1
    robot.send(target)
    robot.send(target)
    np.testing.assert_allclose(robot.data.ctrl, ctrl0)  # two periods of latency: not applied yet
    robot.send(target)
    assert robot.data.ctrl[robot.act[0]] == pytest.approx(target[0])
    assert robot.time() == pytest.approx(3 * 4 * scene_model.opt.timestep)
    robot.hold()
    np.testing.assert_allclose(robot.data.ctrl[robot.act], robot.data.qpos[robot.qadr])
    noisy = SimRobot(scene_model, SimRobotConfig(joint_noise_std=0.01, seed=3))
    noisy.reset()
    diffs = np.array([noisy.read().qpos - noisy.data.qpos[noisy.qadr] for _ in range(200)])
    assert np.std(diffs) == pytest.approx(0.01, rel=0.1)


def test_sim_point_cloud_sees_the_pen_from_the_home_pose(scene_model):
    from dextag.deploy.sim_robot import SimPointCloud, SimRobot

    robot = SimRobot(scene_model)
    robot.reset()
    cloud = SimPointCloud(robot).get()
    assert cloud.points.shape == (256, 3) and np.isfinite(cloud.points).all()
    assert (np.abs(cloud.points[:, 1]) < 0.02).mean() > 0.2  # points concentrate on the pen (y ~ 0)


def _short_writing_target(tmp_path):
    """A quick `dextag traj pen` target writing "I"."""
    from dextag.cli import main

    traj = tmp_path / "i.h5"
    assert main(["traj", "pen", "--out", str(traj), "--plan.text", "I", "--plan.hold-time", "0.1",
                 "--plan.transfer-time", "0.3", "--plan.transfer-speed", "0.5", "--plan.write-speed", "0.1",
                 "--plan.travel-speed", "0.2"]) == 0
    return traj


def test_deploy_cli_runs_a_trajectory_in_sim_and_prints_stages(tmp_path, capsys, exported):
    from dextag.cli import main

    _, path = exported
    traj = _short_writing_target(tmp_path)
    out_json = tmp_path / "stages.json"
    assert main(["deploy", "--robot", "sim", "--policy", str(path), "--traj", str(traj), "--attempts", "2",
                 "--log", str(tmp_path / "run.mcap"),
                 "--out", str(out_json), "--writing-png", str(tmp_path / "w.png")]) == 0
    text = capsys.readouterr().out
    assert "| best of 3 |" in text and "| per attempt |" in text and "attempt 2" in text
    result = json.loads(out_json.read_text())
    assert len(result["attempts"]) == 2 and result["table"]["per_attempt"]["pickup"][1] == 2
    writing = result["attempts"][0]["writing"]  # a writing target: the tip against the letters
    assert writing["pen_down_frames"] > 0 and 0 <= writing["written_share"] <= 1 and "  writing: " in text
    assert (tmp_path / "w.png").stat().st_size > 1000


def test_sim_robot_noslip_option_leaves_the_callers_model_alone(scene_model):
    from dextag.deploy.sim_robot import SimRobot, SimRobotConfig

    robot = SimRobot(scene_model, SimRobotConfig(noslip_iterations=10))
    assert robot.model.opt.noslip_iterations == 10 and scene_model.opt.noslip_iterations == 0
    robot.reset()
    robot.send(robot.read().qpos)
    assert robot.time() > 0 and SimRobot(scene_model).model is scene_model  # default: the training physics


def test_deploy_cli_tip_feedback_on_a_writing_target(tmp_path, capsys, exported):
    from dextag.cli import main

    _, path = exported
    traj = _short_writing_target(tmp_path)
    out_json = tmp_path / "fb.json"
    assert main(["deploy", "--policy", str(path), "--traj", str(traj), "--attempts", "1",
                 "--log", str(tmp_path / "a.mcap"), "--writing.tip-feedback.gain", "2", "--writing.noslip", "5", "--out", str(out_json)]) == 0
    text = capsys.readouterr().out
    assert "  writing: " in text and "gain=2.0, proportional=1.0" in text and "noslip=5" in text  # flags over the aids
    assert json.loads(out_json.read_text())["attempts"][0]["writing"]["pen_down_frames"] > 0
    assert main(["deploy", "--policy", str(path), "--traj", str(traj), "--attempts", "1", "--paper",
                 "--log", str(tmp_path / "b.mcap")]) == 0
    assert "writing aids: off (--paper)" in capsys.readouterr().out
    assert json.loads(out_json.read_text())["attempts"][0]["writing"]["pen_down_frames"] > 0


def test_deploy_dry_run_on_the_hardware_adapters(capsys, exported, tmp_path):
    from dextag.cli import main

    _, path = exported
    traj = _short_writing_target(tmp_path)
    code = main(["deploy", "--robot", "xarm", "--dry-run", "--policy", str(path), "--traj", str(traj),
                 "--log", str(tmp_path / "dry.mcap")])
    text = capsys.readouterr().out
    assert "sent" in text and code == 0, text
