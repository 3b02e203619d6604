"""Evaluation of a distilled student: its completion against its teacher's on the same references and the
same student-mode env (object-only terminations), and the controller-split experiment (`distill_split`)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import torch

from dextag.rl.config import load_config as load_teacher_config
from dextag.rl.dagger import distill, load_student
from dextag.rl.distill_config import DistillConfig
from dextag.rl.run_dir import CONFIG_FILE, DISTILL_CONFIG_FILE, LAST, checkpoint_dir
from dextag.rl.student_env import load_teacher, make_student_env
from dextag.rl.train import split_ids
from dextag.utils.atomic import write_text_atomic


def rollout_completion(env, policy, max_steps: int | None = None) -> torch.Tensor:
    """Eval-mode env (one env per reference, frame 0): step `policy` until every env finished one episode.
    Returns (M,) completion per reference (object-only terminations in student mode)."""
    obs = env.get_observations()
    finished = torch.zeros(env.num_envs, dtype=torch.bool)
    steps = max_steps or int(env.max_episode_length) + 1
    for _ in range(steps):
        with torch.no_grad():
            obs, _, done, _ = env.step(policy(obs))
        finished |= done.bool()
        if finished.all():
            break
    return env.reference_completion()


def evaluate(run: Path, ids=None, refs_path: str | None = None, progress: bool = False) -> dict:
    """Student and teacher completion on the same references, same student-mode env (object-only
    terminations): {"teacher", "refs", "student"|"teacher": {"mean_completion", "per_reference"}}.
    `dextag distill --eval` writes it as RUN/eval_<tag>.json."""
    run = Path(run)
    student, cfg = load_student(run)
    teacher_cfg = load_teacher_config(Path(cfg.teacher) / CONFIG_FILE)
    result = {"teacher": str(cfg.teacher), "refs": refs_path or teacher_cfg.refs}
    for who in ("student", "teacher"):
        env = make_student_env(teacher_cfg, None, "eval", ids, cfg.seed, cfg.camera, refs_path)
        policy = student.act if who == "student" else load_teacher(Path(cfg.teacher), env)
        comp = rollout_completion(env, policy)
        result[who] = {"mean_completion": float(torch.nanmean(comp)), "per_reference": dict(zip(env.refs.ids, comp.tolist()))}
    return result


def distill_split(teacher_run: Path, split: str, out: Path, cfg: DistillConfig, progress: bool = False) -> dict:
    """The controller-split experiment for one split (paper Table "Generalizable controller"): distil the
    split's teacher on its train references, then the student's (and teacher's) completion on the train
    and on the eval references. The hook `dextag experiment splits --student` calls per split."""
    cfg = dataclasses.replace(cfg, teacher=str(teacher_run), split=str(split))
    run = Path(out)
    if (checkpoint_dir(run) / LAST).is_file():
        distill(cfg, run, resume=True, progress=progress)  # finishes an interrupted run; no-op when complete
    else:
        (run / DISTILL_CONFIG_FILE).unlink(missing_ok=True)  # a run that died before its first checkpoint restarts
        distill(cfg, run, progress=progress)
    result = {}
    for which in ("train", "eval"):
        r = evaluate(run, split_ids(split, which))
        result[which] = {"student": r["student"]["mean_completion"], "teacher": r["teacher"]["mean_completion"]}
    write_text_atomic(run / "split_result.json", json.dumps(result, indent=2) + "\n")
    return result
