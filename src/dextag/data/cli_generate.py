"""`dextag data generate --out DIR [--n 2] [--format mcap] [--seed 0]`: random but sensible glove
recordings (and one no-object calibration recording) in the real recording format, for tests/demos."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from dextag.utils.atomic import write_text_atomic
from dextag.data.recording_gen import GenConfig, generate_calibration_streams, generate_streams, write_recording


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="dextag data generate", description=__doc__)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--n", type=int, default=2, help="number of demo recordings")
    parser.add_argument("--format", default="mcap", choices=("jsonl", "mcap"))
    parser.add_argument("--object", default="pen")
    parser.add_argument("--duration", type=float, default=4.0, help="s per recording")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    out = Path(args.out)
    cfg = GenConfig(duration=args.duration, object=args.object)
    for k in range(args.n):
        seed = args.seed * 1000 + k
        path = write_recording(out / f"rec{seed:04d}.{args.format}", generate_streams(seed, cfg), args.format)
        print(path)
    print(write_recording(out / f"calib{args.seed:04d}.{args.format}", generate_calibration_streams(args.seed), args.format))
    write_text_atomic(out / "generate.json", json.dumps({**vars(args), "config": dataclasses.asdict(cfg)}, indent=1))
    return 0
