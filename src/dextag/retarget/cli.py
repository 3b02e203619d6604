"""`dextag retarget IN.h5 --out OUT.h5`: kinematic retargeting of every demo to the 27-D robot reference.

Fills `hand_qpos (T,20)` and `arm_qpos (T,7)` and stores residuals in the demo extras
(`retarget_tip_residual (T,5)` m, `arm_palm_pos_error (T,)` m, `arm_palm_rot_error (T,)` rad,
`arm_unreachable (T,)`, `arm_table_contact (T,)`: an arm link in the table). Prints a JSON summary and lists
demos with unreachable or arm-on-the-table frames.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import tyro

from dextag.errors import DextagError
from dextag.retarget.reference import RetargetConfig, retarget_dataset
from dextag.utils.io_guard import check_output


@dataclass
class RetargetArgs:
    """Fingertips + wrist -> WUJI hand joints + xArm7 joints (batched damped least squares)."""

    input: tyro.conf.Positional[Path]
    """dataset to retarget"""
    out: Path
    """output dataset (a copy with the robot joint references)"""
    cfg: Annotated[RetargetConfig, tyro.conf.arg(name="")] = field(default_factory=RetargetConfig)
    seed: int = 0
    """unused (the solve is deterministic); accepted like every command"""


def main(argv: list[str]) -> int:
    args = tyro.cli(RetargetArgs, args=argv, prog="dextag retarget")
    if not args.input.exists():
        raise DextagError(f"{args.input}: expected a dataset file, found nothing")
    check_output(args.out, [args.input])
    summary = retarget_dataset(args.input, args.out, args.cfg)
    bad = {k: v["unreachable_frames"] for k, v in summary["demos"].items() if v["unreachable_frames"]}
    print(json.dumps({"out": str(args.out), "demos": len(summary["demos"]),
                      "tip_residual_mean_mm": summary["tip_residual_mean_mm"],
                      "unreachable_frames": summary["unreachable_frames"],
                      "arm_table_frames": summary["arm_table_frames"]}))
    for demo_id, n in bad.items():
        print(f"unreachable: {demo_id}: {n} frames with the palm off the wrist pose beyond tolerance")
    for demo_id, v in summary["demos"].items():
        if v["arm_table_frames"]:
            print(f"arm on the table: {demo_id}: {v['arm_table_frames']} frames (no training starts there)")
    return 0
