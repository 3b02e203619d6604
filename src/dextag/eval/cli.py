"""`dextag experiment ablation|splits|scaling …`: the paper's experiments, one command each (resumable)."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import tyro

from dextag.errors import DextagError
from dextag.eval.experiments import (
    LABELS,
    PAPER_ORDER,
    AblationArgs,
    SplitsArgs,
    ablation_jobs,
    reference_ids,
    run,
    splits_jobs,
)
from dextag.eval.report import merge_summary, pickup_summary, write_ablation_report, write_splits_report
from dextag.eval.student import distill_split
from dextag.rl.distill_config import budget_config
from dextag.rl.tasks import config_from_argv
from dextag.utils.atomic import write_text_atomic

EXPERIMENTS = {
    "ablation": "dextag.eval.cli:ablation_main",
    "splits": "dextag.eval.cli:splits_main",
    "scaling": "dextag.eval.scaling:main",
}


def _out(args, name: str) -> Path:
    return Path(args.out or f"results/{name}_{args.train.task}")


def _parse(cls, argv: list[str], name: str):
    """The experiment's options over the starting config of `--task/--preset` (as `dextag train`)."""
    return tyro.cli(cls, args=argv, prog=f"dextag experiment {name}", default=cls(train=config_from_argv(argv)))


def _recipe(args) -> str:
    t = args.train
    return (f"References: `{t.refs}`; preset `{args.preset}`, budget `{t.budget}`, actions `{t.env.action_mode}`, "
            f"actor {list(t.model.actor_hidden)}, init std {t.model.init_std}.")


def ablation_main(argv: list[str]) -> int:
    args = _parse(AblationArgs, argv, "ablation")
    out = _out(args, "ablation")
    jobs = ablation_jobs(args, out)
    if args.report_only:
        jobs = [j for j in jobs if Path(j.result_path).exists()]
        if not jobs:
            raise DextagError(f"{out / 'jobs'}: --report-only: expected finished runs, found none")
    results = run(jobs, args)
    seeds = sorted({r["tags"]["seed"] for r in results})
    header = f"# Tactile reward ablation — task `{args.train.task}`, seeds {seeds}\n\n{_recipe(args)}"
    print(write_ablation_report(results, out, header, LABELS, PAPER_ORDER))
    if args.summary:
        merge_summary(Path(args.summary), args.train.task, pickup_summary(results))
    return 0


def splits_main(argv: list[str]) -> int:
    args = _parse(SplitsArgs, argv, "splits")
    out = _out(args, "splits")
    jobs = splits_jobs(args, out, reference_ids(args.train.refs))
    results = run(jobs, args)
    header = (f"# Train/eval splits — task `{args.train.task}`, {args.splits} split(s) per ratio\n\n"
              f"{_recipe(args)}")
    text = write_splits_report(results, out, header)
    if args.student:
        text += "\n\n" + controller_report(jobs, out, args)
    print(text)
    return 0


def controller_report(jobs, out: Path, args) -> str:
    """Distil every split's teacher (resumable: a finished split is read back) and append the table of
    student vs teacher completion (object-only terminations) to the splits report."""
    lines = ["## Controller (student) after distillation", "",
             "| Train:Eval | split | Student train / eval (%) | Teacher train / eval (%) |", "|---|---|---|---|"]
    for job in jobs:
        done = out / "students" / job.name / "split_result.json"
        res = (json.loads(done.read_text()) if done.exists() else
               distill_split(Path(job.run_dir), job.train["split"], done.parent,
                             budget_config(args.distill_budget, iterations=args.distill_iterations, seed=args.train.seed)))
        pct = lambda who: f"{100 * res['train'][who]:.1f} / {100 * res['eval'][who]:.1f}"  # noqa: E731
        lines.append(f"| {job.tags['ratio']} | {job.tags['split']} | {pct('student')} | {pct('teacher')} |")
    lines += ["", f"Object-only terminations (the student sees no hand reference); one DAgger run per split "
              f"(`{args.distill_budget}` preset, {args.distill_iterations} iterations)."]
    text = "\n".join(lines)
    write_text_atomic(out / "controller.md", text + "\n")
    report = out / "report.md"
    write_text_atomic(report, report.read_text() + "\n" + text + "\n")
    return text


def main(argv: list[str]) -> int:
    if argv and argv[0] in ("-h", "--help", "help"):
        print("usage: dextag experiment {" + ",".join(EXPERIMENTS) + "} [options]\n\n" + (__doc__ or "").strip())
        return 0
    if not argv or argv[0] not in EXPERIMENTS:
        raise DextagError(f"experiment: expected one of {', '.join(EXPERIMENTS)}, found {argv[0] if argv else 'nothing'}")
    module, _, func = EXPERIMENTS[argv[0]].partition(":")
    return getattr(importlib.import_module(module), func)(argv[1:])
