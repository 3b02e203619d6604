"""`dextag data synth --object pen --n 100 --noise paper --seed 0 --out FILE.h5`: synthetic glove demos.

Writes the raw recordings (+ no-object calibration recordings) under `--raw-dir` (default: beside the
output, `FILE.raw/`), then imports them with the real pipeline into one HDF5 dataset, and saves the
resolved config as `FILE.synth.json`.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro

from dextag.errors import DextagError
from dextag.synth.generate import SynthConfig, synthesize_dataset
from dextag.utils.atomic import write_text_atomic


@dataclass
class SynthArgs:
    """Synthetic demonstrations, written and imported like real glove recordings."""

    out: Path
    """output HDF5 dataset"""
    object: Literal["pen", "hammer", "cup", "spoon", "stick"] = "pen"
    n: int = 10
    """number of demo recordings"""
    noise: Literal["clean", "low", "paper", "high"] = "paper"
    seed: int = 0
    raw_dir: Path | None = None
    """where the raw recordings go (default: OUT with suffix .raw); a rerun with the same settings resumes there"""
    format: Literal["jsonl", "mcap"] = "jsonl"
    demonstrators: int = SynthConfig.demonstrators
    """human hands in the pool (scale 1.05-1.20, perturbed segments)"""
    physics: bool = SynthConfig.physics
    """record the plan as simulated in MuJoCo (the object free); --no-physics: the kinematic plan itself"""
    max_attempts: int = SynthConfig.max_attempts
    """plans drawn per demo until one keeps the simulated object within the paper limits of the plan"""
    write_letters: int = SynthConfig.write_letters
    """pen demos write a word of this many random capitals with the `dextag traj pen` font (0: 2-4 random strokes)"""
    same_plan: tuple[int, int] | None = None
    """DEMO ATTEMPT: every demo replays the plan of that demo index and attempt (see its .draw.json) and writes its
    own word: variants of one demonstration that differ only in what they write (needs --write-letters)"""
    workers: int = 1
    """processes drawing demos in parallel (the files do not depend on it)"""


def main(argv: list[str]) -> int:
    args = tyro.cli(SynthArgs, args=argv, prog="dextag data synth")
    if args.n < 1:
        raise DextagError(f"--n: expected a positive number of demos, found {args.n}")
    if args.demonstrators < 1:
        raise DextagError(f"--demonstrators: expected >= 1, found {args.demonstrators}")
    if args.max_attempts < 1:
        raise DextagError(f"--max-attempts: expected >= 1, found {args.max_attempts}")
    if args.write_letters < 0 or (args.write_letters and args.object != "pen"):
        raise DextagError(f"--write-letters: expected 0, or a positive count for --object pen, found {args.write_letters}"
                          f" for {args.object}")
    if args.same_plan is not None and (not args.write_letters or min(args.same_plan) < 0):
        raise DextagError(f"--same-plan: expected a demo index and attempt >= 0 with --write-letters, found "
                          f"{args.same_plan} with --write-letters {args.write_letters}")
    raw = args.raw_dir or args.out.with_suffix(".raw")
    cfg = SynthConfig(demonstrators=args.demonstrators, fmt=args.format, physics=args.physics,
                      max_attempts=args.max_attempts, write_letters=args.write_letters,
                      same_plan=args.same_plan)
    summary = synthesize_dataset(args.object, args.n, args.noise, args.seed, args.out, raw, cfg, workers=args.workers)
    resolved = {"args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
                "config": dataclasses.asdict(cfg), "summary": summary}
    write_text_atomic(args.out.with_suffix(".synth.json"), json.dumps(resolved, indent=1, default=str))
    print(json.dumps({k: v for k, v in summary.items() if k not in ("import_report", "dropped")}
                     | {"dropped_demos": len(summary["dropped"])}))
    for line in summary["import_report"]:
        print(f"import: {line}")
    for line in summary["dropped"]:
        print(f"dropped: {line}")
    return 0
