"""`dextag export RUN --onnx`: a distill run's student (or, with --teacher / a train run, the PPO actor)
as ONNX + manifest + golden I/O, then an onnxruntime check of the golden outputs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import tyro

from dextag.deploy.onnx_io import OnnxPolicy, export_student, export_teacher
from dextag.errors import DextagError
from dextag.rl.dagger import load_student
from dextag.rl.run_dir import DISTILL_CONFIG_FILE as CONFIG_FILE


@dataclass
class Args:
    run: tyro.conf.Positional[Path]  # a `dextag distill` run (student) or a `dextag train` run (teacher)
    onnx: bool = True  # ONNX is the only format
    out: Path | None = None  # default RUN/export/{student,teacher}.onnx
    teacher: bool = False  # export the teacher of a train run even if RUN also holds a student


def main(argv: list[str]) -> int:
    args = tyro.cli(Args, args=argv)
    if not args.onnx:
        raise DextagError("export:--onnx: expected ONNX (the only export format), found --no-onnx")
    is_student = (args.run / CONFIG_FILE).is_file() and not args.teacher
    if not is_student and not (args.run / "config.json").is_file():
        raise DextagError(f"{args.run}: expected a `dextag distill` or `dextag train` run directory, found neither config")
    out = args.out or args.run / "export" / ("student.onnx" if is_student else "teacher.onnx")
    if is_student:
        student, cfg = load_student(args.run)
        path = export_student(student, out, cfg.camera.n_points, source=str(args.run), camera=cfg.camera)
    else:
        path = export_teacher(args.run, out)
    err = OnnxPolicy(path).check_golden()
    print(f"wrote {path} (+ .json manifest, .golden.npz); onnxruntime vs torch max |diff| = {err:.2e}")
    return 0
