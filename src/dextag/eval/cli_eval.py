"""`dextag eval RUN`: Trajectory Completion per reference (mean ± std), Obj/Hand rewards, JSON + CSV, videos."""

from __future__ import annotations

import json
from dataclasses import dataclass

import torch
import tyro

from dextag.eval.teacher import evaluate_run


@dataclass
class EvalArgs:
    """Deterministic rollouts of every reference of a split from frame 0 (writes RUN/eval/<split>.json|csv)."""

    run: tyro.conf.Positional[str]
    split: str = "train"  # train | eval | all
    video: int = 0  # videos of the first N references (scene | reference map | simulated map)
    floor: bool = True  # also roll out the open-loop replay of the same references
    refs: str | None = None  # reference HDF5 instead of the run's (the same references regenerated elsewhere)
    threads: int | None = 1  # torch intra-op threads
    rollouts: int = 16  # save the first N episodes for `dextag view RUN` (RUN/eval/rollouts/<split>/<ref>.npz)


def main(argv: list[str]) -> int:
    args = tyro.cli(EvalArgs, args=argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    out = evaluate_run(args.run, args.split, args.video, args.floor, args.refs, args.rollouts)
    floor = out.get("replay_floor", {})
    line = f"pickups: {out['pickups']} of {out['pickup_references']}; completion {out['summary']['completion']['mean']:.3f}"
    if floor:
        line += f" (open-loop replay: {floor['pickups']} pickups, {floor['summary']['completion']['mean']:.3f})"
    print(line)
    print(json.dumps({"split": out["split"], "references": out["references"], "pickups": out["pickups"],
                      **out["summary"], "replay_floor": floor.get("summary"), "floor_pickups": floor.get("pickups")}))
    return 0
