"""How well a teacher writes its references: deterministic rollouts from frame 0 (eval mode), and on each
reference's writing frames (functional phase, tip within 3 mm of its lowest writing height) the tip's xy distance
from the reference's while the episode runs. python teacher_tip_error.py RUN [all|train|eval]"""
import json
import sys
from pathlib import Path

import numpy as np
import torch

from dextag.data.demo import PHASES
from dextag.data.store import open_dataset
from dextag.traj.io import pen_tip_local
from dextag.eval.rollout import rollout
from dextag.rl.evaluate import eval_env
from dextag.rl.train import load_policy
from dextag.traj.path import rotate_np

torch.set_num_threads(1)
run, split = Path(sys.argv[1]), (sys.argv[2] if len(sys.argv) > 2 else "all")
env, cfg = eval_env(run, split)
policy, _ = load_policy(run, env, device=cfg.device)
m = env.refs.num_refs
poses = {i: [] for i in range(m)}


def record(env, active):
    for i in range(m):
        if active[i]:
            poses[i].append((int(env.t[i]), env.state.object_pos[i].numpy().copy(), env.state.object_quat[i].numpy().copy()))


res = rollout(env, policy, on_step=record)
tip = pen_tip_local(env.refs.object)
ds = open_dataset(cfg.refs)
out = {}
for i, rid in enumerate(env.refs.ids):
    d = ds.load(rid)
    ref_tip = d.object_pos + rotate_np(d.object_quat, np.broadcast_to(tip, d.object_pos.shape))
    writing = d.phase == PHASES.index("functional")
    down = writing & (ref_tip[:, 2] < ref_tip[writing, 2].min() + 0.003)
    err = [np.linalg.norm((p + rotate_np(q, tip))[:2] - ref_tip[t, :2]) for t, p, q in poses[i] if t < len(down) and down[t]]
    out[rid] = {"completion": round(float(res.completion[i]), 3), "writing_frames": int(down.sum()),
                "written_share": round(len(err) / max(int(down.sum()), 1), 3),
                "tip_xy_error_mean_mm": round(1000 * float(np.mean(err)), 1) if err else None}
print(json.dumps(out, indent=1))
