"""`dextag data calibrate CAL… --out BG.npy [--apply DATASET.h5]`: tactile background from no-object
recordings (pixelwise max); `--apply` stores it in a dataset and recomputes every demo's corrected map."""

from __future__ import annotations

import argparse

import numpy as np

from dextag.data.calibrate import background, calibration_maps, correct
from dextag.data.layout import load_layout
from dextag.data.store import open_dataset, write_dataset
from dextag.utils.atomic import atomic_path


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="dextag data calibrate", description=__doc__)
    parser.add_argument("recordings", nargs="+", help="calibration recordings (.jsonl/.mcap) or .npy map stacks")
    parser.add_argument("--out", required=True, help="background map .npy (24,32) float32")
    parser.add_argument("--apply", default=None, help="dataset whose tactile maps are re-corrected in place")
    parser.add_argument("--layout", default=None)
    args = parser.parse_args(argv)
    layout = load_layout(args.layout)
    maps = calibration_maps(args.recordings)
    bg = background(maps, layout.valid)
    with atomic_path(args.out, suffix=".npy") as tmp:
        np.save(tmp, bg)
    print(f"{args.out}: background from {len(maps)} maps, max {bg.max():.3f} {layout.units}")
    if args.apply:
        ds = open_dataset(args.apply)
        demos = list(ds)
        for d in demos:
            if d.tactile_raw is not None:
                d.tactile = correct(d.tactile_raw, bg, layout.valid)
        write_dataset(args.apply, demos, background=bg, catalogue=ds.catalogue,
                      calibration={"n_maps": len(maps), "sources": ",".join(args.recordings)}, layout=layout)
        print(f"{args.apply}: {len(demos)} demos re-corrected")
    return 0
