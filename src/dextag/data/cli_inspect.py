"""`dextag data inspect FILE [--threshold N]`: a table of demos (frames, duration, fps, contact fraction
per finger by the proximity gate max_{P_i} t > threshold, frames filled across dropouts)."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from dextag.data.demo import FINGER_NAMES
from dextag.data.inspect import summarize
from dextag.data.layout import load_layout
from dextag.data.store import open_dataset


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="dextag data inspect", description=__doc__)
    parser.add_argument("file")
    parser.add_argument("--threshold", type=float, default=0.0, help="contact threshold on corrected maps")
    args = parser.parse_args(argv)
    ds, layout = open_dataset(args.file), load_layout()
    bg = "yes" if ds.background is not None else "no"
    table = Table(title=f"{args.file}: {len(ds)} demos, objects {', '.join(sorted(ds.catalogue))}, background {bg}")
    for col in ("demo", "object", "source", "frames", "dur s", "fps", *(f"{n} %" for n in FINGER_NAMES), "filled %", "ref"):
        table.add_column(col, justify="left" if col in ("demo", "object", "source") else "right")
    for demo in ds:
        s = summarize(demo, layout, args.threshold)
        contact = [f"{100 * c:.0f}" for c in s.contact_fraction] if s.contact_fraction else ["-"] * 5
        table.add_row(s.demo_id, s.object, s.source, str(s.frames), f"{s.duration:.2f}", f"{s.fps:g}", *contact,
                      f"{100 * s.filled_fraction:.1f}", "yes" if s.reference else "no")
    Console(width=160).print(table)
    return 0
