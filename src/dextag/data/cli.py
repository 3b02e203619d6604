"""`dextag data <sub> …`: one tyro dataclass per subcommand, its `run()` calling the data library.

`SUBCOMMANDS` maps a name to its dataclass (parsed here) or to `"module:function"`, a `main(argv) -> int` of
another package (imported lazily: `synth` needs the simulator). `dextag data import --format F` goes to
`IMPORT_FORMATS[F]`, a `"module:function(argv)"` called with `--format F` removed from `argv` (`oakink2`: the
OakInk2 importer); the glove formats `auto|jsonl|mcap` are `Import` here. Bad input raises `DextagError`;
nothing here catches it. The importers need torch: they are imported in `run()`, so that `validate`,
`inspect`, the plots and `--help` start in a fraction of a second.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import tyro
from rich.console import Console
from rich.table import Table
from tqdm import tqdm
from tyro.conf import Positional

from dextag.data.calibrate import background as make_background
from dextag.data.calibrate import calibration_maps, correct, load_background
from dextag.data.catalogue import load_catalogue
from dextag.data.demo import FINGER_NAMES
from dextag.data.inspect import summarize
from dextag.data.plots import plot_layout, plot_tactile_strip, plot_trajectories
from dextag.data.store import append_demos, check_demos, open_dataset, write_dataset
from dextag.data.validate import validate_file
from dextag.errors import DextagError, ValidationError
from dextag.glove.layout import load_layout
from dextag.utils.atomic import atomic_path, write_text_atomic
from dextag.utils.io_guard import check_inputs_exist, check_output
from dextag.utils.lazy import import_command

IMPORT_FORMATS: dict[str, str] = {"oakink2": "dextag.data.importers.oakink2:import_main"}
GLOVE_FORMATS = ("auto", "jsonl", "mcap")


def _need(values: tuple[str, ...], what: str) -> None:
    if not values:
        raise DextagError(f"expected at least one {what}, found none")


def _first_problem(problems: list[str]) -> None:
    """One line for demos that break the schema: the first problem (and how many more)."""
    if problems:
        raise DextagError(problems[0] + (f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""))


@dataclass
class Generate:
    """Random but sensible glove recordings (and one no-object calibration recording) in the real recording
    format, for tests and demos: `OUT/rec<seed*1000+k>.<format>`, `OUT/calib<seed>.<format>`, `OUT/generate.json`."""

    out: str
    """output folder"""
    n: int = 2
    """number of demo recordings"""
    format: Literal["jsonl", "mcap"] = "mcap"
    object: str = "pen"
    duration: float = 4.0
    """s per recording"""
    seed: int = 0

    def run(self) -> None:
        from dextag.data.recording_gen import (GenConfig, generate_calibration_streams, generate_streams,  # torch
                                               write_recording)

        out, cfg = check_output(self.out, folder=True), GenConfig(duration=self.duration, object=self.object)
        for k in range(self.n):
            seed = self.seed * 1000 + k
            print(write_recording(out / f"rec{seed:04d}.{self.format}", generate_streams(seed, cfg), self.format))
        print(write_recording(out / f"calib{self.seed:04d}.{self.format}", generate_calibration_streams(self.seed),
                              self.format))
        write_text_atomic(out / "generate.json",
                          json.dumps({**dataclasses.asdict(self), "config": dataclasses.asdict(cfg)}, indent=1))


@dataclass
class Import:
    """Glove recordings (.jsonl / .mcap) -> one HDF5 dataset (+ `OUT.import.json`: config, sources, report).
    `--format oakink2` is the OakInk2 importer: `dextag data import --format oakink2 --help`."""

    recordings: Positional[tuple[str, ...]]
    """.jsonl / .mcap glove recordings"""
    out: str
    """HDF5 dataset to write"""
    format: str = "auto"
    """one of auto, jsonl, mcap, oakink2"""
    append: bool = False
    """add to an existing dataset"""
    config: str | None = None
    """ImportConfig JSON (clock_offsets, controller_to_wrist_*, max_gap, …)"""
    fps: float | None = None
    """common clock rate (default: ImportConfig.fps = 50)"""
    background: str | None = None
    """background .npy or dataset .h5"""
    calibration: tuple[str, ...] = ()
    """calibration recordings: the background from these"""
    catalogue: str | None = None
    """object catalogue JSON (default: builtin objects)"""
    object_poses: tuple[str, ...] = ()
    """FoundationPose ob_in_cam directories, one per recording: they replace its object stream (docs/deployment.md)"""
    camera_calibration: str | None = None
    """the pose camera's extrinsics (parent `world`) for --object-poses"""
    seed: int = 0
    """unused (import is deterministic); accepted for uniformity"""

    def run(self) -> None:
        if self.format not in GLOVE_FORMATS:
            raise DextagError(f"dextag data import: expected --format in {', '.join((*GLOVE_FORMATS, *IMPORT_FORMATS))}"
                              f", found {self.format!r}")
        _need(self.recordings, "recording (.jsonl / .mcap)")
        inputs = (*self.recordings, self.config, self.background, *self.calibration, self.catalogue)
        check_inputs_exist(inputs)
        extra = [getattr(self, name, None) for name in ("object_poses", "camera_calibration")]  # pose folders
        inputs += tuple(p for value in extra for p in (value if isinstance(value, (tuple, list)) else [value]))
        check_output(self.out, [] if self.append else inputs)
        check_output(f"{self.out}.import.json", (*inputs, self.out))
        from dextag.data.importers.wuji_glove import import_recording, load_import_config  # torch

        cfg, layout = load_import_config(self.config, fps=self.fps), load_layout()
        bg = load_background(self.background) if self.background else None
        if self.calibration:
            bg = make_background(calibration_maps(self.calibration, value_range=layout.value_range), layout.valid)
        report: list[str] = []
        if self.object_poses:
            from dextag.data.importers.foundationpose import import_with_poses  # torch

            demos = import_with_poses(self.recordings, self.object_poses, self.camera_calibration, cfg, bg,
                                      self.format, layout, report)
        else:
            demos = [d for rec in tqdm(self.recordings, desc="import", unit="rec", disable=len(self.recordings) < 4)
                     for d in import_recording(rec, cfg, bg, self.format, layout, report)]
        catalogue = load_catalogue(self.catalogue) if self.catalogue else None
        if self.append:
            append_demos(self.out, demos, catalogue=catalogue, background=bg)
        else:
            write_dataset(self.out, demos, background=bg, catalogue=catalogue, layout=layout)
        for line in report:
            print(f"note: {line}", file=sys.stderr)
        write_text_atomic(f"{self.out}.import.json", json.dumps(
            {"config": dataclasses.asdict(cfg), "recordings": list(self.recordings),
             "background": self.background or list(self.calibration) or None, "report": report}, indent=1))
        print(f"{self.out}: {len(demos)} demos from {len(self.recordings)} recordings")


@dataclass
class Calibrate:
    """Tactile background from no-object recordings (pixelwise max); `--apply` stores it in a dataset and
    recomputes every demo's corrected map."""

    recordings: Positional[tuple[str, ...]]
    """calibration recordings (.jsonl/.mcap) or .npy map stacks"""
    out: str
    """background map .npy (24,32) float32"""
    apply: str | None = None
    """dataset whose tactile maps are re-corrected in place"""
    layout: str | None = None
    """glove layout JSON (default: packaged)"""

    def run(self) -> None:
        _need(self.recordings, "calibration recording")
        check_inputs_exist((*self.recordings, self.layout, self.apply))
        check_output(self.out, (*self.recordings, self.layout, self.apply))
        layout = load_layout(self.layout)
        maps = calibration_maps(self.recordings, value_range=layout.value_range)
        bg = make_background(maps, layout.valid)
        if self.apply:  # everything checked before the first byte is written (the .npy included)
            ds = open_dataset(self.apply)
            demos = list(ds)
            for d in demos:
                if d.tactile_raw is not None:
                    d.tactile = correct(d.tactile_raw, bg, layout.valid)
            _first_problem(check_demos(demos, ds.catalogue, self.apply, layout))
        with atomic_path(self.out, suffix=".npy") as tmp:
            np.save(tmp, bg)
        print(f"{self.out}: background from {len(maps)} maps, max {bg.max():.3f} {layout.units}")
        if self.apply:
            write_dataset(self.apply, demos, background=bg, catalogue=ds.catalogue, layout=layout,
                          calibration={"n_maps": len(maps), "sources": ",".join(self.recordings)}, source=self.apply)
            print(f"{self.apply}: {len(demos)} demos re-corrected")


@dataclass
class Validate:
    """Check datasets against the schema; every failure one line, exit 2."""

    files: Positional[tuple[str, ...]]
    """HDF5 dataset files"""
    layout: str | None = None
    """glove layout JSON (default: packaged)"""

    def run(self) -> None:
        _need(self.files, "HDF5 dataset file")
        layout, problems = load_layout(self.layout), []
        for path in self.files:
            found = validate_file(path, layout)
            problems += found
            if not found:
                print(f"{path}: ok")
        if problems:
            raise ValidationError(problems)


INSPECT_COLUMNS = ("demo", "object", "source", "frames", "dur s", "fps", *(f"{n} %" for n in FINGER_NAMES),
                   "filled %", "ref")


@dataclass
class Inspect:
    """A table of demos: frames, duration, fps, contact fraction per finger (proximity gate max_{P_i} t >
    threshold), frames filled across dropouts."""

    file: Positional[str]
    threshold: float = 0.0
    """contact threshold on corrected maps"""
    out: str | None = None
    """also write the table as Markdown"""

    def run(self) -> None:
        if self.out:
            check_output(self.out, [self.file])
        ds, layout = open_dataset(self.file), load_layout()
        title = (f"{self.file}: {len(ds)} demos, objects {', '.join(sorted(ds.catalogue))}, "
                 f"background {'yes' if ds.background is not None else 'no'}")
        rows = []
        for demo in ds:
            s = summarize(demo, layout, self.threshold)
            contact = [f"{100 * c:.0f}" for c in s.contact_fraction] if s.contact_fraction else ["-"] * 5
            rows.append([s.demo_id, s.object, s.source, str(s.frames), f"{s.duration:.2f}", f"{s.fps:g}", *contact,
                         f"{100 * s.filled_fraction:.1f}", "yes" if s.reference else "no"])
        table = Table(title=title)
        for col in INSPECT_COLUMNS:
            table.add_column(col, justify="left" if col in ("demo", "object", "source") else "right")
        for row in rows:
            table.add_row(*row)
        Console(width=160).print(table)
        if self.out:
            lines = [f"# {title}", "", "| " + " | ".join(INSPECT_COLUMNS) + " |", "|" + "---|" * len(INSPECT_COLUMNS)]
            write_text_atomic(self.out, "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n")


@dataclass
class Plot:
    """PNGs of one demo: `OUT/<demo>_tactile.png` (tactile strip), `OUT/<demo>_trajectories.png`."""

    file: Positional[str]
    demo: str | None = None
    """demo id, or an index into the file's demos (default: 0)"""
    out: str = "runs/plots"
    """output folder"""
    frames: int = 8
    """tactile frames in the strip"""

    def run(self) -> None:
        check_output(self.out, [self.file], folder=True)
        ds = open_dataset(self.file)
        key = self.demo or "0"
        if key not in ds and key.isdigit() and int(key) < len(ds):
            key = ds.demo_ids[int(key)]
        demo, out = ds.load(key), Path(self.out)
        print(plot_tactile_strip(demo, load_layout(), out / f"{demo.demo_id}_tactile.png", self.frames))
        print(plot_trajectories(demo, out / f"{demo.demo_id}_trajectories.png"))


@dataclass
class PlotLayout:
    """Validate a glove layout and draw it (regions, fingertip sets, missing cells) to PNG."""

    layout: str | None = None
    """layout JSON (default: the packaged glove_layout.json)"""
    out: str = "runs/glove_layout.png"
    """output PNG"""

    def run(self) -> None:
        check_output(self.out, [self.layout])
        layout = load_layout(self.layout)
        path = plot_layout(layout, self.out)
        print(f"{path}: {layout.n_valid} cells, {len(layout.region_names)} regions, "
              f"P1..P5 sizes {[len(p) for p in layout.fingertip_pixels]}")


# sub -> (dataclass parsed here, or "module:function(argv) -> int" of another package; one-line help)
SUBCOMMANDS: dict[str, tuple[type | str, str]] = {
    "synth": ("dextag.synth.cli:main", "synthetic demonstrations (written and imported like real recordings)"),
    "generate": (Generate, "random glove recordings (JSONL/MCAP) + a calibration recording"),
    "import": (Import, "import recordings (--format jsonl|mcap|auto|oakink2) into an HDF5 dataset"),
    "calibrate": (Calibrate, "tactile background from no-object recordings; apply to a dataset"),
    "validate": (Validate, "check HDF5 datasets against the schema; lists every failure"),
    "inspect": (Inspect, "table of demos: duration, fps, contact fraction per finger, missing data"),
    "plot": (Plot, "PNG plots of one demo: tactile strip, trajectories"),
    "plot-layout": (PlotLayout, "draw the glove layout (regions, fingertip sets, missing cells) to PNG"),
    "qa": ("dextag.synth.qa:main", "quality report of a dataset"),
    "oakink2-fixtures": ("dextag.synth.oakink2:main",
                         "write a SYNTHETIC OakInk2-format folder from the synthetic generator (or --source scripted)"),
}


def _usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = ["usage: dextag data <sub> [options]", "", "subcommands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, help_) in SUBCOMMANDS.items()]
    return "\n".join(lines + ["", "`dextag data <sub> --help` for the options of one subcommand."])


def _import_format(argv: list[str]) -> tuple[str, list[str]]:
    """`--format F` (or `--format=F`) of `argv`, and `argv` without it; ("auto", argv) if absent."""
    for i, arg in enumerate(argv):
        if arg == "--format" and i + 1 < len(argv):
            return argv[i + 1], argv[:i] + argv[i + 2:]
        if arg.startswith("--format="):
            return arg.split("=", 1)[1], argv[:i] + argv[i + 1:]
    return "auto", argv


def main(argv: list[str]) -> int:
    argv = list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        raise DextagError(f"dextag data: expected a subcommand in {', '.join(SUBCOMMANDS)}, found {name!r}")
    target = SUBCOMMANDS[name][0]
    if name == "import":
        fmt, without = _import_format(rest)
        if fmt in IMPORT_FORMATS:
            target, rest = IMPORT_FORMATS[fmt], without
    if isinstance(target, str):
        module_name, func_name = target.split(":")
        return int(getattr(import_command(module_name, f"dextag data {name}"), func_name)(rest) or 0)
    tyro.cli(target, args=rest, prog=f"dextag data {name}").run()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
