"""`dextag experiment ablation|splits|scaling …`: the paper's experiments, one command each (resumable)."""

from __future__ import annotations

import importlib
from pathlib import Path

import tyro

from dextag.errors import DextagError
from dextag.rl.budgets import resolve_budget

EXPERIMENTS = {
    "ablation": "dextag.eval.cli:ablation_main",
    "splits": "dextag.eval.cli:splits_main",
    "scaling": "dextag.eval.scaling:main",
}


def _out(args, name: str) -> Path:
    return Path(args.out or f"results/{name}_{args.object}")


def ablation_main(argv: list[str]) -> int:
    from dextag.eval.experiments import LABELS, PAPER_ORDER, AblationArgs, ablation_jobs, run
    from dextag.eval.report import write_ablation_report

    args = tyro.cli(AblationArgs, args=argv)
    out = _out(args, "ablation")
    results = run(ablation_jobs(args, out), args)
    header = (f"# Tactile reward ablation — task `{args.object}`, budget `{args.budget}`, {args.seeds} seed(s)\n\n"
              f"References: `{args.refs}`; model `{args.model or resolve_budget(args.budget).model}`; actions `{args.action_mode}`.")
    print(write_ablation_report(results, out, header, LABELS, PAPER_ORDER))
    return 0


def splits_main(argv: list[str]) -> int:
    from dextag.eval.experiments import SplitsArgs, reference_ids, run, splits_jobs
    from dextag.eval.report import write_splits_report

    args = tyro.cli(SplitsArgs, args=argv)
    out = _out(args, "splits")
    jobs = splits_jobs(args, out, reference_ids(args.refs))
    results = run(jobs, args)
    header = (f"# Train/eval splits — task `{args.object}`, budget `{args.budget}`, {args.splits} split(s) per "
              f"ratio\n\nReferences: `{args.refs}`; model `{args.model or resolve_budget(args.budget).model}`; actions `{args.action_mode}`.")
    print(write_splits_report(results, out, header))
    return 0


def main(argv: list[str]) -> int:
    if argv and argv[0] in ("-h", "--help", "help"):
        print("usage: dextag experiment {" + ",".join(EXPERIMENTS) + "} [options]\n\n" + (__doc__ or "").strip())
        return 0
    if not argv or argv[0] not in EXPERIMENTS:
        raise DextagError(f"experiment: expected one of {', '.join(EXPERIMENTS)}, found {argv[0] if argv else 'nothing'}")
    module, _, func = EXPERIMENTS[argv[0]].partition(":")
    return getattr(importlib.import_module(module), func)(argv[1:])
