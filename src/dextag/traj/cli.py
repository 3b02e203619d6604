"""`dextag traj pen|hammer …`: plan a rule-based object trajectory, write it as a Demo HDF5 + a PNG."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
import tyro

from dextag.assets.objects import get_object
from dextag.data.demo import PHASES
from dextag.data.store import open_dataset, write_dataset
from dextag.errors import DextagError
from dextag.paths.segments import ObjectTrajectory
from dextag.paths.writing import PenWritingConfig
from dextag.traj.hammer import HammerSwingConfig, plan_hammer_swings
from dextag.traj.io import hammer_geometry, pen_geometry, to_demo
from dextag.traj.pen import placed_like, plan_pen_writing, tip_positions
from dextag.traj.plot import plot_trajectory


@dataclass
class PenArgs:
    out: Path  # output HDF5 (Demo format, one demo)
    plan: PenWritingConfig = dataclasses.field(default_factory=PenWritingConfig)
    png: Path | None = None  # picture of the path; default OUT with .png
    seed: int = 0  # unused by the deterministic planner; kept for the --seed convention
    like: Path | None = None
    """a demo HDF5: place, lift and tilt the pen as its demo `--like-id` does (overrides those --plan fields)"""
    like_id: str | None = None
    """the demo of --like (default: its first)"""
    like_height: bool = True
    """with --like: write as high above the table as the demo's tip does (--no-like-height: on the table)"""
    like_until: Literal["plan", "pickup", "reorient"] = "plan"
    """with --like: the pen's poses up to the end of this phase are the demo's own (its fingers nudge and roll the pen
    as they close; its reorientation turns it in the hand); the plan goes on from there (plan: all planned)"""


@dataclass
class HammerArgs:
    out: Path
    plan: HammerSwingConfig = dataclasses.field(default_factory=HammerSwingConfig)
    png: Path | None = None
    seed: int = 0


def main(argv: list[str]) -> int:
    args = tyro.cli(Union[Annotated[PenArgs, tyro.conf.subcommand("pen")],
                          Annotated[HammerArgs, tyro.conf.subcommand("hammer")]], args=argv)
    if isinstance(args, PenArgs):
        spec = get_object("pen")
        geom = pen_geometry(spec)
        plan, prefix = (args.plan, None) if args.like is None else _placed_like(args, geom)
        traj = plan_pen_writing(plan, geom, prefix)
        point, name, demo_id = tip_positions(traj, geom), "pen", f"write_{plan.text.replace(' ', '_')}"
    else:
        spec = get_object("hammer")
        traj = plan_hammer_swings(args.plan, hammer_geometry(spec))
        point, name, demo_id = None, "hammer", f"swing_{args.plan.n_swings}"
    write_dataset(args.out, [to_demo(traj, demo_id, name)])
    png = plot_trajectory(traj, args.png or args.out.with_suffix(".png"), point=point)
    print(f"wrote {args.out} ({demo_id}: {len(traj)} frames, {traj.t[-1]:.1f} s at {traj.fps:g} Hz) and {png}")
    return 0


def _placed_like(args: PenArgs, geom):
    demos = open_dataset(args.like)
    if not len(demos):
        raise DextagError(f"{args.like}: --like: expected a dataset with demos, found none")
    demo_id = args.like_id or demos.demo_ids[0]
    d = demos.load(demo_id)
    if d.object != "pen" or d.phase is None:
        raise DextagError(f"{args.like}:{demo_id}: expected a pen demo with phases, found {d.object!r}")
    plan = placed_like(args.plan, geom, d.object_pos, d.object_quat, d.phase, d.fps, keep_height=args.like_height)
    print("placed like " + demo_id + ": " + ", ".join(
        f"{k}={v}" for k, v in dataclasses.asdict(plan).items() if v != getattr(args.plan, k)))
    prefix = None
    if args.like_until != "plan":
        frames = np.flatnonzero(d.phase == PHASES.index(args.like_until))
        if not len(frames):
            raise DextagError(f"{args.like}:{demo_id}: --like-until: expected a {args.like_until} phase, found none")
        end = int(frames[-1]) + 1
        names = [PHASES[p] if PHASES[p] in ObjectTrajectory.PHASES else "approach" for p in d.phase[:end]]
        prefix = (d.object_pos[:end], d.object_quat[:end], np.array([ObjectTrajectory.PHASES.index(n) for n in names]))
        print(f"the demo's poses through its {args.like_until}: {end} frames")
    return plan, prefix
