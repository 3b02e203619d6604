"""`dextag data plot FILE --demo ID [--out DIR] [--frames 8]`: PNGs of one demo (tactile strip, trajectories)."""

from __future__ import annotations

import argparse
from pathlib import Path

from dextag.data.layout import load_layout
from dextag.data.plots import plot_tactile_strip, plot_trajectories
from dextag.data.store import open_dataset


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="dextag data plot", description=__doc__)
    parser.add_argument("file")
    parser.add_argument("--demo", default=None, help="demo id, or an index into the file's demos (default: 0)")
    parser.add_argument("--out", default="runs/plots", help="output folder")
    parser.add_argument("--frames", type=int, default=8, help="tactile frames in the strip")
    args = parser.parse_args(argv)
    ds = open_dataset(args.file)
    key = args.demo or "0"
    if key not in ds and key.isdigit() and int(key) < len(ds):
        key = ds.demo_ids[int(key)]
    demo = ds.load(key)
    out = Path(args.out)
    for path in (plot_tactile_strip(demo, load_layout(), out / f"{demo.demo_id}_tactile.png", args.frames),
                 plot_trajectories(demo, out / f"{demo.demo_id}_trajectories.png")):
        print(path)
    return 0
