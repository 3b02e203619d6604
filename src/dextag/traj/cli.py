"""`dextag traj pen|hammer …`: plan a rule-based object trajectory, write it as a Demo HDF5 + a PNG."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Union

import tyro

from dextag.assets.objects import get_object
from dextag.traj.hammer import HammerSwingConfig, plan_hammer_swings
from dextag.traj.pen import PenWritingConfig, plan_pen_writing, tip_positions


@dataclass
class PenArgs:
    out: Path  # output HDF5 (Demo format, one demo)
    plan: PenWritingConfig = dataclasses.field(default_factory=PenWritingConfig)
    png: Path | None = None  # picture of the path; default OUT with .png
    seed: int = 0  # unused by the deterministic planner; kept for the --seed convention


@dataclass
class HammerArgs:
    out: Path
    plan: HammerSwingConfig = dataclasses.field(default_factory=HammerSwingConfig)
    png: Path | None = None
    seed: int = 0


def main(argv: list[str]) -> int:
    from dextag.data.store import write_dataset
    from dextag.traj.io import hammer_geometry, pen_geometry, to_demo
    from dextag.traj.plot import plot_trajectory

    args = tyro.cli(Union[Annotated[PenArgs, tyro.conf.subcommand("pen")],
                          Annotated[HammerArgs, tyro.conf.subcommand("hammer")]], args=argv)
    if isinstance(args, PenArgs):
        spec = get_object("pen")
        geom = pen_geometry(spec)
        traj = plan_pen_writing(args.plan, geom)
        point, name, demo_id = tip_positions(traj, geom), "pen", f"write_{args.plan.text.replace(' ', '_')}"
    else:
        spec = get_object("hammer")
        traj = plan_hammer_swings(args.plan, hammer_geometry(spec))
        point, name, demo_id = None, "hammer", f"swing_{args.plan.n_swings}"
    write_dataset(args.out, [to_demo(traj, demo_id, name)])
    png = plot_trajectory(traj, args.png or args.out.with_suffix(".png"), point=point)
    print(f"wrote {args.out} ({demo_id}: {len(traj)} frames, {traj.t[-1]:.1f} s at {traj.fps:g} Hz) and {png}")
    return 0
