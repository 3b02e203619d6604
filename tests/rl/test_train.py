"""`dextag train` on the toy env: run layout, Ctrl-C / kill -9 then `--resume`, weights-only checkpoints."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from dextag.errors import DextagError
from dextag.rl.budgets import BUDGETS, iterations, resolve_budget
from dextag.rl.run_dir import load_checkpoint
from dextag.rl.cli_train import main as train_main

HERE = Path(__file__).parent
ENVS, STEPS = 8, 24
TOTAL_IT = 8
BASE = ["--refs", "unused.h5", "--env-factory", "rl_toy_env:make_env", "--num-envs", str(ENVS), 
        "--save-every-s", "0", "--quiet"]
ARGS = [*BASE, "--budget", str(ENVS * STEPS * TOTAL_IT)]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    env["OMP_NUM_THREADS"] = "1"
    return env


def _start(run: Path) -> subprocess.Popen:
    # a shell without job control (`make test &`, nohup) starts children with SIGINT ignored, and Python keeps an
    # ignored SIGINT: restore the default so Ctrl-C reaches the run however the test suite was started
    return subprocess.Popen([sys.executable, "-m", "dextag.cli", "train", *ARGS, "--out", str(run)], env=_env(),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _rows(run: Path) -> list[dict]:
    path = run / "progress.csv"
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _wait_rows(proc: subprocess.Popen, run: Path, n: int, timeout: float = 120) -> None:
    deadline = time.time() + timeout
    while len(_rows(run)) < n:
        assert proc.poll() is None, proc.stderr.read()
        assert time.time() < deadline, "training made no progress"
        time.sleep(0.2)


def _resume_and_check(run: Path, config_before: str) -> None:
    subprocess.run([sys.executable, "-m", "dextag.cli", "train", "--resume", str(run), "--quiet"], env=_env(),
                   check=True, stdout=subprocess.DEVNULL, timeout=300)
    rows = _rows(run)
    assert [int(r["iteration"]) for r in rows] == list(range(1, TOTAL_IT + 1))  # continuous, no gap, no repeat
    assert [int(r["env_steps"]) for r in rows] == [ENVS * STEPS * i for i in range(1, TOTAL_IT + 1)]
    state = load_checkpoint(run)
    assert state["iterations"] == TOTAL_IT and state["env_steps"] == ENVS * STEPS * TOTAL_IT
    assert (run / "config.json").read_text() == config_before  # identical config


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "kill-9"])
def test_interrupt_then_resume_continues(tmp_path, sig):
    run = tmp_path / "run"
    proc = _start(run)
    _wait_rows(proc, run, 3)
    proc.send_signal(sig)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    done = load_checkpoint(run)["iterations"]
    # kill -9 may land between an iteration's progress row and its checkpoint: resume then drops that row
    assert 2 <= done < TOTAL_IT
    if sig == signal.SIGINT:  # Ctrl-C saves the last complete iteration on the way out
        assert done == len(_rows(run))
        assert proc.returncode == 130
    config_before = (run / "config.json").read_text()
    assert json.loads(config_before)["train"]["env_factory"] == "rl_toy_env:make_env"
    _resume_and_check(run, config_before)


def test_checkpoints_are_weights_only_and_atomic(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(HERE))
    run = tmp_path / "run"
    assert train_main([*BASE, "--budget", str(ENVS * STEPS * 2), "--out", str(run)]) == 0
    files = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert files == ["last.pt", "model_000001.pt", "model_000002.pt"]  # no temp file left behind
    state = torch.load(run / "checkpoints" / "last.pt", weights_only=True)
    assert state["iterations"] == 2
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["budget"]["iterations"] == 2 and cfg["rsl_rl"]["actor"]["class_name"].endswith("TactileTCNActor")
    # a pickle that would run code is refused by the weights-only loader with a one-line error
    evil = tmp_path / "evil.pt"
    torch.save({"x": os.getcwd}, evil)  # a global function: not allowed under weights_only
    with pytest.raises(DextagError, match="weights-only"):
        load_checkpoint(evil)
    with pytest.raises(DextagError, match="already exists"):
        train_main([*ARGS, "--out", str(run)])


def test_init_from_starts_with_the_source_weights(tmp_path):
    from dextag.rl.config import load_config
    from dextag.rl.train import build_runner, init_weights

    source = tmp_path / "source"
    assert train_main([*BASE, "--budget", str(ENVS * STEPS), "--out", str(source)]) == 0
    assert train_main([*BASE, "--budget", str(ENVS * STEPS), "--seed", "5", "--init-from", str(source),
                       "--out", str(tmp_path / "tuned")]) == 0
    assert load_config(tmp_path / "tuned" / "config.json").init_from == str(source)
    cfg = load_config(tmp_path / "tuned" / "config.json")
    runner = build_runner(cfg, tmp_path / "probe")
    saved = load_checkpoint(source)["actor_state_dict"]
    assert any(not torch.equal(v, saved[k]) for k, v in runner.alg.actor.state_dict().items())  # fresh init differs
    init_weights(runner, source)
    for k, v in runner.alg.actor.state_dict().items():
        torch.testing.assert_close(v, saved[k], rtol=0, atol=0)
    other = build_runner(dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, actor_hidden=(8,))),
                         tmp_path / "probe2")
    with pytest.raises(DextagError, match="--init-from .*same model"):
        init_weights(other, source)


def test_resume_refuses_other_options(tmp_path):
    with pytest.raises(DextagError, match="no other options"):
        train_main(["--resume", str(tmp_path), "--seed", "3"])


def test_budgets():
    assert resolve_budget("cpu") is BUDGETS["cpu"]
    assert BUDGETS["paper"].env_steps == 614_400_000
    assert iterations(1000, 10, 24) == 5  # ceil(1000 / 240)
    assert resolve_budget("4800").iterations == iterations(4800, BUDGETS["cpu"].num_envs, BUDGETS["cpu"].steps_per_env)
    for bad in ("nope", "-5", "0"):
        with pytest.raises(DextagError, match="--budget"):
            resolve_budget(bad)


def test_torchrun_ranks_get_their_device_and_seed(monkeypatch):
    from dextag.rl.config import TrainConfig
    from dextag.rl.train import _per_rank

    cfg = TrainConfig(device="cuda", seed=7)
    assert _per_rank(cfg) is cfg  # no torchrun: unchanged
    monkeypatch.setenv("WORLD_SIZE", "4")
    monkeypatch.setenv("RANK", "2")
    monkeypatch.setenv("LOCAL_RANK", "2")
    ranked = _per_rank(cfg)
    assert (ranked.device, ranked.seed) == ("cuda:2", 9)
