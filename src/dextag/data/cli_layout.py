"""`dextag data plot-layout [--layout FILE] [--out PNG]`: validate a glove layout and draw it."""

from __future__ import annotations

import argparse

from dextag.data.layout import load_layout
from dextag.data.plots import plot_layout


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="dextag data plot-layout", description=__doc__)
    parser.add_argument("--layout", default=None, help="layout JSON (default: the packaged glove_layout.json)")
    parser.add_argument("--out", default="runs/glove_layout.png", help="output PNG")
    args = parser.parse_args(argv)
    layout = load_layout(args.layout)
    path = plot_layout(layout, args.out)
    print(f"{path}: {layout.n_valid} cells, {len(layout.region_names)} regions, "
          f"P1..P5 sizes {[len(p) for p in layout.fingertip_pixels]}")
    return 0
