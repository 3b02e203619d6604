import csv
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))
from toy_student_env import ToyStudentEnv, teacher  # noqa: E402

from dextag.errors import DextagError
from dextag.eval import cli_distill
from dextag.rl.dagger import Distiller, action_loss_weights, distill, load_student
from dextag.rl.distill_config import DistillConfig, budget_config, config_from_dict
from dextag.rl.student_models import PointNetEncoder, RunningNorm, StudentModelConfig, StudentPolicy

SMALL = StudentModelConfig(hidden=(64, 64), future_latent=32, point_hidden=(16,), point_latent=32)


def test_running_norm_matches_batch_statistics():
    norm = RunningNorm(2, eps=0.0)
    x = torch.tensor([[1.0, 10.0], [3.0, 10.0], [5.0, 16.0], [7.0, 16.0]])
    norm.update(x[:1])
    norm.update(x[1:])
    torch.testing.assert_close(norm.mean, torch.tensor([4.0, 13.0]))
    torch.testing.assert_close(norm.var, torch.tensor([5.0, 9.0]))
    torch.testing.assert_close(norm(torch.tensor([[4.0, 16.0]])), torch.tensor([[0.0, 1.0]]))


def test_pointnet_is_point_order_invariant():
    enc = PointNetEncoder((8,), 16)
    pts = torch.randn(2, 10, 3)
    torch.testing.assert_close(enc(pts), enc(pts[:, torch.randperm(10)]))
    assert enc(pts).shape == (2, 16)


def test_beta_schedule_and_config_errors():
    cfg = DistillConfig(beta0=1.0, beta_decay=0.5)
    assert [cfg.beta(i) for i in range(3)] == [1.0, 0.5, 0.25]
    with pytest.raises(DextagError, match="beta"):
        DistillConfig(beta0=1.5).check()


def test_dagger_learns_the_teacher_on_a_toy_env():
    env = ToyStudentEnv(num_envs=32, length=20)
    cfg = DistillConfig(iterations=6, steps_per_iter=16, epochs=4, batch_size=128, learning_rate=3e-3,
                        beta_decay=0.6, model=SMALL)
    d = Distiller(env, teacher, cfg)
    obs = env.get_observations()
    with torch.no_grad():
        before = (d.student.act(obs) - teacher(obs)).square().mean().item()
    d.learn(progress=False)
    obs = env.get_observations()
    with torch.no_grad():
        after = (d.student.act(obs) - teacher(obs)).square().mean().item()
    assert d.iteration == 6 and d.env_steps == 6 * 16 * 32
    assert after < 0.2 * before, (before, after)


def test_checkpoints_and_resume_continue_the_run(tmp_path):
    run = tmp_path / "run"
    cfg = DistillConfig(iterations=2, steps_per_iter=4, updates_per_iter=3, batch_size=32, save_every_it=1, model=SMALL)
    distill(cfg, run, progress=False, env=ToyStudentEnv(), teacher=teacher)
    assert (run / "checkpoints" / "last.pt").is_file() and (run / "checkpoints" / "student_000002.pt").is_file()
    with pytest.raises(DextagError, match="already exists"):
        distill(cfg, run, progress=False, env=ToyStudentEnv(), teacher=teacher)
    # raise the budget in the saved config, then resume: iterations continue from 2
    import json

    saved = json.loads((run / "distill_config.json").read_text())
    saved["iterations"] = 4
    (run / "distill_config.json").write_text(json.dumps(saved))
    distill(cfg, run, resume=True, progress=False, env=ToyStudentEnv(), teacher=teacher)
    rows = list(csv.DictReader(open(run / "progress.csv")))
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3, 4]
    assert int(rows[-1]["env_steps"]) == 4 * 4 * 16
    student, loaded = load_student(run)
    assert loaded.iterations == 4
    obs = ToyStudentEnv().get_observations()
    assert student.act(obs).shape == (16, 27)


def test_distill_cli_rejects_a_missing_teacher_and_a_bad_budget(tmp_path, capsys):
    from dextag.cli import main

    assert main(["distill", str(tmp_path / "nope"), "--budget", "smoke"]) == 2
    assert "expected a `dextag train` run directory" in capsys.readouterr().err
    with pytest.raises(DextagError, match="expected one of smoke, cpu, gpu"):
        budget_config("huge")
    assert budget_config("smoke", iterations=3).iterations == 3


def test_point_cloud_env_and_residual_teacher_on_the_tracking_env():
    pytest.importorskip("dextag.tactile.points")
    from dextag.envs.pointcloud import PointCloudEnv
    from dextag.envs.reference import ReferenceSet
    from dextag.envs.config import TrackingEnvConfig
    from dextag.envs.scene import build_backend
    from dextag.envs.tracking import TrackingEnv
    from dextag.rl.student_env import ResidualTeacher
    from dextag.sensors.camera import WristCameraConfig

    cfg = TrackingEnvConfig(num_envs=2, student=True, print_spec=False)
    backend, _, obj = build_backend(cfg)
    home = backend.state().index(torch.zeros(1, dtype=torch.long))
    env = TrackingEnv(cfg, ReferenceSet.hold(home, "pen", 10, object_parts=obj.parts))
    pce = PointCloudEnv(env, WristCameraConfig(n_points=32))
    obs = pce.get_observations()
    assert obs["student_points"].shape == (2, 32, 3) and torch.isfinite(obs["student_points"]).all()
    assert obs["student"].shape == (2, 736) and obs["student_future"].shape == (2, 16, 7)
    # a zero residual means "the reference joints of the next frame": relabelled into the absolute action for them
    labels = ResidualTeacher(lambda o: torch.zeros(2, 27), pce)(obs)
    ref_next = env.reference_joints(1)
    torch.testing.assert_close(env.action_to_ctrl(labels), torch.maximum(torch.minimum(ref_next, env.ctrl_high), env.ctrl_low),
                               atol=1e-5, rtol=0)
    obs2, _, _, _ = pce.step(labels)
    assert obs2["student_points"].shape == (2, 32, 3)
    # the teacher's last_action input is the executed absolute action re-expressed as its residual: after a
    # step that executed the reference joints it is 0 (the env's own obs holds the absolute action there)
    seen = []
    ResidualTeacher(lambda o: seen.append(o["policy"]) or torch.zeros(2, 27), pce)(obs2)
    last = slice(56 + 100, 56 + 127)  # ref_now (56) then the state terms; last_action is the state's last 27
    assert obs2["policy"][:, last].abs().max() > 0.01
    torch.testing.assert_close(seen[0][:, last], torch.zeros(2, 27), atol=1e-4, rtol=0)
    torch.testing.assert_close(seen[0][:, :last.start], obs2["policy"][:, :last.start])
    # the fit weights come from this env's ctrlrange: an xArm joint (+-6.28 rad) outweighs a finger joint
    w = Distiller(pce, lambda o: torch.zeros(2, 27), DistillConfig(model=SMALL)).loss_weights
    assert w.shape == (27,) and w[0] > 100 * w[7] and w.mean().item() == pytest.approx(1.0)


def test_student_head_predicts_the_change_from_the_last_action():
    cfg = StudentModelConfig(hidden=(16,), future_latent=8, point_hidden=(8,), point_latent=8)
    policy = StudentPolicy(736, (16, 7), cfg)
    last = policy.head[-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.zeros_(last.bias)
    student = torch.randn(3, 736)
    out = policy(student, torch.randn(3, 16, 7), torch.randn(3, 32, 3))
    torch.testing.assert_close(out, student[:, 61:88])  # last_action: joints 27 + velocities 27 + wrist 7 in front
    assert config_from_dict({"model": {}}).model.delta_on_last_action is False  # older runs keep their meaning


def test_learning_rate_decays_linearly_and_bad_sizes_are_rejected():
    cfg = DistillConfig(iterations=5, learning_rate=1e-3, learning_rate_final=2e-4)
    assert [round(cfg.lr(i), 6) for i in (0, 2, 4, 9)] == [1e-3, 6e-4, 2e-4, 2e-4]
    assert DistillConfig(learning_rate=1e-3).lr(7) == 1e-3  # no final rate: constant
    import dataclasses

    from dextag.sensors.camera import WristCameraConfig

    with pytest.raises(DextagError, match=r"camera.n_points: expected >= 1, found 0"):
        DistillConfig(camera=dataclasses.replace(WristCameraConfig(), n_points=0)).check()
    with pytest.raises(DextagError, match="batch_size: expected >= 1"):
        DistillConfig(batch_size=0).check()
    with pytest.raises(DextagError, match="learning_rate_final: expected > 0"):
        DistillConfig(learning_rate_final=0.0).check()


def test_distill_cli_flags_reach_the_config_over_the_preset(monkeypatch, tmp_path):
    """Every DistillConfig field is a `dextag distill` flag, applied on top of the `--budget` preset."""
    seen = {}
    monkeypatch.setattr(cli_distill, "distill", lambda cfg, out, progress: seen.setdefault("cfg", cfg) and out)
    (tmp_path / "config.json").write_text("{}")
    assert cli_distill.main([str(tmp_path), "--budget", "cpu", "--camera.n-points", "64", "--model.point-latent",
                             "48", "--batch-size", "128", "--joint-loss-scales", "0.1", "0.2", "--out",
                             str(tmp_path / "s"), "--quiet"]) == 0
    cfg = seen["cfg"]
    # the cpu preset's 48x36 camera and PointNet widths stay, the given fields change
    assert (cfg.camera.n_points, cfg.camera.width, cfg.camera.height) == (64, 48, 36)
    assert (cfg.model.point_hidden, cfg.model.point_latent, cfg.model.delta_on_last_action) == ((32, 64), 48, True)
    assert (cfg.batch_size, cfg.learning_rate, cfg.updates_per_iter) == (128, 1e-3, 120)
    assert cfg.joint_loss_scales == (0.1, 0.2) and cfg.teacher == str(tmp_path)
    assert budget_config("gpu").camera.n_points == 256  # the gpu preset keeps the full-size student


def test_action_loss_weights_count_radians_over_the_joint_scale():
    half = torch.tensor([6.0, 2.0] + [1.0] * 5 + [0.5] * 20)
    w = action_loss_weights(half, (0.1, 0.5))
    raw = torch.tensor([60.0 ** 2, 20.0 ** 2] + [10.0 ** 2] * 5 + [1.0] * 20)  # (half / scale)^2 by hand
    torch.testing.assert_close(w, raw / raw.mean())
    assert w.mean().item() == pytest.approx(1.0)
    torch.testing.assert_close(action_loss_weights(half, None), torch.ones(27))
    with pytest.raises(DextagError, match="joint_loss_scales"):
        DistillConfig(joint_loss_scales=(0.0, 0.5)).check()


def test_init_from_starts_with_another_runs_student(tmp_path):
    first = tmp_path / "first"
    cfg = DistillConfig(iterations=2, steps_per_iter=4, updates_per_iter=3, batch_size=32, model=SMALL)
    distill(cfg, first, progress=False, env=ToyStudentEnv(), teacher=teacher)
    # a near-zero learning rate: the second run's weights stay the first's (normalisers keep updating)
    carried = DistillConfig(iterations=1, steps_per_iter=4, updates_per_iter=1, batch_size=32, model=SMALL,
                            learning_rate=1e-12, init_from=str(first))
    distill(carried, tmp_path / "second", progress=False, env=ToyStudentEnv(), teacher=teacher)
    a, _ = load_student(first)
    b, _ = load_student(tmp_path / "second")
    weights = [k for k in a.state_dict() if k.endswith("weight")]
    assert weights and all(torch.allclose(a.state_dict()[k], b.state_dict()[k], atol=1e-6) for k in weights)
    other = DistillConfig(iterations=1, steps_per_iter=4, model=StudentModelConfig(hidden=(32,), future_latent=16,
                          point_hidden=(8,), point_latent=16), init_from=str(first))
    with pytest.raises(DextagError, match="same architecture"):
        distill(other, tmp_path / "third", progress=False, env=ToyStudentEnv(), teacher=teacher)
    assert not (tmp_path / "third").exists()  # nothing half-made: the same --out can be used again
    with pytest.raises(DextagError, match="distill:init_from"):
        DistillConfig(init_from=str(tmp_path / "missing")).check()
