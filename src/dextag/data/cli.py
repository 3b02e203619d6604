"""`dextag data <sub> …`: a registry of sub-subcommands, each a `main(argv) -> int` in its own module.

Other packages plug in by adding one row to `SUBCOMMANDS`; their modules are imported lazily.
`dextag data import --format F …` is dispatched by `dextag.data.cli_import` through `IMPORT_FORMATS`
(in that module): `jsonl|mcap|auto` are the glove importer, `oakink2` calls
`dextag.data.importers.oakink2:import_main(argv)` with `--format oakink2` removed from `argv`.
"""

from __future__ import annotations

import sys

from dextag.errors import DextagError
from dextag.utils.lazy import import_command

# sub -> (module, function, help)
SUBCOMMANDS: dict[str, tuple[str, str, str]] = {
    "synth": ("dextag.synth.cli", "main", "synthetic demonstrations (written and imported like real recordings)"),
    "generate": ("dextag.data.cli_generate", "main", "random glove recordings (JSONL/MCAP) + a calibration recording"),
    "import": ("dextag.data.cli_import", "main", "import recordings (--format jsonl|mcap|auto|oakink2) into an HDF5 dataset"),
    "calibrate": ("dextag.data.cli_calibrate", "main", "tactile background from no-object recordings; apply to a dataset"),
    "validate": ("dextag.data.cli_validate", "main", "check HDF5 datasets against the schema; lists every failure"),
    "inspect": ("dextag.data.cli_inspect", "main", "table of demos: duration, fps, contact fraction per finger, missing data"),
    "plot": ("dextag.data.cli_plot", "main", "PNG plots of one demo: tactile strip, trajectories"),
    "plot-layout": ("dextag.data.cli_layout", "main", "draw the glove layout (regions, fingertip sets, missing cells) to PNG"),
    "qa": ("dextag.data.qa", "main", "quality report of a dataset"),
    "oakink2-fixtures": ("dextag.data.oakink2_fixtures", "main", "write a SYNTHETIC OakInk2-format folder (tests, CPU experiments)"),
}


def _usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = ["usage: dextag data <sub> [options]", "", "subcommands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, _, help_) in SUBCOMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    argv = list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        raise DextagError(f"dextag data: expected a subcommand in {', '.join(SUBCOMMANDS)}, found {name!r}")
    module_name, func_name, _ = SUBCOMMANDS[name]
    module = import_command(module_name, f"dextag data {name}")
    return int(getattr(module, func_name)(rest) or 0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
