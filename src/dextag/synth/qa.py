"""`dextag data qa FILE --out DIR [--replay N]`: the dataset quality report (`data.qa`) plus, for synthetic demos,
the physics replay of their recorded ground truth (`synth.replay.replay`)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro

from dextag.data.demo import Demo
from dextag.data.qa import run_qa
from dextag.errors import DextagError
from dextag.synth.replay import replay


@dataclass
class QAArgs:
    """Quality report of a dataset (markdown + plots)."""

    file: tyro.conf.Positional[Path]
    """dataset to check"""
    out: Path
    """report folder"""
    replay: int = 0
    """physics-replay the first N demos with synthetic ground truth (0 = none)"""
    plots: int = 4
    """contact-timeline plots for the first N demos"""


def replay_summary(demo: Demo) -> dict:
    """The consistency replay of one demo with synthetic ground truth (`extras["human_hand"]`, ...): share of frames
    with the object within 58 mm / 43.7 deg, passed, median position (mm) and rotation (deg) errors."""
    r = replay(demo)
    return {"share": r.share_within, "passed": r.passed, "pos_err_median_mm": float(np.median(r.pos_error) * 1000),
            "rot_err_median_deg": float(np.median(r.rot_error_deg))}


def main(argv: list[str]) -> int:
    args = tyro.cli(QAArgs, args=argv, prog="dextag data qa")
    if not args.file.exists():
        raise DextagError(f"{args.file}: expected a dataset file, found nothing")
    s = run_qa(args.file, args.out, args.replay, args.plots, replay=replay_summary)
    print(json.dumps({"report": str(args.out / "report.md"), "demos": s["demos"], "pooled": s["pooled"],
                      "noncontact_energy_removed": s["noncontact_energy_removed"], "flagged": len(s["flagged"])}))
    return 0
