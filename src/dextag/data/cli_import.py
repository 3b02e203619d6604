"""`dextag data import REC… --out FILE.h5 [--format auto|jsonl|mcap|oakink2] …`: recordings -> dataset.

`IMPORT_FORMATS` maps a format to `module:function(argv)`; `oakink2` is the OakInk2 importer, which
receives the arguments with `--format oakink2` removed. The glove formats are handled here.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys

from tqdm import tqdm

from dextag.data.calibrate import background as make_background
from dextag.data.calibrate import calibration_maps, load_background
from dextag.data.catalogue import load_catalogue
from dextag.data.importers.wuji_glove import import_recording, load_import_config
from dextag.data.layout import load_layout
from dextag.data.store import append_demos, write_dataset
from dextag.errors import DextagError
from dextag.utils.atomic import write_text_atomic

IMPORT_FORMATS: dict[str, str] = {"oakink2": "dextag.data.importers.oakink2:import_main"}
GLOVE_FORMATS = ("auto", "jsonl", "mcap")


def main(argv: list[str]) -> int:
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--format", default="auto")
    known, rest = pre.parse_known_args(argv)
    if known.format in IMPORT_FORMATS:
        module, func = IMPORT_FORMATS[known.format].split(":")
        return int(getattr(importlib.import_module(module), func)(rest) or 0)
    if known.format not in GLOVE_FORMATS:
        raise DextagError(f"dextag data import: expected --format in {', '.join(GLOVE_FORMATS + tuple(IMPORT_FORMATS))}, found {known.format!r}")
    parser = argparse.ArgumentParser(prog="dextag data import", description=__doc__)
    parser.add_argument("--format", default="auto", help=f"one of {', '.join(GLOVE_FORMATS + tuple(IMPORT_FORMATS))}")
    parser.add_argument("recordings", nargs="+", help=".jsonl / .mcap glove recordings")
    parser.add_argument("--out", required=True, help="HDF5 dataset to write")
    parser.add_argument("--append", action="store_true", help="add to an existing dataset")
    parser.add_argument("--config", default=None, help="ImportConfig JSON (clock_offsets, controller_to_wrist_*, max_gap, …)")
    parser.add_argument("--fps", type=float, default=None, help="common clock rate (default: ImportConfig.fps = 50)")
    parser.add_argument("--background", default=None, help="background .npy or dataset .h5")
    parser.add_argument("--calibration", nargs="*", default=[], help="calibration recordings: background from these")
    parser.add_argument("--catalogue", default=None, help="object catalogue JSON (default: builtin objects)")
    parser.add_argument("--seed", type=int, default=0, help="unused (import is deterministic); accepted for uniformity")
    args = parser.parse_args(argv)
    cfg, layout = load_import_config(args.config, fps=args.fps), load_layout()
    bg = load_background(args.background) if args.background else None
    if args.calibration:
        bg = make_background(calibration_maps(args.calibration), layout.valid)
    report: list[str] = []
    demos = [d for rec in tqdm(args.recordings, desc="import", unit="rec", disable=len(args.recordings) < 4)
             for d in import_recording(rec, cfg, bg, args.format, layout, report)]
    catalogue = load_catalogue(args.catalogue) if args.catalogue else None
    if args.append:
        append_demos(args.out, demos, catalogue=catalogue, background=bg)
    else:
        write_dataset(args.out, demos, background=bg, catalogue=catalogue, layout=layout)
    for line in report:
        print(f"note: {line}", file=sys.stderr)
    write_text_atomic(f"{args.out}.import.json", json.dumps({"config": dataclasses.asdict(cfg), "recordings": args.recordings,
                                                            "background": args.background or args.calibration or None,
                                                            "report": report}, indent=1))
    print(f"{args.out}: {len(demos)} demos from {len(args.recordings)} recordings")
    return 0
