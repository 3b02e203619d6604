"""Probe: does an open-loop, tactile-gated squeeze on the replay lift the pen? (eval mode: frame 0, no augmentation, residual actions)

Usage: python squeeze.py REFS.h5 [TASK]
"""
import sys, torch, numpy as np
from dextag.rl.config import TrainConfig
from dextag.rl.env_factory import make_env
from dextag.eval.rollout import rollout
from dextag.eval.metrics import summarize
from dextag import tactile
torch.set_num_threads(1)
refs = sys.argv[1]; task = sys.argv[2] if len(sys.argv) > 2 else "pen-pickup"
cfg = TrainConfig(refs=refs, task=task, action_mode="residual", budget="cpu")
env = make_env(cfg, "eval", None)
flex = torch.zeros(27)
for f in range(5):
    for k in (0, 2, 3):  # joint1 (MCP flex), joint3, joint4
        flex[7 + 4 * f + k] = 1.0
def make_policy(c, gated=True, arm_up=0.0):
    def act(obs):
        a = torch.zeros(env.num_envs, 27)
        if c:
            if gated:
                m = env.refs.frame(env.ref_idx, env.t + 1, names=("tactile",))["tactile"]
                g = tactile.fingertip_gates(m).float()  # (N,5)
                gate27 = torch.zeros(env.num_envs, 27)
                for f in range(5):
                    gate27[:, 7 + 4 * f: 11 + 4 * f] = g[:, f:f + 1]
                a = a + c * flex * gate27
            else:
                a = a + c * flex
        return a
    return act
for c in [0.0, 0.1, 0.2, 0.4]:
    for gated in ([True, False] if c else [True]):
        r = rollout(env, make_policy(c, gated))
        rows = r.rows()
        s = summarize(rows)
        print(f"squeeze {c} gated={gated}: completion {s['completion']['mean']*100:.1f}  full {sum(x['completion']>0.999 for x in rows)}/{len(rows)}",
              "ended", {k: sum(x['ended_by']==k for x in rows) for k in set(x['ended_by'] for x in rows)}, flush=True)
