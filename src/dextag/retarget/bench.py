"""`dextag bench retarget [--frames 2000] [--data FILE.h5]`: retargeting throughput (frames/s, hand + arm).

Without `--data` the frames are random robot hand/arm configurations (targets from FK, so the solve
has an exact answer); with it, the first demo(s) of the file. Appends the result to BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from dextag.data.store import open_dataset
from dextag.geometry import mat_to_quat
from dextag.kinematics.chain import XARM_HOME
from dextag.retarget.reference import RetargetConfig, default_chains, retarget_arm_batch, retarget_demos, retarget_hand
from dextag.utils.bench import record
from dextag.utils.cli_values import named, positive_int


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="dextag bench retarget", description=__doc__)
    p.add_argument("--frames", type=named(positive_int, "--frames"), default=2000)
    p.add_argument("--data", default=None, help="a dataset: benchmark on its demos instead of random frames")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--note", default="2-core CPU", help="the machine, for BENCHMARKS.md")
    p.add_argument("--no-append", action="store_true", help="print only, do not append to BENCHMARKS.md")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    hand, arm = default_chains()
    cfg = RetargetConfig()
    if args.data:  # whole demos, as `dextag retarget` solves them (arms of several demos in one batch)
        ds = open_dataset(args.data)
        demos = []
        for d in ds:
            demos.append(d)
            if sum(x.num_frames for x in demos) >= args.frames:
                break
        tips, wp, wq = [d.fingertip_pos for d in demos], [d.wrist_pos for d in demos], [d.wrist_quat for d in demos]
    else:  # one random sequence (targets from FK, so the solve has an exact answer)
        g = torch.Generator().manual_seed(args.seed)
        q = hand.lower + (hand.upper - hand.lower) * torch.rand(args.frames, 20, generator=g, dtype=torch.float64)
        tips = [hand.fk(q).tip_pos.numpy()]
        qa = torch.tensor(XARM_HOME, dtype=torch.float64) + 0.3 * torch.randn(args.frames, 7, generator=g,
                                                                              dtype=torch.float64)
        pos, rot, _, _ = arm.fk(qa)
        wp, wq = [pos.numpy()], [mat_to_quat(rot).numpy()]
    retarget_hand(tips[0][:50], hand, cfg)  # warm-up
    t0, c0 = time.perf_counter(), time.process_time()
    res = np.concatenate([retarget_hand(x, hand, cfg)[1].numpy() for x in tips])
    t_hand, c_hand = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    bad = np.concatenate([b.numpy() for a in range(0, len(wp), cfg.arm_batch)
                          for _, _, _, b in retarget_arm_batch(wp[a:a + cfg.arm_batch], wq[a:a + cfg.arm_batch], arm, cfg)])
    t_arm, c_arm = time.perf_counter() - t0, time.process_time() - c0
    n = sum(len(x) for x in tips)
    extra = {}
    if args.data:  # the whole `dextag retarget` path: glove gates, grasp-centred palm, squeeze, table clamp
        t0 = time.perf_counter()
        for a in range(0, len(demos), cfg.arm_batch):
            retarget_demos(demos[a:a + cfg.arm_batch], hand, arm, cfg)
        extra["pipeline_frames_per_s"] = round(n / (time.perf_counter() - t0), 1)
    record("retarget", {
        "frames": n, "source": args.data or "random FK targets", "threads": args.threads,
        "frames_per_s": round(n / (t_hand + t_arm), 1), "hand_frames_per_s": round(n / t_hand, 1),
        "arm_frames_per_s": round(n / t_arm, 1), "frames_per_cpu_s": round(n / (c_hand + c_arm), 1), "tip_residual_mean_mm": round(float(res.mean()) * 1000, 2),
        "arm_unreachable_frames": int(bad.sum()), "demos": len(tips), **extra, "note": args.note},
        append=not args.no_append)
    return 0
