"""`dextag data inspect FILE [--threshold N] [--out TABLE.md]`: a table of demos (frames, duration, fps,
contact fraction per finger by the proximity gate max_{P_i} t > threshold, frames filled across dropouts)."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from dextag.data.demo import FINGER_NAMES
from dextag.data.inspect import summarize
from dextag.data.layout import load_layout
from dextag.data.store import open_dataset
from dextag.utils.atomic import write_text_atomic

COLUMNS = ("demo", "object", "source", "frames", "dur s", "fps", *(f"{n} %" for n in FINGER_NAMES), "filled %", "ref")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="dextag data inspect", description=__doc__)
    parser.add_argument("file")
    parser.add_argument("--threshold", type=float, default=0.0, help="contact threshold on corrected maps")
    parser.add_argument("--out", default=None, help="also write the table as Markdown")
    args = parser.parse_args(argv)
    ds, layout = open_dataset(args.file), load_layout()
    title = (f"{args.file}: {len(ds)} demos, objects {', '.join(sorted(ds.catalogue))}, "
             f"background {'yes' if ds.background is not None else 'no'}")
    rows = []
    for demo in ds:
        s = summarize(demo, layout, args.threshold)
        contact = [f"{100 * c:.0f}" for c in s.contact_fraction] if s.contact_fraction else ["-"] * 5
        rows.append([s.demo_id, s.object, s.source, str(s.frames), f"{s.duration:.2f}", f"{s.fps:g}", *contact,
                     f"{100 * s.filled_fraction:.1f}", "yes" if s.reference else "no"])
    table = Table(title=title)
    for col in COLUMNS:
        table.add_column(col, justify="left" if col in ("demo", "object", "source") else "right")
    for row in rows:
        table.add_row(*row)
    Console(width=160).print(table)
    if args.out:
        lines = [f"# {title}", "", "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
        write_text_atomic(args.out, "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n")
    return 0
